"""A small rclpy client for running virtual patients: find them, call them, listen to them.

What the ``ros2`` CLI would do (``ros2 service call``, ``ros2 param set``, ``ros2 topic echo``,
``ros2 node list``) for the ``af-hemo`` verbs in ``af_hemo_ros.tools``. One private Context,
one executor and one node; every wait is a spin until a condition, bounded by a timeout.

A *patient* is identified by its fully qualified node name (``/virtual_patient``,
``/bed1/virtual_patient``): the graph is searched for ``<name>/set_exercise`` services of type
``af_hemo_msgs/srv/SetExercise`` that have a server. ``resolve()`` accepts the full name, its namespace
(``/bed1``, ``bed1``) or the bare node name, and picks the only patient when none is given.
Failures raise :class:`~af_hemo_ros.errors.CliError` (one line; the CLI exits 2).
"""
from __future__ import annotations

import os
import time
from typing import Callable

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros.qos import DATA_QOS, LATCHED_QOS

PATIENT_SERVICE = 'set_exercise'
PATIENT_SERVICE_TYPE = 'af_hemo_msgs/srv/SetExercise'
DEFAULT_TIMEOUT_S = 5.0
# A fresh DDS participant does not learn every other participant's endpoints at once: when an
# endpoint announcement is missed it comes again with Fast DDS's discovery heartbeat, ~3 s later
# (measured: patients of three processes seen after 0.01-0.07 s, or after 2.9-3.0 s). So
# "the only patient" and `list` are decided only after this long (or the --timeout, if shorter);
# with --patient NAME a verb goes on as soon as that patient is seen.
DISCOVERY_WINDOW_S = 3.5
# ... and after the first patient shows up, at least this long more for the others.
DISCOVERY_SETTLE_S = 0.5


def domain_id() -> str:
    return os.environ.get('ROS_DOMAIN_ID', '0')


def normalize_name(name: str) -> str:
    """``bed1/`` -> ``/bed1``; the empty string stays empty."""
    name = name.strip()
    return '/' + name.strip('/') if name.strip('/') else ''


def match_patients(patients: list[str], wanted: str) -> list[str]:
    """Patients whose full name, namespace or node name is ``wanted``."""
    wanted = normalize_name(wanted)
    out = []
    for full in patients:
        namespace, _, node = full.rpartition('/')
        if wanted in (full, namespace or '/', '/' + node):
            out.append(full)
    return out


class PatientClient:
    """Context manager: ``with PatientClient() as client: name = client.resolve(args.patient)``."""

    def __init__(self, node_name: str = 'af_hemo_cli', timeout_s: float = DEFAULT_TIMEOUT_S):
        if not timeout_s > 0:
            raise CliError(f'--timeout must be positive, got {timeout_s:g}')
        self.timeout_s = float(timeout_s)
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f'{node_name}_{os.getpid()}', context=self.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> 'PatientClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.node is None:
            return
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.node = None
        self.executor.shutdown(timeout_sec=2.0)
        rclpy.try_shutdown(context=self.context)

    # ---- spinning ------------------------------------------------------------------------------
    def spin_until(self, predicate: Callable[[], bool], timeout_s: float | None = None,
                   stop: Callable[[], bool] | None = None) -> bool:
        """Spin until ``predicate()``; False on timeout (None: no limit) or when ``stop()``."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not predicate():
            if (end is not None and time.monotonic() > end) or (stop is not None and stop()):
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    # ---- discovery -----------------------------------------------------------------------------
    def patients(self) -> list[str]:
        """Fully qualified names of the patients the graph knows now (a service that only has
        clients left — e.g. a dashboard still holding one for a patient that stopped — is none)."""
        suffix = '/' + PATIENT_SERVICE
        return sorted(name[:-len(suffix)] for name, types in self.node.get_service_names_and_types()
                      if name.endswith(suffix) and PATIENT_SERVICE_TYPE in types
                      and self.node.count_services(name) > 0)

    def discover(self, wanted: str | None = None) -> list[str]:
        """Patients on the domain. ``wanted`` given as a full name: as soon as it shows up.
        Otherwise (none, or a namespace / node name that could match several): wait (up to the
        timeout) for a first match, then until DISCOVERY_WINDOW_S after the start and
        DISCOVERY_SETTLE_S after the first, so that no patient is missed."""
        start = time.monotonic()
        matches = (lambda: match_patients(self.patients(), wanted)) if wanted else self.patients
        if not self.spin_until(lambda: bool(matches()), self.timeout_s):
            return self.patients()
        if wanted and normalize_name(wanted) in self.patients():
            return self.patients()          # the full name: unambiguous
        end = max(time.monotonic() + DISCOVERY_SETTLE_S, start + min(DISCOVERY_WINDOW_S, self.timeout_s))
        self.spin_until(lambda: time.monotonic() >= end)
        return self.patients()

    def resolve(self, wanted: str | None) -> str:
        """The one patient meant by ``wanted`` (None: the only one on the domain)."""
        if wanted is not None and not normalize_name(wanted):
            raise CliError(f'invalid patient name {wanted!r}')
        names = self.discover(wanted)
        where = f'ROS_DOMAIN_ID {domain_id()}'
        if not names:
            who = f' {normalize_name(wanted)}' if wanted else ''
            raise CliError(f'no patient{who} on {where} (waited {self.timeout_s:g} s; is one running, '
                           'with the same ROS_DOMAIN_ID?)')
        if wanted is None:
            if len(names) > 1:
                raise CliError(f'{len(names)} patients on {where} ({", ".join(names)}): '
                               'pick one with --patient')
            return names[0]
        matches = match_patients(names, wanted)
        if not matches:
            raise CliError(f'no patient {normalize_name(wanted)} on {where} (found: {", ".join(names)})')
        if len(matches) > 1:
            raise CliError(f'--patient {wanted} matches {", ".join(matches)}: give the full name')
        return matches[0]

    # ---- services and parameters ---------------------------------------------------------------
    def call(self, srv_type, name: str, request):
        """Call a service and return the response; CliError if it is not there or silent."""
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, self.timeout_s):
                raise CliError(f'service {name} is not available')
            future = client.call_async(request)
            if not self.spin_until(future.done, self.timeout_s):
                raise CliError(f'no response from {name} within {self.timeout_s:g} s')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, patient: str, **values) -> list:
        """Set parameters in one call; the list of rcl_interfaces/SetParametersResult."""
        request = SetParameters.Request(parameters=[
            ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value())
            for k, v in values.items()])
        return self.call(SetParameters, f'{patient}/set_parameters', request).results

    def get_parameters(self, patient: str, *names: str) -> dict:
        response = self.call(GetParameters, f'{patient}/get_parameters', GetParameters.Request(names=list(names)))
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, response.values)}

    # ---- topics --------------------------------------------------------------------------------
    def subscribe(self, msg_type, topic: str, callback, qos: QoSProfile = DATA_QOS, raw: bool = False):
        return self.node.create_subscription(msg_type, topic, callback, qos, raw=raw)

    def latched(self, msg_type, topic: str, timeout_s: float | None = None):
        """The latched (TRANSIENT_LOCAL) message on ``topic``; None if none came in time."""
        got = []
        sub = self.subscribe(msg_type, topic, got.append, LATCHED_QOS)
        try:
            self.spin_until(lambda: bool(got), self.timeout_s if timeout_s is None else timeout_s)
        finally:
            self.node.destroy_subscription(sub)
        return got[0] if got else None
