"""`af-hemo run` starts the node, the Foxglove server and the monitor page; addresses come first."""
from __future__ import annotations

import asyncio
import signal
import socket
import urllib.request

from dashboard_helpers import drain
from foxglove_client import FoxgloveClient
from ros_helpers import managed_process

FOXGLOVE_LINE = 'Foxglove WebSocket server: '
MONITOR_LINE = 'bedside monitor:           '


def test_run_prints_both_addresses_first_and_serves_the_patient():
    with managed_process(['af-hemo', 'run', '--quiet', '--bridge-port', '0', '--monitor-port', '0',
                          '--ros-args', '-r', '__ns:=/runbed']) as proc:
        first = proc.stdout.readline()
        assert first.startswith(FOXGLOVE_LINE), first
        ws_url = first[len(FOXGLOVE_LINE):].split()[0]
        second = proc.stdout.readline()                      # the very next line
        assert second.startswith(MONITOR_LINE), second
        page_url = second[len(MONITOR_LINE):].strip()
        output = drain(proc)
        assert ws_url.startswith('ws://127.0.0.1:') and page_url.startswith('http://127.0.0.1:')
        with urllib.request.urlopen(page_url + '/config.json') as r:
            assert r.read().decode().endswith(f'"bridge_port": {ws_url.rsplit(":", 1)[1]}}}')

        async def one_state():
            # the first client, connected before the patient's channels exist: the case in which
            # foxglove-sdk can refuse its immediate subscribe (the bridge repairs that)
            async with FoxgloveClient(ws_url) as client:
                await client.wait_for_topics(['/runbed/virtual_patient/state'], 60)
                sub = await client.subscribe('/runbed/virtual_patient/state')
                return (await client.next_matching(sub, lambda m: True, timeout_s=30)).data
        try:
            assert asyncio.run(one_state()).t_sim_s >= 0.0
        except TimeoutError as exc:
            raise AssertionError(f'{exc}; af-hemo run printed: {"".join(output)[-3000:]}') from None
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    # the servers went with the node
    port = int(ws_url.rsplit(':', 1)[1])
    with socket.socket() as s:
        assert s.connect_ex(('127.0.0.1', port)) != 0


def test_run_refuses_a_bad_port_in_one_line():
    with managed_process(['af-hemo', 'run', '--bridge-port', '70000']) as proc:
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().splitlines() == ['af-hemo run: error: --bridge-port must be in [0, 65535], got 70000']
