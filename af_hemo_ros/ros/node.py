"""The ``virtual_patient`` node: a real-time-paced virtual AF patient on ROS 2.

One steady-clock timer (100 Hz) asks the :class:`~af_hemo_ros.patient.pacing.PacingClock` where
simulation time should be, lets the :class:`~af_hemo_ros.patient.stream.PatientStream` compute
whole beats ahead and publishes every sample that came due, stamped ``epoch + t_sim``.
Parameters, services and ``~/heart_rate_command`` only set targets (O(ms)); the stream applies
them at the next beat boundary. See docs/node.md for the interface.

Entry points: ``virtual_patient`` (console script, :func:`main`) and ``af-hemo run``
(:func:`add_arguments` / :func:`run`: the same node with the live per-beat console summary).
"""
from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import time

import rclpy
import yaml
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo, WaveformChunk
from af_hemo_msgs.srv import SetExercise, SetHeartRate, StartRecording
from af_hemo_ros.model import (Simulator, default_parameters, exercise_heart_rate,
                               load_parameters)
from af_hemo_ros.patient.rhythm import RHYTHM_KINDS
from af_hemo_ros.ros import conversion, dashboards
from af_hemo_ros.ros.bag_hook import RecordingHook
from af_hemo_ros.ros.console import ConsoleSummary, banner_text
from af_hemo_ros.ros.node_parameters import (EFFECTS, PARAMETERS, SPECS, check_together,
                                             integers_to_doubles)
from af_hemo_ros.patient.keep_up import KeepUpMonitor
from af_hemo_ros.patient.pacing import PacingClock
from af_hemo_ros.ros.qos import CLOCK_QOS, DATA_QOS, LATCHED_QOS
from af_hemo_ros.patient.setpoints import Setpoints
from af_hemo_ros.ros.spin import SignalStop, spin_until_stopped
from af_hemo_ros.patient.stream import CompletedBeat, PatientStream, SampleBlock
from af_hemo_ros.timebase import NS_PER_S

NODE_NAME = 'virtual_patient'
TICK_HZ = 100.0                 # pacing timer (steady clock)
MAX_COMPUTE_PER_TICK_S = 0.05   # beats computed per tick stop here, so services stay responsive
MAX_LAG_WALL_S = 1.0            # further behind than this: drop the backlog (and warn)
# After a stall, a tick emits at most the simulation time due since the previous tick plus
# CATCH_UP_TICKS ticks' worth: bursts stay within the publishers' history (qos.DATA_DEPTH), so
# reliable subscribers lose nothing, and a backlog is worked off within a few ticks.
CATCH_UP_TICKS = 1.0
# Topics the recorder writes while recording (relative to the node).
RECORDED_TOPICS = (('~/state', HemodynamicState), ('~/beat', BeatMetrics),
                   ('~/events', PatientEvent), ('~/info', PatientInfo),
                   ('~/heart_rate_command', Float64))


class VirtualPatientNode(Node):
    """The virtual patient. ``simulator_factory`` lets tests inject a modified Simulator."""

    def __init__(self, node_name: str = NODE_NAME, *, context=None, namespace: str | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 simulator_factory=Simulator, console: ConsoleSummary | None = None):
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        try:
            self._setup(simulator_factory, console)
        except BaseException:
            self.destroy_node()         # a node that failed to start leaves nothing behind
            raise

    def _setup(self, simulator_factory, console) -> None:
        self._timer = None
        self._fix_integer_overrides()
        for spec in PARAMETERS:
            self.declare_parameter(spec.name, spec.default, spec.descriptor())
        self._values = {s.name: self.get_parameter(s.name).value for s in PARAMETERS}
        for name, value in self._values.items():
            reason = SPECS[name].check(value)
            if reason:
                raise ValueError(reason)
        reason = check_together(self._values)
        if reason:
            raise ValueError(reason)
        self._effects = self._effect_handlers()

        v = self._values
        self._base = (_load_parameters_file(v['parameters_file']) if v['parameters_file']
                      else default_parameters())
        self._parameters_yaml = yaml.safe_dump(self._base.to_dict(), sort_keys=False)
        self._start_targets = (v['met'], v['resting_heart_rate_bpm'])
        self._setpoints = Setpoints(v['met'], v['resting_heart_rate_bpm'], exercise_heart_rate,
                                    v['heart_rate_command_timeout_s'])
        self._stream = PatientStream(self._base, self._setpoints, v['rhythm'], v['seed'],
                                     v['state_rate_hz'], v['sample_rate_hz'],
                                     simulator_factory=functools.partial(simulator_factory, rtol=v['rtol']),
                                     on_restore_start=self._restore_start_targets,
                                     rr_block_beats=v['rr_block_beats'])
        self._chunker = conversion.WaveformChunker(v['waveform_chunk_s'])
        self._console = console
        if console is None and v['console']:
            self._console = ConsoleSummary()
        self._recording = RecordingHook(self)

        # No QoS event handlers on the publishers: the executor rebuilds its wait set from
        # every entity on each wake-up (twice per 100 Hz tick), and these six were a good part
        # of the node's CPU at 1x. A subscriber with incompatible QoS still warns on its side.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self._pub_state = self.create_publisher(HemodynamicState, '~/state', DATA_QOS, event_callbacks=quiet)
        self._pub_waveforms = self.create_publisher(WaveformChunk, '~/waveforms', DATA_QOS,
                                                    event_callbacks=quiet)
        self._pub_beat = self.create_publisher(BeatMetrics, '~/beat', DATA_QOS, event_callbacks=quiet)
        self._pub_events = self.create_publisher(PatientEvent, '~/events', DATA_QOS, event_callbacks=quiet)
        self._pub_info = self.create_publisher(PatientInfo, '~/info', LATCHED_QOS, event_callbacks=quiet)
        self._pub_clock = self.create_publisher(ClockMsg, '/clock', CLOCK_QOS, event_callbacks=quiet)
        self.create_subscription(Float64, '~/heart_rate_command', self._on_heart_rate_command, DATA_QOS)
        self.create_service(SetExercise, '~/set_exercise', self._on_set_exercise)
        self.create_service(SetHeartRate, '~/set_heart_rate', self._on_set_heart_rate)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(StartRecording, '~/start_recording', self._on_start_recording)
        self.create_service(Trigger, '~/stop_recording', self._on_stop_recording)

        # Callbacks are registered after the declarations (post-set also runs on declare).
        self.add_pre_set_parameters_callback(integers_to_doubles)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        # t_sim = 0 is now: wall time for the stamps, steady time for the pacing.
        self._epoch_ns = time.time_ns()
        self._pacing = PacingClock(v['real_time_factor'])
        self._keep_up = KeepUpMonitor()
        self._last_tick_ns = time.monotonic_ns()
        self._timer = self.create_timer(1.0 / TICK_HZ, self._on_tick,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish_info()
        if v['record']:
            ok, message, _ = self._start_recording('')
            if not ok:      # `record` must not claim a recording that is not happening
                raise ValueError(message)
        if self._console is not None:
            self._console.banner(banner_text(self.get_fully_qualified_name(), self._values,
                                             self._console.addresses, header=self._console.show_beats))

    # ------------------------------------------------------------------------------------------
    # pacing
    # ------------------------------------------------------------------------------------------
    @property
    def epoch_ns(self) -> int:
        """Wall time [Unix ns] of t_sim = 0; every stamp is epoch_ns + t_sim."""
        return self._epoch_ns

    @property
    def stream(self) -> PatientStream:
        return self._stream

    @property
    def setpoints(self) -> Setpoints:
        return self._setpoints

    @property
    def recording_path(self) -> str:
        """Directory of the bag being recorded ('' when not recording)."""
        return self._recording.path

    def sim_time_ns(self) -> int:
        """Simulation time reached so far (every sample up to it has been published)."""
        return self._stream.reached_ns

    def _stamp_now(self) -> int:
        return self._epoch_ns + self._stream.reached_ns

    def _on_tick(self) -> None:
        now = time.monotonic_ns()
        elapsed_ns = now - self._last_tick_ns
        self._last_tick_ns = now
        target = self._pacing.target_ns(now)
        max_step = round(self._pacing.real_time_factor * (elapsed_ns + CATCH_UP_TICKS * NS_PER_S / TICK_HZ))
        target = min(target, self._stream.reached_ns + max_step)
        result = self._stream.advance(target, MAX_COMPUTE_PER_TICK_S)
        for item in result.items:
            if isinstance(item, SampleBlock):
                self._publish_samples(item)
            elif isinstance(item, CompletedBeat):
                self._publish_beat(item)
        for incident in result.incidents:
            self._report_incident(incident)
        self._recording.tick()
        failure = self._recording.take_failure()
        if failure:
            self._report_recording_failure(failure)
        t_now_s = result.reached_ns / NS_PER_S
        if self._setpoints.expire_command(t_now_s):
            self._event('heart_rate_command', '~/heart_rate_command', new_value='timeout',
                        message=f'no heart_rate_command for {self._setpoints.command_timeout_s:g} s '
                                'of simulation time: the exercise rule sets the heart rate again')
        if self._values['publish_clock'] or self._pacing.real_time_factor != 1.0:
            self._pub_clock.publish(conversion.clock_bytes(self._stamp_now()))
        change = self._keep_up.update(now, result.reached_ns, self._pacing.real_time_factor)
        if change is not None:
            self._report_keep_up(change)
        lag = self._pacing.lag_wall_s(result.reached_ns)
        if lag > MAX_LAG_WALL_S:
            self.get_logger().warning(
                f'simulation fell {lag:.2f} s (wall) behind real_time_factor '
                f'{self._pacing.real_time_factor:g}; dropping the backlog', throttle_duration_sec=5.0)
            self._pacing.rebase(result.reached_ns)

    def _publish_samples(self, block: SampleBlock) -> None:
        # serialized in one pass per block: no Python message object per sample
        data, stamps = conversion.state_bytes(block, self._epoch_ns)
        publish = self._pub_state.publish
        for raw in data:
            publish(raw)
        self._recording.write_serialized('~/state', data, stamps)
        for chunk in self._chunker.add(block, self._epoch_ns):
            self._pub_waveforms.publish(chunk)

    def _publish_beat(self, item: CompletedBeat) -> None:
        msg = conversion.beat_message(item.beat, item.metrics, self._epoch_ns)
        self._pub_beat.publish(msg)
        self._recording.write('~/beat', msg)
        if self._console is not None:
            self._console.beat(msg, item.beat.t_end_s)

    def _report_keep_up(self, change) -> None:
        """Say when the machine cannot sustain the requested real_time_factor (and when it
        can again): a `real_time_factor` event, a console line, a log line."""
        if change.state == 'behind':
            message = (f'cannot keep up with real_time_factor {change.requested:g}: reached '
                       f'{change.achieved:.3g}x over the last {change.window_wall_s:.1f} s of wall time')
            self.get_logger().warning(message)
        else:
            message = (f'keeping up with real_time_factor {change.requested:g} again '
                       f'({change.achieved:.3g}x over the last {change.window_wall_s:.1f} s)')
        self._event('real_time_factor', 'real_time_factor', f'{change.requested:g}',
                    f'{change.achieved:.3g}', change.achieved, message=message)

    def _report_recording_failure(self, message: str) -> None:
        """The recording stopped by itself (disk full...): say so everywhere it shows."""
        self.get_logger().error(message)
        self._event('recording', 'record', old_value='true', new_value='false', message=message)
        if self._values['record'] and not self._recording.active:
            self._mirror_parameters(record=False)

    def _report_incident(self, incident) -> None:
        if incident.kind == 'warning':
            self.get_logger().warning(incident.message, throttle_duration_sec=10.0)
            return
        self.get_logger().error(incident.message)
        self._event('numerical_error', 'model', value=incident.t_s, message=incident.message)

    # ------------------------------------------------------------------------------------------
    # events, info, console
    # ------------------------------------------------------------------------------------------
    def _event(self, kind: str, name: str, old_value='', new_value='', value: float = math.nan,
               ramp_s: float = 0.0, message: str = '') -> None:
        msg = conversion.event_message(self._stamp_now(), kind, name, old_value, new_value,
                                       value, ramp_s, message)
        self._pub_events.publish(msg)
        self._recording.write('~/events', msg)
        if self._console is not None and self._console.show_events:
            self._console.event(kind, message)      # the console line replaces the log line
            self.get_logger().debug(f'[{kind}] {message}')
        else:
            self.get_logger().info(f'[{kind}] {message}')

    def _publish_info(self) -> None:
        v = self._values
        msg = conversion.info_message(
            self._stamp_now(), self._epoch_ns, self._base, self._parameters_yaml,
            rhythm=v['rhythm'], seed=v['seed'], real_time_factor=v['real_time_factor'],
            state_rate_hz=v['state_rate_hz'], sample_rate_hz=v['sample_rate_hz'],
            waveform_chunk_s=v['waveform_chunk_s'])
        self._info = msg
        self._pub_info.publish(msg)
        self._recording.write('~/info', msg)

    @property
    def info(self) -> PatientInfo:
        return self._info

    # ------------------------------------------------------------------------------------------
    # parameters
    # ------------------------------------------------------------------------------------------
    def _fix_integer_overrides(self) -> None:
        # Pre-set callbacks do not run for declarations, so `-p met:=4` would be rejected as
        # INTEGER for a DOUBLE parameter; convert such overrides before declaring, and check
        # them here so a bad start-up value is one clear sentence.
        overrides = getattr(self, '_parameter_overrides', None)
        if not isinstance(overrides, dict):
            return
        fixed = integers_to_doubles(list(overrides.values()))
        overrides.update({p.name: p for p in fixed})
        for p in fixed:
            spec = SPECS.get(p.name)
            reason = spec.check(p.value) if spec is not None else None
            if reason:
                raise ValueError(f'invalid parameter: {reason}')

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        proposed = dict(self._values)
        for p in parameters:
            spec = SPECS.get(p.name)
            if spec is None:
                continue            # not ours (use_sim_time is handled by the TimeSource)
            reason = spec.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[p.name] = p.value
        reason = check_together(proposed)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        if proposed['record'] and not self._recording.active:
            # Start here, not after the change: a start that fails refuses the change, so
            # `record` never reads true while nothing is recorded. (A service-made start is
            # already active when it is mirrored into the parameter.)
            ok, message, _ = self._start_recording('', proposed['recording_dir'], sync=False)
            if not ok:
                return SetParametersResult(successful=False, reason=message)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Post-set callback: put every accepted change into effect through its table effect.

        ``self._values`` holds the values in effect. A parameter equal to it is already in
        effect (a service call that mirrored its change, see _mirror_parameters) and is skipped,
        unless its row says ``restart_on_set``. All values are stored first, so the effects of
        one call (e.g. rhythm and seed together) see each other.
        """
        changed = []
        for p in parameters:
            spec = SPECS.get(p.name)
            if spec is None or (p.value == self._values[p.name] and not spec.restart_on_set):
                continue
            changed.append((spec, self._values[p.name], p.value))
            self._values[p.name] = p.value
        for spec, old, new in changed:
            self._effects[spec.effect](spec.name, old, new)
        if any(spec.in_info for spec, _, _ in changed):
            self._publish_info()

    def _mirror_parameters(self, **values) -> None:
        """Show a change a service call already put into effect in the ROS parameters.

        The values in effect are updated first, so the post-set callback finds nothing to do
        (no second event, no flag): parameters stay truthful without echoing the change.
        """
        self._values.update(values)
        for result in self.set_parameters([Parameter(k, value=v) for k, v in values.items()]):
            if not result.successful:
                self.get_logger().error(f'parameters do not show {values}: {result.reason}')

    def _sim_time_s(self) -> float:
        return self._stream.reached_ns / NS_PER_S

    # ---- effects of a parameter change (node_parameters.ParamSpec.effect) ------------------------
    def _effect_handlers(self) -> dict:
        effects = {'read': self._on_read_parameter, 'met': self._on_met_parameter,
                   'resting_heart_rate': self._on_resting_heart_rate_parameter,
                   'rr_sequence': self._on_rr_sequence_parameter, 'pacing': self._on_pacing_parameter,
                   'rates': self._on_rates_parameter, 'waveform_chunk': self._on_waveform_chunk_parameter,
                   'command_timeout': self._on_command_timeout_parameter,
                   'recording': self._on_record_parameter, 'console': self._on_console_parameter}
        missing = EFFECTS - set(effects)
        if missing:
            raise RuntimeError(f'node_parameters names effects the node lacks: {sorted(missing)}')
        return effects

    def _on_read_parameter(self, name, old, new) -> None:
        self._event('parameter', name, old, new, message=f'{name} {old} -> {new}')

    def _on_met_parameter(self, name, old, new) -> None:
        self._setpoints.set_met(new, 0.0, self._sim_time_s())
        self._event('met', name, old, new, new, 0.0, f'MET {old:g} -> {new:g} at the next beat (parameter)')

    def _on_resting_heart_rate_parameter(self, name, old, new) -> None:
        self._setpoints.set_resting_heart_rate(new, 0.0, self._sim_time_s())
        self._event('heart_rate', name, old, new, new, 0.0,
                    f'resting heart rate {old:g} -> {new:g} bpm at the next beat (parameter)')

    def _on_rr_sequence_parameter(self, name, old, new) -> None:
        v = self._values
        self._stream.set_rhythm(v['rhythm'], seed=v['seed'], rr_block_beats=v['rr_block_beats'])
        what = f'{name} {old} -> {new}' if old != new else f'{name} {new} (set again)'
        self._event('parameter' if name == 'rr_block_beats' else name, name, old, new,
                    math.nan if name == 'rhythm' else float(new), 0.0,
                    f'{what}: RR sequence restarted from seed {v["seed"]} '
                    f'(block {v["rr_block_beats"]} beats) at the next beat')

    def _on_pacing_parameter(self, name, old, new) -> None:
        self._pacing.set_real_time_factor(new)
        self._event('parameter', name, old, new, new, 0.0, f'real_time_factor {old:g} -> {new:g}')

    def _on_rates_parameter(self, name, old, new) -> None:
        self._stream.set_rates(self._values['state_rate_hz'], self._values['sample_rate_hz'])
        self._event('parameter', name, old, new, new, 0.0, f'{name} {old:g} -> {new:g} from the next beat')

    def _on_waveform_chunk_parameter(self, name, old, new) -> None:
        flushed: list = []
        self._chunker.set_chunk_s(new, self._epoch_ns, flushed)
        for chunk in flushed:
            self._pub_waveforms.publish(chunk)
        self._event('parameter', name, old, new, new, 0.0, f'waveform_chunk_s {old:g} -> {new:g}')

    def _on_command_timeout_parameter(self, name, old, new) -> None:
        self._setpoints.command_timeout_s = float(new)
        self._event('parameter', name, old, new, new, 0.0,
                    f'heart_rate_command_timeout_s {old:g} -> {new:g}')

    def _on_record_parameter(self, name, old, new) -> None:
        if not new and self._recording.active:      # (a start happens on validation)
            ok, message, _ = self._stop_recording()
            if not ok:
                self.get_logger().error(message)

    def _on_console_parameter(self, name, old, new) -> None:
        self._console = ConsoleSummary() if new else None

    # ------------------------------------------------------------------------------------------
    # services and commands (set targets only; the stream applies them at the next beat)
    # ------------------------------------------------------------------------------------------
    def _on_set_exercise(self, request, response):
        t = self._sim_time_s()
        old = self._setpoints.met_ramp.value_at(t)
        try:
            self._setpoints.set_met(request.met, request.ramp_s, t)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        self._mirror_parameters(met=float(request.met))
        how = f'over {request.ramp_s:g} s' if request.ramp_s > 0 else 'at the next beat'
        response.success = True
        response.message = f'MET {old:.3g} -> {request.met:g} {how}'
        self._event('met', '~/set_exercise', old, float(request.met), request.met, request.ramp_s,
                    response.message)
        return response

    def _on_set_heart_rate(self, request, response):
        t = self._sim_time_s()
        old = self._setpoints.resting_ramp.value_at(t)
        try:
            self._setpoints.set_resting_heart_rate(request.heart_rate_bpm, request.ramp_s, t,
                                                   hold=request.hold)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            response.mean_heart_rate_bpm = self._setpoints.final().mean_heart_rate_bpm
            return response
        self._mirror_parameters(resting_heart_rate_bpm=float(request.heart_rate_bpm))
        final = self._setpoints.final()
        how = f'over {request.ramp_s:g} s' if request.ramp_s > 0 else 'at the next beat'
        rule = 'held whatever the MET' if request.hold else 'exercise rule applies'
        note = ' (a heart_rate_command currently overrides it)' if final.source == 'command' else ''
        response.success = True
        response.mean_heart_rate_bpm = final.mean_heart_rate_bpm
        response.message = (f'resting heart rate {old:.4g} -> {request.heart_rate_bpm:g} bpm {how}, '
                            f'{rule}; target mean rate {final.mean_heart_rate_bpm:.4g} bpm{note}')
        self._event('heart_rate', '~/set_heart_rate', old, float(request.heart_rate_bpm),
                    request.heart_rate_bpm, request.ramp_s, response.message)
        return response

    def _on_reset(self, request, response):
        self._restore_start_targets()
        self._stream.request_reset()
        met, hr = self._start_targets
        response.success = True
        response.message = (f'reset at the next beat: circulation to steady state, MET {met:g}, '
                            f'resting HR {hr:g} bpm, RR sequence restarted (seed {self._values["seed"]})')
        self._event('reset', '~/reset', message=response.message)
        return response

    def _restore_start_targets(self) -> None:
        met, hr = self._start_targets
        t = self._sim_time_s()
        self._setpoints.set_met(met, 0.0, t)
        self._setpoints.set_resting_heart_rate(hr, 0.0, t, hold=False)
        self._setpoints.command_bpm = None
        self._mirror_parameters(met=float(met), resting_heart_rate_bpm=float(hr))

    def _on_heart_rate_command(self, msg: Float64) -> None:
        self._recording.write('~/heart_rate_command', msg, self._stamp_now())   # also if refused
        try:
            started = self._setpoints.command(msg.data, self._sim_time_s())
        except ValueError as exc:
            self.get_logger().warning(f'ignoring heart_rate_command: {exc}', throttle_duration_sec=5.0)
            return
        if started:
            self._event('heart_rate_command', '~/heart_rate_command', 'exercise rule', msg.data,
                        msg.data, 0.0, f'heart_rate_command {msg.data:g} bpm: a controller sets the '
                        'mean heart rate from the next beat')

    # ------------------------------------------------------------------------------------------
    # recording
    # ------------------------------------------------------------------------------------------
    def _start_recording(self, name: str, recording_dir: str | None = None, sync: bool = True):
        """Start a bag; ``sync``: mirror it into the ``record`` parameter (not when called
        while that parameter is being set)."""
        v = self._values
        directory = v['recording_dir'] if recording_dir is None else recording_dir
        ok, message, path = self._recording.start(
            directory, name, self._provenance(), RECORDED_TOPICS,
            split_seconds=v['max_bag_duration_s'], split_bytes=int(v['max_bag_size_mb'] * 1024 * 1024),
            flush_interval_s=v['flush_interval_s'])
        if ok:
            self._event('recording', '~/start_recording', new_value=path, message=message)
            self._recording.write('~/info', self._info)
            if sync and not self._values['record']:
                self._mirror_parameters(record=True)
        return ok, message, path

    def _stop_recording(self):
        ok, message, path = self._recording.stop()
        if path:        # a recording ended (also when finishing its last file failed)
            self._event('recording', '~/stop_recording', old_value=path, message=message)
            if self._values['record']:
                self._mirror_parameters(record=False)
        return ok, message, path

    def _on_start_recording(self, request, response):
        response.success, response.message, response.path = self._start_recording(request.name)
        return response

    def _on_stop_recording(self, request, response):
        response.success, response.message, _ = self._stop_recording()
        return response

    def _provenance(self) -> dict:
        v = self._values
        return {'node': self.get_fully_qualified_name(), 'rhythm': v['rhythm'], 'seed': str(v['seed']),
                'rr_block_beats': str(v['rr_block_beats']), 'rtol': f'{v["rtol"]:g}',
                'met': f'{v["met"]:g}', 'resting_heart_rate_bpm': f'{v["resting_heart_rate_bpm"]:g}',
                'real_time_factor': f'{v["real_time_factor"]:g}', 'epoch_ns': str(self._epoch_ns),
                'model_version': self._info.model_version, 'parameters_yaml': self._parameters_yaml}

    # ------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop pacing and finish any recording (idempotent); then destroy_node()."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self._recording.active:
            # Not _stop_recording(): the context may already be shut down (no publishing).
            ok, message, _ = self._recording.stop()
            (self.get_logger().info if ok else self.get_logger().error)(message)


def _load_parameters_file(path: str):
    """The model parameters of ``parameters_file``; ValueError (one line) if unusable."""
    try:
        return load_parameters(path)
    except (OSError, yaml.YAMLError, ValueError, TypeError, AttributeError) as exc:
        reason = ' '.join(str(exc).split()) or type(exc).__name__
        raise ValueError(f'parameters_file {path}: {reason}') from None


# ----------------------------------------------------------------------------------------------
# entry points
# ----------------------------------------------------------------------------------------------
def _check_params_files(ros_argv: list[str]) -> None:
    """``--params-file PATH`` must name a readable file (rclpy would say so in a traceback)."""
    for flag, path in zip(ros_argv, ros_argv[1:]):
        if flag == '--params-file' and not os.path.isfile(path):
            raise ValueError(f'--params-file {path}: no such file')
def _add_patient_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--met', type=float, help='exercise level at start [MET, 1..8] (default 1)')
    parser.add_argument('--hr', type=float, dest='resting_heart_rate_bpm',
                        help='resting heart rate [bpm] (default 70)')
    parser.add_argument('--rhythm', choices=sorted(RHYTHM_KINDS), help='rhythm (default af)')
    parser.add_argument('--seed', type=int, help='RR generator seed (default 0)')
    parser.add_argument('--rtf', type=float, dest='real_time_factor',
                        help='real-time factor, simulated s per wall s [0.1..100] (default 1)')
    parser.add_argument('--record', action='store_true', help='record to ./recordings from the start')
    parser.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=None,
                        help='standard ROS arguments, e.g. --ros-args -p met:=4.0 -r __ns:=/patient1')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``af-hemo run`` options."""
    _add_patient_arguments(parser)
    parser.add_argument('--quiet', action='store_true', help='no per-beat summary line')
    dashboards.add_arguments(parser)


def _overrides(args: argparse.Namespace, console: bool) -> list[Parameter]:
    out = [Parameter(name, value=getattr(args, name))
           for name in ('met', 'resting_heart_rate_bpm', 'rhythm', 'seed', 'real_time_factor')
           if getattr(args, name, None) is not None]
    if getattr(args, 'record', False):
        out.append(Parameter('record', value=True))
    if console:
        out.append(Parameter('console', value=True))
    return out


def _compile_notice(console: ConsoleSummary | None) -> None:
    """Say so when the model is about to be compiled (first start after install or change)."""
    from af_hemo_ros.model.jit_cache import cache_ready
    if console is not None and cache_ready() is False:
        console.compiling()


def _spin(ros_argv: list[str], overrides: list[Parameter], console: ConsoleSummary | None = None) -> int:
    """Init ROS, run the node until Ctrl-C / SIGTERM / shutdown, clean up. Returns exit status."""
    _check_params_files(ros_argv)
    with SignalStop() as stop:
        context = rclpy.context.Context()
        try:
            rclpy.init(args=ros_argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
        except RCLError as exc:     # e.g. a params file rcl cannot parse
            raise ValueError(f'invalid ROS arguments: {str(exc).splitlines()[0]}') from None
        node = None
        executor = SingleThreadedExecutor(context=context)
        try:
            try:
                _compile_notice(console)
                node = VirtualPatientNode(context=context, parameter_overrides=overrides, console=console)
            except (ParameterException, ValueError) as exc:
                raise ValueError(str(exc)) from None
            executor.add_node(node)
            spin_until_stopped(executor, context, stop)
        except ExternalShutdownException:
            pass
        finally:
            if node is not None:
                node.close()      # finishes a recording
                executor.remove_node(node)
                node.destroy_node()
            executor.shutdown(timeout_sec=5.0)
            rclpy.try_shutdown(context=context)
    return 0


def run(args: argparse.Namespace) -> int:
    """``af-hemo run``: the node with the live per-beat summary."""
    ros_argv = ['af-hemo-run']
    if args.ros_args is not None:
        ros_argv += ['--ros-args', *args.ros_args]
    console = ConsoleSummary(beats=not args.quiet, events=not args.quiet)
    with dashboards.started(args):      # Foxglove server + monitor page, addresses printed first
        return _spin(ros_argv, _overrides(args, console=not args.quiet), console)


def main(argv: list[str] | None = None) -> int:
    """``virtual_patient [--met M --hr BPM --rhythm R --seed N --rtf F --record] [--ros-args ...]``"""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog='virtual_patient', description='The virtual AF patient as a ROS 2 node (see docs/node.md).')
    _add_patient_arguments(parser)
    parser.add_argument('--console', action='store_true', help='print a summary line per beat')
    try:
        _check_params_files(argv)
        try:
            args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
        except RCLError as exc:
            raise ValueError(f'invalid ROS arguments: {str(exc).splitlines()[0]}') from None
        return _spin(argv, _overrides(args, console=args.console))
    except ValueError as exc:
        print(f'virtual_patient: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
