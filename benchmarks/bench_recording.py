"""Recording benchmark: write throughput, recording overhead at 1x, analysis speed.

    .venv/bin/python benchmarks/bench_recording.py [--sim-seconds 120] [--node-seconds 10] [--repeats 3]

1. BagRecorder write throughput (HemodynamicState messages, serialize + write), msgs/s and MB/s.
2. Recording cost per simulated second at the node's default rates (100 Hz ~/state, one
   ~/beat per RR at 70 bpm, split files every 10 s as by default): CPU seconds per sim second,
   i.e. the fraction of one core the recorder needs at real_time_factor 1.
3. If the virtual_patient node is available: process CPU of the node in-process at 1x over
   ``--node-seconds`` without and with ``record`` (the DDS-free in-process recorder).
4. Analysis speed: beats per second read by ``af-hemo analyze``'s reader, for a bag holding
   only BeatMetrics and for a full session bag (states + beats, ~86 states per beat).

Figures are medians over ``--repeats``; the machine is shared, so compare ratios within a run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

import numpy as np
from rclpy.qos import QoSProfile

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState

from af_hemo_ros.model import SIGNAL_NAMES
from af_hemo_ros.analysis.analyze import read_beats
from af_hemo_ros.recording.bag import BagRecorder

T0 = 1_765_000_000_000_000_000
STATE_RATE_HZ = 100.0
HR_BPM = 70.0
QOS = QoSProfile(depth=50)


def state_message(k: int) -> HemodynamicState:
    msg = HemodynamicState(sample_index=k, beat_index=k // 86, rhythm='af', met=1.0,
                           heart_rate_bpm=HR_BPM, mean_heart_rate_bpm=HR_BPM,
                           t_sim_s=k / STATE_RATE_HZ, t_in_beat_s=(k % 86) / STATE_RATE_HZ)
    for i, name in enumerate(SIGNAL_NAMES):
        setattr(msg, name, 10.0 + i + 0.001 * k)
    return msg


def beat_message(i: int) -> BeatMetrics:
    rng = np.random.default_rng(i)
    msg = BeatMetrics(beat_index=i, rr_s=60.0 / HR_BPM, heart_rate_bpm=HR_BPM, mean_heart_rate_bpm=HR_BPM,
                      met=1.0 + 3.0 * (i // 2000 % 2), resting_heart_rate_bpm=70.0, rhythm='af')
    for name in ('p_laed', 'p_lved', 'v_laed', 'v_lved', 'v_lves', 'p_sas_mean', 'p_sas_syst', 'p_sas_dias',
                 'p_pas_mean', 'p_pas_syst', 'p_pas_dias', 'p_pvn_mean', 'sv', 'ef', 'co', 'tti_min', 'sw_min',
                 'p_sas_sd', 'p_pas_sd', 'p_pvn_sd'):
        setattr(msg, name, float(50.0 + 10.0 * rng.random()))
    return msg


def stamp(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def bench_throughput(tmp: str, n: int) -> tuple[float, float]:
    msg = state_message(0)
    with BagRecorder(tmp, f'throughput_{time.monotonic_ns()}', split_seconds=1e9) as rec:
        rec.add_topic('/vp/state', HemodynamicState, QOS)
        t = time.perf_counter()
        for k in range(n):
            t_ns = T0 + k * 10_000_000
            msg.sample_index = k
            rec.write('/vp/state', stamp(msg, t_ns), t_ns)
        rec.close()
        wall = time.perf_counter() - t
    size = sum(os.path.getsize(f) for f in rec.files)
    return n / wall, size / wall / 1e6


def bench_session_cost(tmp: str, sim_seconds: float) -> float:
    """CPU seconds per sim second for states at 100 Hz + beats at 70 bpm, splits every 10 s."""
    n_states = int(sim_seconds * STATE_RATE_HZ)
    states = [state_message(k) for k in range(200)]  # built outside the timed loop (the node builds them anyway)
    beat = beat_message(0)
    rr_ns = int(60.0 / HR_BPM * 1e9)
    next_beat_ns = T0 + rr_ns
    rec = BagRecorder(tmp, f'session_{time.monotonic_ns()}', min_split_wall_seconds=0.0)
    rec.add_topic('/vp/state', HemodynamicState, QOS)
    rec.add_topic('/vp/beat', BeatMetrics, QOS)
    cpu = time.process_time()
    for k in range(n_states):
        t_ns = T0 + k * 10_000_000
        rec.write('/vp/state', stamp(states[k % 200], t_ns), t_ns)
        if t_ns >= next_beat_ns:
            rec.write('/vp/beat', stamp(beat, t_ns), t_ns)
            next_beat_ns += rr_ns
    rec.close()
    return (time.process_time() - cpu) / sim_seconds


def bench_node(tmp: str, seconds: float, record: bool) -> float | None:
    """Node CPU seconds per wall (= sim) second at real_time_factor 1."""
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from af_hemo_ros.ros.node import VirtualPatientNode
    except ImportError:
        return None
    context = rclpy.Context()
    rclpy.init(context=context)
    node = VirtualPatientNode(context=context, parameter_overrides=[
        Parameter('recording_dir', value=tmp), Parameter('record', value=record)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + 1.0  # warm-up: numba compilation, steady state
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        cpu, start = time.process_time(), time.monotonic()
        while time.monotonic() - start < seconds:
            executor.spin_once(timeout_sec=0.01)
        used = time.process_time() - cpu
    finally:
        node.close()
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return used / seconds


def bench_analysis(tmp: str, n_beats: int, with_states: bool) -> float:
    rec = BagRecorder(tmp, f'analysis_{int(with_states)}_{time.monotonic_ns()}', split_seconds=60.0,
                      min_split_wall_seconds=0.0)
    rec.add_topic('/vp/beat', BeatMetrics, QOS)
    if with_states:
        rec.add_topic('/vp/state', HemodynamicState, QOS)
        state = state_message(0)
    rr_ns = int(60.0 / HR_BPM * 1e9)
    for i in range(n_beats):
        t_ns = T0 + i * rr_ns
        if with_states:
            for j in range(86):
                ts = t_ns + j * 10_000_000
                rec.write('/vp/state', stamp(state, ts), ts)
        rec.write('/vp/beat', stamp(beat_message(i), t_ns + rr_ns), t_ns + rr_ns)
    rec.close()
    t = time.perf_counter()
    table, _ = read_beats([rec.path])
    wall = time.perf_counter() - t
    assert table.n == n_beats
    return n_beats / wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--sim-seconds', type=float, default=120.0)
    parser.add_argument('--messages', type=int, default=20000)
    parser.add_argument('--beats', type=int, default=5000)
    parser.add_argument('--node-seconds', type=float, default=10.0, help='0 skips the node measurement')
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        thr = [bench_throughput(tmp, args.messages) for _ in range(args.repeats)]
        print(f'write throughput (HemodynamicState, serialize + write): '
              f'{med(t[0] for t in thr):,.0f} msgs/s, {med(t[1] for t in thr):.1f} MB/s '
              f'(median of {args.repeats} x {args.messages} msgs)')
        cost = [bench_session_cost(tmp, args.sim_seconds) for _ in range(args.repeats)]
        print(f'recording cost at 1x (100 Hz state + beats at 70 bpm, 10 s splits): '
              f'{med(cost) * 1e3:.2f} ms CPU per sim second = {med(cost) * 100:.2f} % of one core '
              f'(median of {args.repeats} x {args.sim_seconds:g} sim s)')
        if args.node_seconds > 0:
            off = bench_node(tmp, args.node_seconds, record=False)
            if off is None:
                print('node: not available, skipped')
            else:
                on = bench_node(tmp, args.node_seconds, record=True)
                print(f'virtual_patient node at 1x over {args.node_seconds:g} s: CPU {off:.3f} s/s without '
                      f'recording, {on:.3f} s/s with recording (+{(on - off) * 1e3:.1f} ms/s, '
                      f'{100 * (on - off) / off:+.1f} %; single runs, noisy)')
        only = [bench_analysis(tmp, args.beats, False) for _ in range(args.repeats)]
        full = [bench_analysis(tmp, max(args.beats // 10, 100), True) for _ in range(args.repeats)]
        print(f'analysis read speed: {med(only):,.0f} beats/s (beats-only bag, {args.beats} beats), '
              f'{med(full):,.0f} beats/s (full session bag, 86 states per beat)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
