"""Shared helpers for tests that talk ROS: one context, one executor, bounded spinning.

Usage (in-process, fast)::

    with RosHarness() as ros:               # own rclpy Context on the test domain (conftest.py)
        patient = ros.add(VirtualPatientNode(context=ros.context, parameter_overrides=[...]))
        log = ros.subscribe(HemodynamicState, '/virtual_patient/state')
        assert ros.spin_until(lambda: len(log) >= 100, timeout_s=10)
        response = ros.call(SetExercise, '/virtual_patient/set_exercise', SetExercise.Request(met=4.0))
        results = ros.set_parameters('/virtual_patient', met=4.0)      # via the parameter service

Every node added with :meth:`RosHarness.add` and everything the harness creates is destroyed on
exit. :func:`managed_process` starts a console script as a subprocess and always reaps it.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

VENV_BIN = Path(sys.executable).parent

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass
class MessageLog:
    """Messages received on one topic, with their receive wall time [Unix ns]."""

    messages: list = field(default_factory=list)
    received_ns: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.messages)

    def __getitem__(self, i):
        return self.messages[i]

    def clear(self) -> None:
        self.messages.clear()
        self.received_ns.clear()

    def _add(self, msg) -> None:
        self.received_ns.append(time.time_ns())
        self.messages.append(msg)


class RosHarness:
    """An rclpy Context + SingleThreadedExecutor + a probe node, torn down on exit."""

    def __init__(self, probe_name: str = 'test_probe'):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._nodes: list = []
        self.probe = self.add(rclpy.create_node(probe_name, context=self.context))

    # ---- life cycle ---------------------------------------------------------------------------
    def __enter__(self) -> 'RosHarness':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add(self, node):
        """Spin ``node`` in this harness and destroy it on close. Returns the node."""
        self.executor.add_node(node)
        self._nodes.append(node)
        return node

    def remove(self, node) -> None:
        """Stop spinning and destroy ``node`` now (calls ``node.close()`` if it has one)."""
        if node in self._nodes:
            self._nodes.remove(node)
        self.executor.remove_node(node)
        close = getattr(node, 'close', None)
        if callable(close):
            close()
        node.destroy_node()

    def close(self) -> None:
        for node in reversed(list(self._nodes)):
            self.remove(node)
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    # ---- spinning -----------------------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        """Spin until ``predicate()`` is true; False if it was not within ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_future(self, future, timeout_s: float = 10.0):
        if not self.spin_until(future.done, timeout_s):
            raise TimeoutError('no response within %.1f s' % timeout_s)
        return future.result()

    # ---- topics, services, parameters ---------------------------------------------------------
    def subscribe(self, msg_type, topic: str, qos: QoSProfile = RELIABLE) -> MessageLog:
        log = MessageLog()
        self.probe.create_subscription(msg_type, topic, log._add, qos)
        return log

    def publisher(self, msg_type, topic: str, qos: QoSProfile = RELIABLE):
        return self.probe.create_publisher(msg_type, topic, qos)

    def call(self, srv_type, name: str, request, timeout_s: float = 10.0):
        """Call a service and return its response (raises TimeoutError)."""
        client = self.probe.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout_s):
                raise TimeoutError(f'service {name} not available')
            return self.wait_future(client.call_async(request), timeout_s)
        finally:
            self.probe.destroy_client(client)

    def set_parameters(self, node_name: str, timeout_s: float = 10.0, **values) -> list:
        """Set parameters of a (possibly remote) node through its parameter service, one
        SetParameters call; returns the list of rcl_interfaces/SetParametersResult."""
        request = SetParameters.Request(parameters=[
            ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value())
            for k, v in values.items()])
        return self.call(SetParameters, f'{node_name}/set_parameters', request, timeout_s).results

    def get_parameters(self, node_name: str, *names: str, timeout_s: float = 10.0) -> dict:
        response = self.call(GetParameters, f'{node_name}/get_parameters',
                             GetParameters.Request(names=list(names)), timeout_s)
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, response.values)}

    def topic_types(self) -> dict[str, list[str]]:
        return dict(self.probe.get_topic_names_and_types())

    def wait_for_topics(self, names, timeout_s: float = 10.0) -> dict[str, list[str]]:
        """Spin until every topic in ``names`` is known to the graph; returns name -> types."""
        self.spin_until(lambda: set(names) <= set(self.topic_types()), timeout_s)
        return self.topic_types()


def stamp_ns(msg) -> int:
    """``msg.header.stamp`` (or a builtin_interfaces/Time) in nanoseconds."""
    t = msg.header.stamp if hasattr(msg, 'header') else msg
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@contextlib.contextmanager
def managed_process(args: list[str], env: dict | None = None, **popen_kwargs):
    """Start a subprocess (stdout/stderr piped, text) and make sure it is gone afterwards.

    ``args[0]`` may be the name of a console script in the venv (e.g. 'virtual_patient').
    """
    exe = VENV_BIN / args[0]
    argv = [str(exe) if exe.exists() else args[0], *args[1:]]
    full_env = dict(os.environ, PYTHONUNBUFFERED='1', **(env or {}))
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=full_env, **popen_kwargs)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
