#!/usr/bin/env python3
"""Benchmark of the virtual_patient node (run as a subprocess, measured from outside).

1. Real time (1x) for --duration seconds (default 60): lateness of every ~/state message
   (receive wall time - header stamp: median, p99, max), drift of simulation time against
   wall time over the run, and CPU use of the node process (from /proc/<pid>/stat).
2. Highest sustained real_time_factor: the factor is raised step by step (--factors, default
   10 20 50 100) through the node's parameter service, with every topic published; each step
   runs --step-seconds of wall time and counts as sustained when simulation time advanced at
   >= 97 % of the factor (measured on /clock, which costs the observer little).

    .venv/bin/python benchmarks/bench_node.py [--duration 60] [--factors 10 20 50 100]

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

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState  # noqa: E402

NS = 1_000_000_000
NODE = '/virtual_patient'
CLK_TCK = os.sysconf('SC_CLK_TCK')
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` and its descendants [s]."""
    total = 0.0
    pids = [pid]
    while pids:
        p = pids.pop()
        try:
            fields = Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / CLK_TCK
            for task in Path(f'/proc/{p}/task').iterdir():
                children = (task / 'children').read_text().split()
                pids += [int(c) for c in children]
        except (FileNotFoundError, ProcessLookupError):
            continue
    return total


def stamp_ns(t) -> int:
    return int(t.sec) * NS + int(t.nanosec)


class Observer:
    def __init__(self, subscribe_state: bool):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lateness_ns: list[int] = []
        self.state_index: list[int] = []
        self.state_recv: list[tuple[int, int]] = []     # (receive wall ns, stamp ns)
        self.clock: list[tuple[int, int]] = []          # (receive monotonic ns, /clock ns)
        self.beats = 0
        if subscribe_state:
            self.node.create_subscription(HemodynamicState, f'{NODE}/state', self._on_state, QOS)
        self.node.create_subscription(Clock, '/clock', self._on_clock, QOS)
        self.node.create_subscription(BeatMetrics, f'{NODE}/beat', self._on_beat, QOS)

    def _on_state(self, msg):
        now = time.time_ns()
        s = stamp_ns(msg.header.stamp)
        self.lateness_ns.append(now - s)
        self.state_index.append(msg.sample_index)
        self.state_recv.append((now, s))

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

    def set_parameter(self, name: str, value) -> None:
        client = self.node.create_client(SetParameters, f'{NODE}/set_parameters')
        assert self.spin_until(client.service_is_ready, 10), 'parameter service not available'
        request = SetParameters.Request(parameters=[
            ParameterMsg(name=name, value=Parameter(name, value=value).get_parameter_value())])
        future = client.call_async(request)
        assert self.spin_until(future.done, 10), 'no answer from the parameter service'
        result = future.result().results[0]
        assert result.successful, result.reason
        self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(rtf: float, publish_clock: bool) -> subprocess.Popen:
    exe = Path(sys.executable).parent / 'virtual_patient'
    args = [str(exe), '--ros-args', '-p', f'real_time_factor:={rtf}',
            '-p', f'publish_clock:={"true" if publish_clock else "false"}']
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def stop_node(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def real_time_run(duration_s: float) -> None:
    print(f'== 1x for {duration_s:g} s (observer subscribes to ~/state, ~/beat, /clock) ==')
    obs = Observer(subscribe_state=True)
    proc = start_node(1.0, publish_clock=True)
    try:
        assert obs.spin_until(lambda: len(obs.lateness_ns) > 50, 60), 'node did not start'
        obs.lateness_ns.clear()
        obs.state_recv.clear()
        obs.state_index.clear()
        cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
        obs.spin_for(duration_s)
        cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
    finally:
        err = stop_node(proc)
        obs.close()
    late_ms = np.array(obs.lateness_ns) / 1e6
    recv = np.array(obs.state_recv, dtype=np.int64)
    idx = np.array(obs.state_index)
    window = max(1, int(min(10.0, duration_s / 4) * 100))          # first/last 10 s of messages
    drift_ms = (np.median(recv[-window:, 0] - recv[-window:, 1])
                - np.median(recv[:window, 0] - recv[:window, 1])) / 1e6
    sim_span = (recv[-1, 1] - recv[0, 1]) / NS
    wall_span = (recv[-1, 0] - recv[0, 0]) / NS
    missing = int(np.sum(np.diff(idx) - 1))
    print(f'~/state messages received: {len(late_ms)} ({missing} missing in the index sequence)')
    print(f'lateness (receive wall time - stamp): median {np.median(late_ms):.2f} ms, '
          f'p99 {np.percentile(late_ms, 99):.2f} ms, max {late_ms.max():.2f} ms')
    print(f'drift: median lateness of the last vs first {window / 100:g} s changed by {drift_ms:+.3f} ms; '
          f'sim time advanced {sim_span:.4f} s in {wall_span:.4f} s of wall time '
          f'(difference {1000 * (sim_span - wall_span):+.2f} ms)')
    print(f'node CPU: {100 * (cpu1 - cpu0) / (wall1 - wall0):.1f} % of one core '
          f'(over {wall1 - wall0:.1f} s)')
    if 'Traceback' in err:
        print(err)


def factor_ramp(factors: list[float], step_s: float, subscribe_state: bool) -> None:
    what = '~/state, ~/beat, /clock' if subscribe_state else '~/beat, /clock'
    print(f'\n== real_time_factor ramp {factors}, {step_s:g} s each (observer: {what}) ==')
    obs = Observer(subscribe_state=subscribe_state)
    proc = start_node(factors[0], publish_clock=True)
    best = None
    try:
        assert obs.spin_until(lambda: len(obs.clock) > 10, 60), 'node did not start'
        for rtf in factors:
            obs.set_parameter('real_time_factor', float(rtf))
            obs.spin_for(1.0)                                  # settle
            obs.clock.clear()
            obs.state_index.clear()
            cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
            obs.spin_for(step_s)
            cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
            clock = np.array(obs.clock, dtype=np.int64)
            speed = (clock[-1, 1] - clock[0, 1]) / (clock[-1, 0] - clock[0, 0])
            ok = speed >= 0.97 * rtf
            extra = ''
            if subscribe_state and obs.state_index:
                idx = np.array(obs.state_index)
                expected = idx[-1] - idx[0] + 1
                extra = f', ~/state delivered {100 * len(idx) / expected:.1f} %'
            print(f'rtf {rtf:>5g}: sim advanced at {speed:6.2f}x ({100 * speed / rtf:5.1f} %), '
                  f'node CPU {100 * (cpu1 - cpu0) / (wall1 - wall0):5.1f} %{extra} '
                  f'-> {"sustained" if ok else "NOT sustained"}')
            if ok:
                best = rtf
            else:
                break
    finally:
        err = stop_node(proc)
        obs.close()
    behind = err.count('fell')
    print(f'highest sustained real_time_factor: {best} (node warned {behind} time(s) that it fell behind)')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='1x run length [s] (default 60)')
    parser.add_argument('--factors', type=float, nargs='+', default=[10, 20, 50, 100])
    parser.add_argument('--step-seconds', type=float, default=8.0, help='wall time per factor [s]')
    parser.add_argument('--skip-realtime', action='store_true')
    parser.add_argument('--with-state-subscriber', action='store_true',
                        help='also subscribe to ~/state during the ramp (measures delivery; the '
                             'Python subscriber competes with the node for the CPU)')
    args = parser.parse_args(argv)
    if not args.skip_realtime:
        real_time_run(args.duration)
    factor_ramp(args.factors, args.step_seconds, args.with_state_subscriber)
    return 0


if __name__ == '__main__':
    sys.exit(main())
