#!/usr/bin/env python3
"""Benchmark of the virtual_patient node (run as a subprocess, measured from outside).

Default run, three parts:

1. Real time (1x) for --duration seconds (default 60): CPU use of the node process (from
   /proc/<pid>/stat), lateness of every ~/state message (receive wall time - header stamp:
   median, p99, max) and drift of simulation time against wall time.
2. ``~/set_exercise`` latency vs real-time factor: at each factor of --latency-factors
   (default 1 10 50 100), at each heart rate of --latency-hr (default 70 and 250 bpm; MET steps
   of 1, --calls per factor) the wall time from sending the request to receiving the reply
   (median, p90, max) and the node's CPU meanwhile.
3. Achievable real-time factor vs heart rate: the node is asked for --rtf (default 100, the
   parameter's limit) at each mean heart rate of --hr (default 70 130 190 250 bpm; paced rhythm,
   set through MET and resting rate), for --step-seconds each; the factor reached is measured
   on /clock, and the node's own `real_time_factor` events (cannot keep up) are counted.

``--compare DIR`` instead runs this tree's node and the one of another checkout DIR side by
side at 1x for --duration seconds and prints both CPU figures (same moments, same load).

``--soak S`` instead runs only a soak at 1x for S seconds (e.g. 600): RSS growth of the node
(VmRSS after the first 10 s vs at the end, and the largest value), ~/state lateness p50 / p99 /
max, drift, messages missing, CPU.

    .venv/bin/python benchmarks/bench_node.py [--duration 60] [--latency-factors 1 10 50 100]
                                              [--hr 70 130 190 250] [--rtf 100] [--soak 600]
                                              [--compare OTHER_CHECKOUT]

Numbers depend on the machine and on what else runs; compare within one run.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from af_hemo_ros.ros.domain_id import domain_id_for  # noqa: E402  (imports no rclpy)

# Isolated DDS domain for the benchmark (before rclpy is imported), within 0..101.
os.environ.setdefault('ROS_DOMAIN_ID', str(domain_id_for(os.getpid())))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent  # noqa: E402
from af_hemo_msgs.srv import SetExercise  # noqa: E402

NS = 1_000_000_000
NODE = '/virtual_patient'
CLK_TCK = os.sysconf('SC_CLK_TCK')
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
# (MET, resting HR) giving each mean heart rate with the exercise rule (+60 bpm at 8 METs)
HR_SETTINGS = {70: (1.0, 70.0), 130: (8.0, 70.0), 190: (8.0, 130.0), 250: (8.0, 190.0)}


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` [s]."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_kib(pid: int) -> int:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise RuntimeError('no VmRSS')


def stamp_ns(t) -> int:
    return int(t.sec) * NS + int(t.nanosec)


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float('nan')


class Observer:
    def __init__(self, subscribe_state: bool):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.state_recv: list[tuple[int, int]] = []     # (receive wall ns, stamp ns)
        self.state_index: list[int] = []
        self.clock: list[tuple[int, int]] = []          # (receive monotonic ns, /clock ns)
        self.events: list[PatientEvent] = []
        self.beats = 0
        if subscribe_state:
            self.node.create_subscription(HemodynamicState, f'{NODE}/state', self._on_state, QOS)
        self.node.create_subscription(Clock, '/clock', self._on_clock, QOS)
        self.node.create_subscription(BeatMetrics, f'{NODE}/beat', self._on_beat, QOS)
        self.node.create_subscription(PatientEvent, f'{NODE}/events', self.events.append, QOS)
        self.set_params = self.node.create_client(SetParameters, f'{NODE}/set_parameters')
        self.set_exercise = self.node.create_client(SetExercise, f'{NODE}/set_exercise')

    def _on_state(self, msg):
        self.state_recv.append((time.time_ns(), stamp_ns(msg.header.stamp)))
        self.state_index.append(msg.sample_index)

    def _on_clock(self, msg):
        self.clock.append((time.monotonic_ns(), stamp_ns(msg.clock)))

    def _on_beat(self, msg):
        self.beats += 1

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def spin_until(self, predicate, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def call(self, client, request, timeout_s: float = 30.0):
        assert self.spin_until(client.service_is_ready, 30), f'{client.srv_name} not available'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout_s), f'no answer from {client.srv_name}'
        return future.result()

    def set_parameters(self, **values) -> None:
        request = SetParameters.Request(parameters=[
            ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value()) for k, v in values.items()])
        for result in self.call(self.set_params, request).results:
            assert result.successful, result.reason

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(rtf: float, *extra: str, pythonpath: str | None = None) -> subprocess.Popen:
    exe = Path(sys.executable).parent / 'virtual_patient'
    args = [str(exe), '--ros-args', '-p', f'real_time_factor:={rtf}', *extra]
    env = dict(os.environ)
    if pythonpath:      # A/B: run the node from another checkout
        env['PYTHONPATH'] = pythonpath + os.pathsep + env.get('PYTHONPATH', '')
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)


def stop_node(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    if 'Traceback' in err:
        print(err)
    return err


def lateness_report(obs: Observer, window_s: float) -> None:
    recv = np.array(obs.state_recv, dtype=np.int64)
    late_ms = (recv[:, 0] - recv[:, 1]) / 1e6
    idx = np.array(obs.state_index)
    window = max(1, int(window_s * 100))
    drift_ms = (np.median(recv[-window:, 0] - recv[-window:, 1])
                - np.median(recv[:window, 0] - recv[:window, 1])) / 1e6
    sim_span = (recv[-1, 1] - recv[0, 1]) / NS
    wall_span = (recv[-1, 0] - recv[0, 0]) / NS
    missing = int(np.sum(np.diff(idx) - 1))
    print(f'~/state messages received: {len(late_ms)} ({missing} missing in the index sequence)')
    print(f'lateness (receive wall time - stamp): p50 {np.median(late_ms):.2f} ms, '
          f'p99 {pct(late_ms, 99):.2f} ms, max {late_ms.max():.2f} ms')
    print(f'drift: median lateness of the last vs first {window / 100:g} s changed by {drift_ms:+.3f} ms; '
          f'sim time advanced {sim_span:.4f} s in {wall_span:.4f} s of wall time '
          f'(difference {1000 * (sim_span - wall_span):+.2f} ms)')


def real_time_run(duration_s: float, pythonpath: str | None) -> None:
    print(f'== 1x for {duration_s:g} s (observer subscribes to ~/state, ~/beat, /clock) ==')
    obs = Observer(subscribe_state=True)
    proc = start_node(1.0, pythonpath=pythonpath)
    try:
        assert obs.spin_until(lambda: len(obs.state_recv) > 50, 60), 'node did not start'
        obs.spin_for(2.0)                                # settle
        obs.state_recv.clear()
        obs.state_index.clear()
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        obs.spin_for(duration_s)
        cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
    finally:
        stop_node(proc)
        obs.close()
    lateness_report(obs, min(10.0, duration_s / 4))
    print(f'node CPU at 1x: {100 * (cpu1 - cpu0) / (wall1 - wall0):.1f} % of one core '
          f'(over {wall1 - wall0:.1f} s)')


def latency_vs_factor(factors: list[float], calls: int, hr: int, pythonpath: str | None) -> None:
    met, resting = HR_SETTINGS[hr]
    other_met = met + 1.0 if met < 8.0 else met - 1.0
    print(f'\n== ~/set_exercise latency vs real_time_factor at {hr} bpm ({calls} calls per factor, '
          f'MET {met:g} <-> {other_met:g}; observer: ~/beat, /clock, ~/events) ==')
    obs = Observer(subscribe_state=False)
    proc = start_node(factors[0], '-p', 'rhythm:=paced', '-p', f'met:={met}',
                      '-p', f'resting_heart_rate_bpm:={resting}', pythonpath=pythonpath)
    try:
        assert obs.spin_until(lambda: len(obs.clock) > 10, 60), 'node did not start'
        for rtf in factors:
            obs.set_parameters(real_time_factor=float(rtf))
            obs.spin_for(2.0)                            # settle
            cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
            latencies = []
            for i in range(calls):
                t0 = time.monotonic()
                reply = obs.call(obs.set_exercise, SetExercise.Request(met=other_met if i % 2 == 0 else met))
                latencies.append(1000 * (time.monotonic() - t0))
                assert reply.success, reply.message
                obs.spin_for(0.1)
            cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
            ms = np.array(latencies)
            print(f'rtf {rtf:>5g}: latency p50 {np.median(ms):6.1f} ms, p90 {pct(ms, 90):6.1f} ms, '
                  f'max {ms.max():6.1f} ms; node CPU {100 * (cpu1 - cpu0) / (wall1 - wall0):5.1f} %')
    finally:
        stop_node(proc)
        obs.close()


def factor_vs_heart_rate(hrs: list[int], rtf: float, step_s: float, pythonpath: str | None) -> None:
    print(f'\n== achievable real_time_factor vs heart rate (requested {rtf:g}x, paced rhythm, '
          f'{step_s:g} s each; observer: ~/beat, /clock, ~/events) ==')
    obs = Observer(subscribe_state=False)
    proc = start_node(1.0, '-p', 'rhythm:=paced', pythonpath=pythonpath)
    try:
        assert obs.spin_until(lambda: len(obs.clock) > 10, 60), 'node did not start'
        for hr in hrs:
            met, resting = HR_SETTINGS[hr]
            obs.set_parameters(real_time_factor=1.0)
            obs.set_parameters(met=met, resting_heart_rate_bpm=resting)
            obs.spin_for(2.0)                            # the new rate is in effect
            obs.set_parameters(real_time_factor=float(rtf))
            obs.spin_for(1.0)
            obs.clock.clear()
            n_events = len(obs.events)
            cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
            obs.spin_for(step_s)
            cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
            clock = np.array(obs.clock, dtype=np.int64)
            speed = (clock[-1, 1] - clock[0, 1]) / (clock[-1, 0] - clock[0, 0])
            behind = sum(e.kind == 'real_time_factor' and 'cannot keep up' in e.message
                         for e in obs.events[n_events:])
            print(f'{hr:>4d} bpm: reached {speed:6.1f}x ({100 * speed / rtf:5.1f} % of {rtf:g}x), '
                  f'node CPU {100 * (cpu1 - cpu0) / (wall1 - wall0):5.1f} %, '
                  f'"cannot keep up" events: {behind}')
    finally:
        stop_node(proc)
        obs.close()


def soak(duration_s: float, pythonpath: str | None) -> None:
    print(f'== soak: 1x for {duration_s:g} s (observer subscribes to ~/state, ~/beat, /clock) ==')
    obs = Observer(subscribe_state=True)
    proc = start_node(1.0, pythonpath=pythonpath)
    rss = []
    try:
        assert obs.spin_until(lambda: len(obs.state_recv) > 50, 60), 'node did not start'
        obs.spin_for(10.0)                               # imports, caches, DDS discovery settle
        obs.state_recv.clear()
        obs.state_index.clear()
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        end = wall0 + duration_s
        next_report = wall0 + 60.0
        while time.monotonic() < end:
            rss.append(rss_kib(proc.pid))
            obs.spin_for(min(10.0, max(0.0, end - time.monotonic())))
            if time.monotonic() >= next_report:
                print(f'  {time.monotonic() - wall0:5.0f} s: RSS {rss[-1] / 1024:.1f} MiB, '
                      f'{len(obs.state_recv)} states', flush=True)
                next_report += 60.0
        rss.append(rss_kib(proc.pid))
        cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
    finally:
        stop_node(proc)
        obs.close()
    print(f'RSS: {rss[0] / 1024:.2f} MiB after the first 10 s, {rss[-1] / 1024:.2f} MiB at the end '
          f'(growth {(rss[-1] - rss[0]) / 1024:+.3f} MiB, largest {max(rss) / 1024:.2f} MiB)')
    lateness_report(obs, 10.0)
    print(f'node CPU: {100 * (cpu1 - cpu0) / (wall1 - wall0):.1f} % of one core (over {wall1 - wall0:.1f} s)')


def compare_cpu(other_tree: str, duration_s: float) -> None:
    """This tree's node and ``other_tree``'s side by side at 1x (same moments, same load), each
    with a ~/state subscriber: their CPU use, the fairest A/B on a shared machine."""
    print(f'== node CPU at 1x, this tree vs {other_tree}, side by side for {duration_s:g} s ==')
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_compare', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    counts = {'this tree': 0, 'other tree': 0}
    procs = {}
    for label, ns, path in (('this tree', '/ab_this', None), ('other tree', '/ab_other', other_tree)):
        procs[label] = start_node(1.0, '-r', f'__ns:={ns}', '-p', 'publish_clock:=false', pythonpath=path)
        node.create_subscription(HemodynamicState, f'{ns}{NODE}/state',
                                 lambda _m, label=label: counts.__setitem__(label, counts[label] + 1), QOS)
    try:
        end = time.monotonic() + 10.0                    # start-up, discovery
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        n0 = dict(counts)
        cpu0 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        wall0 = time.monotonic()
        while time.monotonic() < wall0 + duration_s:
            executor.spin_once(timeout_sec=0.05)
        cpu1 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        wall = time.monotonic() - wall0
    finally:
        for proc in procs.values():
            stop_node(proc)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    for label in procs:
        print(f'{label:>10}: node CPU {100 * (cpu1[label] - cpu0[label]) / wall:.1f} % of one core, '
              f'{counts[label] - n0[label]} ~/state messages received')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='1x run length [s] (default 60)')
    parser.add_argument('--latency-factors', type=float, nargs='+', default=[1, 10, 50, 100])
    parser.add_argument('--calls', type=int, default=20, help='set_exercise calls per factor')
    parser.add_argument('--latency-hr', type=int, nargs='+', default=[70, 250], choices=sorted(HR_SETTINGS),
                        help='mean heart rates [bpm] of the latency part (default 70 250)')
    parser.add_argument('--hr', type=int, nargs='+', default=sorted(HR_SETTINGS), choices=sorted(HR_SETTINGS),
                        help='mean heart rates [bpm] for the achievable-factor part')
    parser.add_argument('--rtf', type=float, default=100.0, help='factor requested in that part')
    parser.add_argument('--step-seconds', type=float, default=8.0, help='wall time per heart rate [s]')
    parser.add_argument('--skip', nargs='*', default=[], choices=['realtime', 'latency', 'factor'])
    parser.add_argument('--soak', type=float, default=None, metavar='S', help='only a soak of S s at 1x')
    parser.add_argument('--node-pythonpath', default=None, metavar='DIR',
                        help='run the node from another checkout (A/B comparisons)')
    parser.add_argument('--compare', default=None, metavar='DIR',
                        help="only: this tree's node and DIR's (another checkout) side by side at 1x")
    args = parser.parse_args(argv)
    if args.compare is not None:
        compare_cpu(args.compare, args.duration)
        return 0
    if args.soak is not None:
        soak(args.soak, args.node_pythonpath)
        return 0
    if 'realtime' not in args.skip:
        real_time_run(args.duration, args.node_pythonpath)
    if 'latency' not in args.skip:
        for hr in args.latency_hr:
            latency_vs_factor(args.latency_factors, args.calls, hr, args.node_pythonpath)
    if 'factor' not in args.skip:
        factor_vs_heart_rate(args.hr, args.rtf, args.step_seconds, args.node_pythonpath)
    return 0


if __name__ == '__main__':
    sys.exit(main())
