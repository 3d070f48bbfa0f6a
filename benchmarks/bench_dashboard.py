"""Dashboard load: N patients at 1x, M Foxglove clients subscribed to everything.

    .venv/bin/python benchmarks/bench_dashboard.py [--patients 4] [--clients 3] [--duration 30]

Starts the patients (`virtual_patient`, namespaces /bed1.../bedN; only /bed1 publishes /clock)
and `af-hemo bridge` as subprocesses, then M client processes speaking foxglove.sdk.v1 that
subscribe to every advertised channel. Over a measured window it prints, per client and
overall: end-to-end latency (the sample's own stamp -> the client's receive wall time) of
`~/state` and `~/beat` messages, p50/p99; messages dropped (gaps in `~/state` sample indices,
`~/beat` beat indices and `~/waveforms` chunk indices); and the server's CPU time as a
percentage of one core (/proc, user + system). Goal: p99 < 50 ms, nothing dropped, server < 25 %.
Run it with the same ROS_DOMAIN_ID discipline as the tests (it sets LOCALHOST discovery and a
domain id of its own unless ROS_DOMAIN_ID is set).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import os
import signal
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

VENV_BIN = Path(sys.executable).parent
BRIDGE_READY = 'af-hemo bridge: Foxglove WebSocket server on '
STAMP = struct.Struct('<iI')
# Offsets in the CDR of the patient's messages (header with an empty frame_id first):
# 4 encapsulation + 8 stamp + 4 length + 1 NUL -> the next uint64 is aligned to offset 20 and
# the next uint32 to offset 20 as well (8-byte and 4-byte alignment relative to offset 4).
STATE_SAMPLE_INDEX = struct.Struct('<Q')      # HemodynamicState.sample_index at 20
BEAT_INDEX = struct.Struct('<I')              # BeatMetrics.beat_index at 20
WAVEFORM_FIRST_INDEX = struct.Struct('<Q')    # WaveformChunk.first_sample_index at 28 (after float64 rate)


def percentile(values, q):
    if not values:
        return float('nan')
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


def client_main(url: str, expected_topics: list[str], ready, window, results) -> None:
    import websockets

    async def run():
        async with websockets.connect(url, subprotocols=['foxglove.sdk.v1'], max_size=None) as ws:
            channels = {}
            while not all(any(c['topic'] == t for c in channels.values()) for t in expected_topics):
                frame = await ws.recv()
                msg = json.loads(frame) if isinstance(frame, str) else None      # skip time frames
                if msg is not None and msg.get('op') == 'advertise':
                    for c in msg['channels']:
                        channels[c['id']] = c
            subs = {i + 1: c for i, c in enumerate(channels.values())}
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': sid, 'channelId': c['id']} for sid, c in subs.items()]}))
            ready.put(len(subs))
            start, end = window.get()
            latency = {'state': [], 'beat': []}
            indices: dict[str, list[int]] = {}
            per_topic = {c['topic']: 0 for c in subs.values()}
            count = resubscribed = 0
            while True:
                remaining = end - time.time()
                if remaining <= 0:
                    break
                try:
                    frame = await asyncio.wait_for(ws.recv(), remaining)
                except asyncio.TimeoutError:
                    break
                now = time.time_ns()
                if isinstance(frame, str):
                    # like the Foxglove app: a topic re-advertised under a new channel id (the
                    # bridge's repair of a refused subscribe, docs/dashboards.md) is subscribed again
                    msg = json.loads(frame)
                    for c in msg.get('channels', []) if msg.get('op') == 'advertise' else []:
                        for sid, old in list(subs.items()):
                            if old['topic'] == c['topic'] and old['id'] != c['id']:
                                subs[sid] = c
                                resubscribed += 1
                                await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                    {'id': sid, 'channelId': c['id']}]}))
                    continue
                if frame[0] != 1 or now < start * 1e9:
                    continue
                sub_id = struct.unpack_from('<I', frame, 1)[0]
                topic = subs[sub_id]['topic']
                payload = memoryview(frame)[13:]
                count += 1
                per_topic[topic] += 1
                kind = topic.rsplit('/', 1)[-1]
                if kind in ('state', 'beat', 'waveforms') and len(payload) > 36:
                    sec, nsec = STAMP.unpack_from(payload, 4)
                    if kind == 'state':
                        latency['state'].append((now - (sec * 1_000_000_000 + nsec)) / 1e6)
                        index = STATE_SAMPLE_INDEX.unpack_from(payload, 20)[0]
                    elif kind == 'beat':
                        latency['beat'].append((now - (sec * 1_000_000_000 + nsec)) / 1e6)
                        index = BEAT_INDEX.unpack_from(payload, 20)[0]
                    else:
                        index = WAVEFORM_FIRST_INDEX.unpack_from(payload, 28)[0]
                    indices.setdefault(topic, []).append(index)
            silent = sorted(t for t, n in per_topic.items() if n == 0 and '/virtual_patient/' in t
                            and t.rsplit('/', 1)[-1] in ('state', 'beat', 'waveforms'))
            results.put({'count': count, 'latency': latency, 'indices': indices,
                         'silent': silent, 'resubscribed': resubscribed})

    asyncio.run(run())


def dropped(topic: str, got: list[int]) -> int:
    if len(got) < 2:
        return 0
    step = min(b - a for a, b in zip(got, got[1:]) if b > a) if topic.endswith('waveforms') else 1
    return sum((b - a) // step - 1 for a, b in zip(got, got[1:]) if b - a > step)


def cpu_ticks(pid: int) -> int:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])          # utime + stime


def start(args: list[str]) -> subprocess.Popen:
    exe = VENV_BIN / args[0]
    return subprocess.Popen([str(exe), *args[1:]], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED='1'))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--patients', type=int, default=4)
    parser.add_argument('--clients', type=int, default=3)
    parser.add_argument('--duration', type=float, default=30.0, help='measured window [s]')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help='the bridge\'s rclpy executor (af-hemo bridge --executor)')
    parser.add_argument('--warmup', type=float, default=5.0, help='seconds before the window')
    a = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    namespaces = [f'/bed{i + 1}' for i in range(a.patients)]
    procs = []
    try:
        for i, ns in enumerate(namespaces):
            procs.append(start(['virtual_patient', '--ros-args', '-r', f'__ns:={ns}',
                                '-p', f'publish_clock:={"true" if i == 0 else "false"}']))
        bridge = start(['af-hemo', 'bridge', '--port', '0', '--executor', a.executor])
        procs.append(bridge)
        line = bridge.stdout.readline()
        if not line.startswith(BRIDGE_READY):
            print(f'bench_dashboard: the bridge did not start: {line!r}', file=sys.stderr)
            return 1
        url = line[len(BRIDGE_READY):].strip()
        expected = [f'{ns}/virtual_patient/{t}' for ns in namespaces for t in ('state', 'beat', 'waveforms')]
        ctx = mp.get_context('spawn')
        ready, results = ctx.Queue(), ctx.Queue()
        windows = [ctx.Queue() for _ in range(a.clients)]
        clients = [ctx.Process(target=client_main, args=(url, expected, ready, windows[i], results))
                   for i in range(a.clients)]
        for c in clients:
            c.start()
        print(f'bench_dashboard: {a.patients} patients at 1x, {a.clients} clients, waiting for '
              'every patient topic...', flush=True)
        n_channels = [ready.get(timeout=120) for _ in clients]
        t_start = time.time() + a.warmup
        t_end = t_start + a.duration
        for w in windows:
            w.put((t_start, t_end))
        time.sleep(max(0.0, t_start - time.time()))
        ticks0, wall0 = cpu_ticks(bridge.pid), time.monotonic()
        time.sleep(max(0.0, t_end - time.time()))
        ticks1, wall1 = cpu_ticks(bridge.pid), time.monotonic()
        reports = [results.get(timeout=60) for _ in clients]
        for c in clients:
            c.join(10)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    cpu = 100.0 * (ticks1 - ticks0) / os.sysconf('SC_CLK_TCK') / (wall1 - wall0)
    print(f'{a.patients} patients at 1x, {a.clients} clients subscribed to all {n_channels[0]} '
          f'channels, bridge executor {a.executor}, measured over {a.duration:g} s '
          f'(after {a.warmup:g} s warm-up)')
    all_state, all_beat, total_dropped, total_indexed = [], [], 0, 0
    for i, r in enumerate(reports):
        d = sum(dropped(t, g) for t, g in r['indices'].items())
        total_dropped += d
        total_indexed += sum(len(g) for g in r['indices'].values())
        all_state += r['latency']['state']
        all_beat += r['latency']['beat']
        print(f'  client {i + 1}: {r["count"]} messages ({r["count"] / a.duration:.0f}/s); ~/state latency '
              f'p50 {percentile(r["latency"]["state"], 50):.1f} ms, p99 {percentile(r["latency"]["state"], 99):.1f} ms; '
              f'dropped {d}; data topics without any message: {len(r["silent"])}'
              f'{" " + str(r["silent"]) if r["silent"] else ""}; re-subscribed after re-advertise: '
              f'{r["resubscribed"]}')
    p50, p99 = percentile(all_state, 50), percentile(all_state, 99)
    print(f'  all clients: ~/state latency (stamp -> client receive) p50 {p50:.1f} ms, p99 {p99:.1f} ms, '
          f'max {max(all_state):.1f} ms over {len(all_state)} messages; ~/beat p50 '
          f'{percentile(all_beat, 50):.1f} ms, p99 {percentile(all_beat, 99):.1f} ms')
    print(f'  dropped: {total_dropped} of {total_indexed + total_dropped} indexed messages '
          '(~/state, ~/beat, ~/waveforms)')
    print(f'  server (af-hemo bridge) CPU: {cpu:.1f} % of one core')
    silent = sum(len(r['silent']) for r in reports)
    print(f'  goals: p99 < 50 ms {"met" if p99 < 50 else "MISSED"}; nothing dropped '
          f'{"met" if total_dropped == 0 and silent == 0 else "MISSED"}; server < 25 % {"met" if cpu < 25 else "MISSED"}; '
          f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    return 0


if __name__ == '__main__':
    sys.exit(main())
