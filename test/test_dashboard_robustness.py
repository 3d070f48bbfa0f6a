"""The Foxglove server under bad clients: malformed, oversized, stuck and vanishing ones.

None of them may stop the server, and none may slow the patient: its ~/state lateness (receive
wall time - sample stamp, seen by a ROS subscriber here) stays as it was without clients.
"""
from __future__ import annotations

import asyncio
import json
import statistics
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from af_hemo_msgs.msg import HemodynamicState
from af_hemo_ros.recording.schema import message_definition
from af_hemo_ros.ros.bridge.server import MAX_CLIENT_MESSAGE_BYTES
from dashboard_helpers import patients_and_bridge
from foxglove_client import FoxgloveClient, encode
from af_hemo_ros.ros.dashboards import wait_for_line
from ros_helpers import RELIABLE, RosHarness, managed_process

STATE = '/virtual_patient/state'
BAD_CLIENTS = Path(__file__).resolve().parent / 'helpers' / 'bad_clients.py'
SDK_FRAME_LIMIT = 16 * 1024 * 1024        # foxglove-sdk 0.30's WebSocket message size limit


@pytest.fixture(scope='module')
def bridge_url():
    with patients_and_bridge() as (url, _monitor, _procs):
        yield url


async def still_serving(url) -> None:
    async with FoxgloveClient(url) as client:
        await client.wait_for_topics([STATE])
        sub = await client.subscribe(STATE)
        await client.wait_until(lambda: len(client.messages[sub]) >= 10, 20, 'state messages')


def test_malformed_and_oversized_messages_get_an_error_status(bridge_url):
    async def body():
        async with FoxgloveClient(bridge_url) as client:
            await client.wait_for_topics([STATE, '/virtual_patient/heart_rate_command'])
            await client.wait_until(lambda: '/virtual_patient/set_exercise' in client.services, 20,
                                    'the services')

            async def error_after(send, what):
                n = len(client.statuses)
                await send()
                got = await client.wait_until(lambda: client.statuses_since(n), 10, f'a status for {what}')
                assert got[0]['level'] == 2, got
                return got[0]['message']

            assert 'Invalid message' in await error_after(lambda: client.ws.send('garbage{'), 'bad JSON')
            assert 'Invalid message' in await error_after(lambda: client.send({'op': 'nonsense'}), 'bad op')
            assert 'opcode' in await error_after(lambda: client.ws.send(b'\x09\x00\x00'), 'bad opcode')
            assert 'nope/msg/Missing' in await error_after(
                lambda: client.advertise('/x', 'nope/msg/Missing', ''), 'an unknown type')
            schema = message_definition('std_msgs/msg/Float64').data.decode()
            channel = await client.advertise('/virtual_patient/heart_rate_command', 'std_msgs/msg/Float64',
                                             schema)
            assert 'malformed' in await error_after(
                lambda: client.publish(channel, b'\x00\x01\x00\x00\x01'), 'malformed CDR')
            assert 'limit' in await error_after(
                lambda: client.publish(channel, b'\x00\x01\x00\x00' + b'\x00' * MAX_CLIENT_MESSAGE_BYTES),
                'an oversized message')
            # a service request that is not CDR of the request type fails with the reason
            svc = client.services['/virtual_patient/set_exercise']
            with pytest.raises(RuntimeError, match='malformed'):
                await raw_call(client, svc['id'], b'\x00\x01\x00\x00\x01')
            with pytest.raises(RuntimeError, match='limit'):
                await raw_call(client, svc['id'], b'\x00' * (MAX_CLIENT_MESSAGE_BYTES + 1))
            # still a working connection: data flows and a valid call works
            sub = await client.subscribe(STATE)
            await client.wait_until(lambda: len(client.messages[sub]) >= 10, 20, 'state messages')
            ok = await client.call_service('/virtual_patient/set_exercise', {'met': 1.0, 'ramp_s': 0.0})
            assert ok.success
            assert len(encode('std_msgs/msg/Float64', schema, {'data': 1.0})) == 12

        # a frame beyond the SDK's limit closes that connection (no status possible); the
        # server itself carries on
        async with FoxgloveClient(bridge_url) as big:
            await big.wait_until(lambda: big.server_info, 10, 'serverInfo')
            try:
                await big.ws.send(b'\x01' + b'\x00' * SDK_FRAME_LIMIT)
            except Exception:
                pass
            await big.wait_until(lambda: big.closed_by_server is not None, 20, 'the server to close it')
        await still_serving(bridge_url)
    asyncio.run(body())


async def raw_call(client: FoxgloveClient, service_id: int, payload: bytes):
    call_id = client._new_id()
    future = asyncio.get_running_loop().create_future()
    client._service_results[call_id] = future
    await client.ws.send(struct.pack('<BIII', 2, service_id, call_id, 3) + b'cdr' + payload)
    return await asyncio.wait_for(future, 15)


class StateProbe:
    """~/state as a ROS subscriber in this process sees it, spun on a thread of its own so
    it is never behind while the test waits for something else."""

    def __init__(self, ros: RosHarness):
        self.entries: list[tuple[int, float]] = []       # (sample_index, lateness ms)
        self._cond = threading.Condition()
        ros.probe.create_subscription(HemodynamicState, STATE, self._on_state, RELIABLE)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=ros.spin_until, args=(self._stop.is_set, 600), daemon=True)
        self._thread.start()

    def _on_state(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self._cond:
            self.entries.append((msg.sample_index, (time.time_ns() - stamp) / 1e6))
            self._cond.notify_all()

    def wait_for(self, count: int, timeout_s: float = 30.0) -> None:
        with self._cond:
            assert self._cond.wait_for(lambda: len(self.entries) >= count, timeout_s), \
                f'only {len(self.entries)} of {count} ~/state messages'

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)


def test_stuck_and_vanishing_clients_do_not_slow_the_patient(bridge_url):
    n = 300                                     # 3 s of ~/state per window
    with RosHarness('lateness_probe') as ros:
        probe = StateProbe(ros)
        try:
            probe.wait_for(50)
            start = len(probe.entries)
            probe.wait_for(start + n)
            baseline = [lateness for _i, lateness in probe.entries[start:start + n]]
            # the bad clients (and a healthy one) run in a process of their own
            with managed_process([sys.executable, str(BAD_CLIENTS), bridge_url, STATE],
                                 stdin=subprocess.PIPE) as clients:
                assert wait_for_line(clients, 'ready', 60) == ''
                start = len(probe.entries)
                probe.wait_for(start + n)
                window = probe.entries[start:start + n]
                with_clients = [lateness for _i, lateness in window]
                clients.stdin.write(f'stop {window[-1][0]}\n')
                clients.stdin.flush()
                report = json.loads(clients.stdout.readline())
                assert clients.wait(30) == 0
        finally:
            probe.stop()
    indices = [i for i, _lateness in probe.entries]
    assert indices == list(range(indices[0], indices[0] + len(indices)))      # the patient lost nothing
    # the healthy client got every sample over the window, while the stuck ones stalled
    got = report['indices']
    assert got == list(range(got[0], got[0] + len(got)))
    assert got[0] <= window[0][0] and got[-1] >= window[-1][0]
    base_median, with_median = statistics.median(baseline), statistics.median(with_clients)
    print(f'~/state lateness median: {base_median:.2f} ms without clients, {with_median:.2f} ms with '
          f'2 stuck + 3 vanished + 1 healthy client')
    assert with_median <= max(2.0 * base_median, base_median + 5.0)
    asyncio.run(still_serving(bridge_url))
