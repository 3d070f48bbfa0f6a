"""Start `af-hemo run` again and again; does its first Foxglove client get ~/state every time?

    .venv/bin/python benchmarks/soak_dashboard_start.py [--starts 50] [--wait 20]

Each start: `af-hemo run --quiet` (any free ports, namespace /soakbed) is started, and as soon as
it prints the server's address one client (foxglove.sdk.v1) connects -- before the patient's
topics exist, as a user's Foxglove app does -- subscribes to ``~/state`` the moment it is
advertised, subscribes again whenever the topic is re-advertised (as the Foxglove app does),
and waits up to ``--wait`` seconds for the first message. Then `af-hemo run` is stopped with
Ctrl-C. It prints one line per start and a summary: the starts without data, the starts in which
the server refused the client's subscribe (``Unknown channel ID``, foxglove-sdk's advertise
race: see docs/dashboards.md) and the time from the first subscribe to the first message.
Uses ROS_DOMAIN_ID if set, else a domain id of its own; discovery stays on this host.
"""
from __future__ import annotations

import argparse
import asyncio
import collections
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

VENV_BIN = Path(sys.executable).parent
NAMESPACE = '/soakbed'
TOPIC = f'{NAMESPACE}/virtual_patient/state'
FOXGLOVE_LINE = 'Foxglove WebSocket server: '
OP_MESSAGE_DATA = 1
SUBSCRIPTION_ID = 1


async def first_state(url: str, wait_s: float) -> dict:
    """Connect, subscribe to TOPIC when advertised (again on re-advertise), await one message."""
    import websockets
    out = {'refused': 0, 'subscribed_at': None, 'data_at': None}
    async with websockets.connect(url, subprotocols=['foxglove.sdk.v1'], max_size=None) as ws:
        t0 = time.monotonic()
        deadline = t0 + 60.0 + wait_s            # the patient's start-up, then the wait
        channel = None
        while out['data_at'] is None:
            remaining = deadline - time.monotonic()
            if out['subscribed_at'] is not None:
                remaining = min(remaining, out['subscribed_at'] + wait_s - (time.monotonic() - t0))
            if remaining <= 0:
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), remaining)
            except asyncio.TimeoutError:
                break
            except websockets.ConnectionClosed as exc:      # af-hemo run stopped
                out['closed'] = str(exc)
                break
            if isinstance(frame, bytes):
                if frame[0] == OP_MESSAGE_DATA and int.from_bytes(frame[1:5], 'little') == SUBSCRIPTION_ID:
                    out['data_at'] = time.monotonic() - t0
                continue
            msg = json.loads(frame)
            if msg.get('op') == 'advertise':
                ids = [c['id'] for c in msg['channels'] if c['topic'] == TOPIC]
                if ids and ids[0] != channel:
                    channel = ids[0]
                    if out['subscribed_at'] is None:
                        out['subscribed_at'] = time.monotonic() - t0
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                        {'id': SUBSCRIPTION_ID, 'channelId': channel}]}))
            elif msg.get('op') == 'status' and str(msg.get('message', '')).startswith('Unknown channel ID'):
                out['refused'] += 1
    return out


def one_start(wait_s: float) -> dict:
    proc = subprocess.Popen([str(VENV_BIN / 'af-hemo'), 'run', '--quiet', '--bridge-port', '0',
                             '--monitor-port', '0', '--ros-args', '-r', f'__ns:={NAMESPACE}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED='1'))
    try:
        first = proc.stdout.readline()
        if not first.startswith(FOXGLOVE_LINE):
            raise RuntimeError(f'af-hemo run printed {first!r} first; stderr: {proc.stderr.read()[-500:]}')
        errors = collections.deque(maxlen=5)
        threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
        threading.Thread(target=lambda: [errors.append(line) for line in proc.stderr], daemon=True).start()
        result = asyncio.run(first_state(first[len(FOXGLOVE_LINE):].split()[0], wait_s))
        if 'closed' in result:
            proc.wait(timeout=20)
            raise RuntimeError(f'af-hemo run stopped ({proc.returncode}): {"".join(errors).strip()}')
        return result
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--starts', type=int, default=50)
    parser.add_argument('--wait', type=float, default=20.0,
                        help='seconds from the subscribe to the first ~/state before a start counts as failed')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    print(f'{args.starts} starts of af-hemo run, ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, '
          f'load average {os.getloadavg()[0]:.1f}', flush=True)
    results = []
    for i in range(args.starts):
        r = one_start(args.wait)
        results.append(r)
        got = (f'~/state {r["data_at"] - r["subscribed_at"]:.2f} s after the subscribe'
               if r['data_at'] is not None else f'NO ~/state within {args.wait:g} s')
        print(f'start {i + 1}/{args.starts}: {got}; subscribes refused: {r["refused"]}', flush=True)
    failed = sum(r['data_at'] is None for r in results)
    refused = [r['refused'] for r in results]
    delays = [r['data_at'] - r['subscribed_at'] for r in results if r['data_at'] is not None]
    print(f'starts: {len(results)}; without ~/state: {failed}; with a refused subscribe: '
          f'{sum(n > 0 for n in refused)} (refused more than once: {sum(n > 1 for n in refused)}); '
          f'subscribe -> first ~/state: median {statistics.median(delays):.2f} s, max {max(delays):.2f} s'
          if delays else f'starts: {len(results)}; without ~/state: {failed}')
    print(f'load average at the end {os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
