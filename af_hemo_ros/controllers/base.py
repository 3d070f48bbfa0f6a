"""Shared plumbing of the rate-controller nodes: the control interface in one class.

A controller observes the patient's topics and acts on one topic (docs/controllers.md):

    observe  <patient>/beat                BeatMetrics, once per beat (stamped at beat end)
             <patient>/events              PatientEvent, every accepted change
             <patient>/state               HemodynamicState, 100 Hz (only if subscribe_state)
    act      <patient>/heart_rate_command  std_msgs/Float64, commanded mean ventricular rate [bpm]

``RateController`` declares the common parameters (``patient``, ``command_period_s``,
``min_bpm``, ``max_bpm``), keeps the latest beat and MET, and every ``command_period_s`` of
SIMULATION time asks the subclass for a rate (``compute_rate_bpm``), clamps it to
[min_bpm, max_bpm] and publishes it. The patient obeys a command only while commands keep
arriving, so publishing at a fixed period is what keeps the loop closed.

Controllers follow the patient's simulation clock (``use_sim_time`` defaults to True here):
the patient publishes ``/clock``, so the same controller runs unchanged at 1x or 50x.
"""
from __future__ import annotations

import math
import re
import sys
from typing import Callable

import rclpy
import rclpy.exceptions
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_namespace import validate_namespace
from std_msgs.msg import Float64

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent
# rate limits and the command period have one home: the ROS-free laws module
from af_hemo_ros.controllers.laws import (COMMAND_PERIOD_RANGE_S, DEFAULT_COMMAND_PERIOD_S,  # noqa: F401
                                          DEFAULT_MAX_BPM, DEFAULT_MIN_BPM, RATE_LIMITS_BPM)
from af_hemo_ros.ros.qos import COMMAND_QOS, SUBSCRIBER_QOS
from af_hemo_ros.ros.spin import SignalStop, spin_until_stopped

DEFAULT_PATIENT = '/virtual_patient'


def float_parameter(description: str, low: float, high: float, *, read_only: bool = False,
                    unit: str = '') -> ParameterDescriptor:
    """A float parameter descriptor with a closed range (integers are accepted too)."""
    text = f'{description} [{unit}]' if unit else description
    return ParameterDescriptor(
        description=text, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high))])


def snake_case(name: str) -> str:
    """'PvnPiController' -> 'pvn_pi_controller' (the default node name of a controller class)."""
    return re.sub(r'(?<!^)(?=[A-Z])', '_', name).lower()


class RateController(Node):
    """Base class of a heart-rate controller node. Subclasses implement ``compute_rate_bpm``.

    Hooks (override as needed; all run on the executor thread, keep them short):
      - ``on_beat(msg)``    every BeatMetrics; ``self.beat`` and ``self.met`` are already updated
      - ``on_event(msg)``   every PatientEvent
      - ``on_state(msg)``   every HemodynamicState, only when ``subscribe_state = True``
      - ``compute_rate_bpm() -> float | None``  every command_period_s of sim time; None = no
        command this period (the patient falls back to its own exercise rule after its timeout)
    """

    subscribe_state = False

    def __init__(self, node_name: str | None = None, **node_kwargs) -> None:
        super().__init__(node_name or snake_case(type(self).__name__), **node_kwargs)
        self._default_to_sim_time()
        self._float_names: set[str] = set()
        self.add_pre_set_parameters_callback(self._integers_to_floats)
        self.patient = self.declare_parameter(
            'patient', DEFAULT_PATIENT,
            ParameterDescriptor(description='fully qualified name of the virtual-patient node '
                                'whose topics are used (<patient>/beat, ...)', read_only=True)).value
        validate_namespace(self.patient)  # raises InvalidNamespaceException with the reason
        self.command_period_s = self.declare_float(
            'command_period_s', DEFAULT_COMMAND_PERIOD_S,
            float_parameter('simulation-time period of the heart_rate_command messages',
                            *COMMAND_PERIOD_RANGE_S, read_only=True, unit='s'))
        self.min_bpm = self.declare_float(
            'min_bpm', DEFAULT_MIN_BPM,
            float_parameter('lowest rate ever commanded', *RATE_LIMITS_BPM, unit='bpm'))
        self.max_bpm = self.declare_float(
            'max_bpm', DEFAULT_MAX_BPM,
            float_parameter('highest rate ever commanded', *RATE_LIMITS_BPM, unit='bpm'))
        if self.min_bpm > self.max_bpm:
            raise ValueError(f'min_bpm ({self.min_bpm}) must not exceed max_bpm ({self.max_bpm})')
        self.add_on_set_parameters_callback(self._check_rate_limits)
        self.add_post_set_parameters_callback(self._store_rate_limits)

        self.beat: BeatMetrics | None = None     # latest beat
        self.met: float | None = None           # patient's MET in effect (from the latest beat)
        self.commanded_bpm: float | None = None  # last published command
        self.commands_sent = 0

        self.command_pub = self.create_publisher(
            Float64, f'{self.patient}/heart_rate_command', COMMAND_QOS)
        self.create_subscription(BeatMetrics, f'{self.patient}/beat', self._on_beat, SUBSCRIBER_QOS)
        self.create_subscription(PatientEvent, f'{self.patient}/events', self.on_event, SUBSCRIBER_QOS)
        if self.subscribe_state:
            self.create_subscription(HemodynamicState, f'{self.patient}/state', self.on_state,
                                     SUBSCRIBER_QOS)
        # The node clock follows /clock (use_sim_time), so this period is simulation time.
        self.create_timer(self.command_period_s, self._on_command_timer)

    # -- hooks -------------------------------------------------------------------------------
    def compute_rate_bpm(self) -> float | None:
        raise NotImplementedError

    def on_beat(self, msg: BeatMetrics) -> None:
        pass

    def on_event(self, msg: PatientEvent) -> None:
        pass

    def on_state(self, msg: HemodynamicState) -> None:
        pass

    # -- plumbing ----------------------------------------------------------------------------
    def declare_float(self, name: str, default: float, descriptor: ParameterDescriptor) -> float:
        """Declare a DOUBLE parameter that also accepts integers (``target_bpm:=90``)."""
        self._float_names.add(name)
        override = self._parameter_overrides.get(name)
        if override is not None and override.type_ == Parameter.Type.INTEGER:
            self._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE,
                                                        float(override.value))
        return self.declare_parameter(name, float(default), descriptor).value

    def _integers_to_floats(self, params: list[Parameter]) -> list[Parameter]:
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name in self._float_names and p.type_ == Parameter.Type.INTEGER else p
                for p in params]

    def clamp_bpm(self, bpm: float) -> float:
        return min(max(bpm, self.min_bpm), self.max_bpm)

    def publish_rate(self, bpm: float) -> float:
        """Clamp to [min_bpm, max_bpm], publish and return the commanded rate [bpm]."""
        bpm = self.clamp_bpm(float(bpm))
        self.command_pub.publish(Float64(data=bpm))
        self.commanded_bpm = bpm
        self.commands_sent += 1
        return bpm

    def _on_beat(self, msg: BeatMetrics) -> None:
        self.beat = msg
        self.met = msg.met
        self.on_beat(msg)

    def _on_command_timer(self) -> None:
        bpm = self.compute_rate_bpm()
        if bpm is None:
            return
        if not math.isfinite(bpm):
            self.get_logger().error(f'controller produced a non-finite rate ({bpm}); not sent')
            return
        self.publish_rate(bpm)

    def _check_rate_limits(self, params: list[Parameter]) -> SetParametersResult:
        new = {p.name: p.value for p in params}
        low = float(new.get('min_bpm', self.min_bpm))
        high = float(new.get('max_bpm', self.max_bpm))
        if low > high:
            return SetParametersResult(successful=False,
                                       reason=f'min_bpm ({low}) must not exceed max_bpm ({high})')
        return SetParametersResult(successful=True)

    def _store_rate_limits(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name in ('min_bpm', 'max_bpm'):
                setattr(self, p.name, float(p.value))

    def _default_to_sim_time(self) -> None:
        # use_sim_time defaults to True for controllers, unless it was given explicitly
        # (command line, params file or parameter_overrides). rclpy keeps those overrides in
        # Node._parameter_overrides; there is no public accessor.
        if 'use_sim_time' not in self._parameter_overrides:
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])


def run_controller(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Console-script body: init, spin until Ctrl-C / SIGTERM, clean up. Returns the exit status."""
    with SignalStop() as stop:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        context = rclpy.get_default_context()
        node = None
        executor = SingleThreadedExecutor()
        try:
            node = make_node()
            executor.add_node(node)
            spin_until_stopped(executor, context, stop)
        except ExternalShutdownException:
            pass
        except (ValueError, rclpy.exceptions.InvalidParameterValueException,
                rclpy.exceptions.InvalidNamespaceException) as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        finally:
            if node is not None:
                executor.remove_node(node)
                node.destroy_node()
            executor.shutdown(timeout_sec=5.0)
            rclpy.try_shutdown()
    return 0
