"""Recording benchmark: write throughput, recording overhead at 1x, analysis speed.

    .venv/bin/python benchmarks/bench_recording.py [--sim-seconds 120] [--node-seconds 10] [--repeats 3]

1. BagRecorder write throughput (HemodynamicState messages, serialize + write), msgs/s and MB/s.
2. Recording cost per simulated second at the node's default rates (100 Hz ~/state, one
   ~/beat per RR at 70 bpm, one file as by default): CPU seconds per sim second, i.e. the
   fraction of one core the recorder needs at real_time_factor 1; and the cost of one
   flush + fsync of 1 s of such data (done once per ``flush_interval_s``, default 1 s).
5. SIGKILL loss (``--kills N``, 0 skips): a recording ``virtual_patient`` (in-process
   recording) and a standalone ``recorder`` are killed with SIGKILL at a random moment; the
   loss is the last ``~/state`` stamp a subscriber had received minus the last one recovered
   from the unfinished file (seconds of samples at 1x).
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
    with BagRecorder(tmp, f'throughput_{time.monotonic_ns()}') as rec:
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
    """CPU seconds per sim second for states at 100 Hz + beats at 70 bpm, one file."""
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


def bench_flush(tmp: str, repeats: int) -> float:
    """Median wall seconds of one flush + fsync of 1 s of 1x data (100 states + ~1 beat)."""
    clock = [0.0]
    rec = BagRecorder(tmp, f'flush_{time.monotonic_ns()}', clock=lambda: clock[0])
    rec.add_topic('/vp/state', HemodynamicState, QOS)
    state, times = state_message(0), []
    for r in range(repeats * 5):
        for k in range(100):
            t_ns = T0 + (r * 100 + k) * 10_000_000
            rec.write('/vp/state', stamp(state, t_ns), t_ns)
        clock[0] += 1.0
        t = time.perf_counter()
        assert rec.flush_if_due()
        times.append(time.perf_counter() - t)
    rec.close()
    return statistics.median(times)


def _wait(predicate, timeout_s, spin):
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise RuntimeError('timed out')
        spin()


def bench_sigkill(tmp: str, kills: int, standalone: bool) -> list[float]:
    """Seconds of ~/state samples lost by SIGKILLing a recording node (or recorder) at 1x."""
    import random
    import signal
    import subprocess
    import warnings

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import ReliabilityPolicy

    from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning
    bindir = os.path.dirname(sys.executable)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_sigkill', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen = []
    node.create_subscription(HemodynamicState, '/virtual_patient/state', seen.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    spin = lambda: executor.spin_once(timeout_sec=0.01)  # noqa: E731
    losses, rng = [], random.Random(1)
    try:
        for k in range(kills):
            out = os.path.join(tmp, f'kill_{int(standalone)}_{k}')
            patient_args = [os.path.join(bindir, 'virtual_patient')]
            if not standalone:
                patient_args += ['--ros-args', '-p', 'record:=true', '-p', f'recording_dir:={out}']
            patient = subprocess.Popen(patient_args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            victim = patient
            recorder = None
            try:
                seen.clear()
                if standalone:
                    recorder = subprocess.Popen([os.path.join(bindir, 'recorder'), '--out', out, '--quiet'],
                                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    victim = recorder
                _wait(lambda: len(seen) >= 300, 60, spin)
                if standalone:   # the recorder has matched once its bag holds flushed data
                    _wait(lambda: any(os.path.getsize(os.path.join(r, f)) > 4096
                                      for r, _, fs in os.walk(out) for f in fs if f.endswith('.mcap')), 30, spin)
                end = time.monotonic() + 2.0 + rng.random()   # kill at a random phase of the flushes
                _wait(lambda: time.monotonic() >= end, 10, spin)
                victim.send_signal(signal.SIGKILL)
                victim.wait(timeout=10)
                last_seen = seen[-1].header.stamp.sec * 1_000_000_000 + seen[-1].header.stamp.nanosec
            finally:
                for proc in (recorder, patient):
                    if proc is not None and proc.poll() is None:
                        proc.send_signal(signal.SIGINT)
                        proc.wait(timeout=20)
            (bag,) = [os.path.join(out, d) for d in os.listdir(out)]
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', RecoveryWarning)
                stamps = [m.log_time_ns for m in RecordingReader(bag).messages(topics=['/virtual_patient/state'])]
            losses.append((last_seen - stamps[-1]) / 1e9)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return losses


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
    parser.add_argument('--kills', type=int, default=5, help='SIGKILL runs per mode (0 skips)')
    args = parser.parse_args(argv)
    med = statistics.median
    with tempfile.TemporaryDirectory() as tmp:
        thr = [bench_throughput(tmp, args.messages) for _ in range(args.repeats)]
        print(f'write throughput (HemodynamicState, serialize + write): '
              f'{med(t[0] for t in thr):,.0f} msgs/s, {med(t[1] for t in thr):.1f} MB/s '
              f'(median of {args.repeats} x {args.messages} msgs)')
        cost = [bench_session_cost(tmp, args.sim_seconds) for _ in range(args.repeats)]
        print(f'recording cost at 1x (100 Hz state + beats at 70 bpm, one file): '
              f'{med(cost) * 1e3:.2f} ms CPU per sim second = {med(cost) * 100:.2f} % of one core '
              f'(median of {args.repeats} x {args.sim_seconds:g} sim s)')
        print(f'flush + fsync of 1 s of 1x data (once per flush_interval_s): '
              f'{bench_flush(tmp, args.repeats) * 1e3:.2f} ms (median)')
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
        for standalone, what in ((False, 'node recording in process'), (True, 'standalone recorder')):
            if args.kills > 0:
                losses = bench_sigkill(tmp, args.kills, standalone)
                print(f'SIGKILL loss, {what}, flush_interval_s 1: median {med(losses):.3f} s, '
                      f'max {max(losses):.3f} s of samples at 1x ({len(losses)} kills: '
                      f'{", ".join(f"{x:.2f}" for x in losses)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
