"""``af-hemo scenario FILE.yaml``: play an exercise protocol against the patient, with and
without a rate controller, and print a score card.

Both runs happen in this process: the virtual-patient node spins in its own thread, the
controller and a small driver node share the main thread. The driver plays the protocol through
the patient's ``~/set_exercise`` service (at simulation-time step boundaries, read from the beat
stream), records an MCAP via ``~/start_recording`` / ``~/stop_recording``, and collects the
beat metrics for the score card. The uncontrolled baseline is the same patient (same seed,
same protocol) with no controller. The YAML schema is documented in docs/controllers.md.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import yaml

from af_hemo_ros.errors import CliError
from af_hemo_ros.controllers import scorecard
# The patient's own limits (ROS-free modules), checked here before anything starts.
from af_hemo_ros.patient.pacing import RTF_RANGE
from af_hemo_ros.model.exercise import MET_RANGE
from af_hemo_ros.timebase import NS_PER_S
from af_hemo_ros.recording.bag import MAX_BAG_NAME_BYTES
from af_hemo_ros.errors import short_repr

# Built-in controllers: scenario 'type' -> "module:Class".
CONTROLLERS = {
    'fixed_rate': 'af_hemo_ros.controllers.fixed_rate:FixedRateController',
    'shr_rule': 'af_hemo_ros.controllers.shr_rule:ShrRuleController',
    'pvn_pi': 'af_hemo_ros.controllers.pvn_pi:PvnPiController',
}
NO_CONTROLLER = 'none'
DEFAULT_RTF = 50.0
DEFAULT_PVN_LIMITS_MMHG = [15.0, 18.0]
PATIENT_NODE_NAME = 'virtual_patient'
BASELINE_PATIENT_NODE_NAME = 'virtual_patient_baseline'   # see --external-controller
STALL_TIMEOUT_S = 30.0   # wall time without a beat before a run is abandoned
START_RTF = 1.0                  # patient speed while a run is set up
MAX_CALLBACKS_PER_DRAIN = 10000  # bound on consumer callbacks between two patient callbacks
LAG_WARNING_S = 3.0              # controller lag [s of simulation] worth a note on the card
# The patient computes at most this many beats past the last one the driver and the controller
# have both seen: a stall of this process can no longer let it run seconds of simulation ahead
# of the loop (at 20x a 0.5 s stall was 10 s of simulation with the controller blind). Two, not
# one: with one, every beat would wait a pacing tick for its predecessor to be consumed.
LOCKSTEP_BEATS_AHEAD = 2
EXTERNAL_COMMAND_TIMEOUT_S = 30.0  # patient's heart_rate_command_timeout_s, --external-controller
HANDSHAKE_TIMEOUT_S = 10.0       # wall time for the controller's first command, at START_RTF
# Parameters the runner sets on the patient itself (they come from other scenario keys).
RUNNER_OWNED_PATIENT_PARAMETERS = {'seed', 'real_time_factor', 'recording_dir', 'record',
                                   'publish_clock', 'use_sim_time'}

# The output folder is <name>_<UTC stamp> and the bags <name>_<label>[_N]: leave room for both.
MAX_NAME_BYTES = MAX_BAG_NAME_BYTES - len('_uncontrolled_999')
TOP_KEYS = {'name', 'description', 'seed', 'real_time_factor', 'patient', 'controller',
            'protocol', 'score'}
STEP_KEYS = {'met', 'duration_s', 'ramp_s'}
CONTROLLER_KEYS = {'type', 'parameters'}
SCORE_KEYS = {'pvn_limits_mmhg', 'skip_s'}


# ---- the scenario file -----------------------------------------------------------------------
@dataclass
class Scenario:
    name: str
    description: str
    seed: int
    real_time_factor: float
    patient: dict
    controller_type: str
    controller_parameters: dict
    protocol: list[dict]
    pvn_limits_mmhg: list[float]
    skip_s: float
    source: Path | None = None

    @property
    def duration_s(self) -> float:
        return float(sum(step['duration_s'] for step in self.protocol))

    @property
    def has_controller(self) -> bool:
        return self.controller_type != NO_CONTROLLER


def _number(where: str, value, low: float | None = None, high: float | None = None,
            low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{where} must be a finite number, got {value!r}')
    value = float(value)
    if low is not None and (value < low or (low_open and value == low)):
        raise ValueError(f'{where} must be {">" if low_open else ">="} {low:g}, got {value:g}')
    if high is not None and value > high:
        raise ValueError(f'{where} must be <= {high:g}, got {value:g}')
    return value


def _mapping(where: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f'{where} must be a mapping, got {type(value).__name__}')
    return value


def _no_unknown_keys(where: str, data: dict, allowed: set[str]) -> None:
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {", ".join(unknown)} '
                         f'(allowed: {", ".join(sorted(allowed))})')


def parse_scenario(data, name_default: str = 'scenario', source: Path | None = None) -> Scenario:
    """Validate a scenario mapping (as loaded from YAML); ValueError says what is wrong."""
    data = _mapping('scenario', data)
    _no_unknown_keys('scenario', data, TOP_KEYS)

    protocol_raw = data.get('protocol')
    if not isinstance(protocol_raw, list) or not protocol_raw:
        raise ValueError('protocol must be a non-empty list of steps (met, duration_s, ramp_s)')
    protocol = []
    for i, step in enumerate(protocol_raw, start=1):
        where = f'protocol step {i}'
        step = _mapping(where, step)
        _no_unknown_keys(where, step, STEP_KEYS)
        for key in ('met', 'duration_s'):
            if key not in step:
                raise ValueError(f'{where}: missing {key}')
        met = _number(f'{where}: met', step['met'], *MET_RANGE)
        duration = _number(f'{where}: duration_s', step['duration_s'], 0.0, low_open=True)
        ramp = _number(f'{where}: ramp_s', step.get('ramp_s', 0.0), 0.0, duration)
        protocol.append({'met': met, 'duration_s': duration, 'ramp_s': ramp})

    controller = _mapping('controller', data.get('controller', {'type': NO_CONTROLLER}))
    _no_unknown_keys('controller', controller, CONTROLLER_KEYS)
    ctype = controller.get('type', NO_CONTROLLER)
    if not isinstance(ctype, str) or not (ctype in CONTROLLERS or ctype == NO_CONTROLLER
                                          or ':' in ctype):
        raise ValueError(f'controller type {ctype!r} is unknown: use one of '
                         f'{", ".join([*CONTROLLERS, NO_CONTROLLER])} or "package.module:ClassName"')
    cparams = _mapping('controller parameters', controller.get('parameters'))
    if 'patient' in cparams or 'use_sim_time' in cparams:
        raise ValueError('controller parameters: patient and use_sim_time are set by the runner')

    patient = _mapping('patient', data.get('patient'))
    owned = sorted(RUNNER_OWNED_PATIENT_PARAMETERS & set(patient))
    if owned:
        raise ValueError(f'patient: {", ".join(owned)} is set by the runner (use the top-level '
                         'seed / real_time_factor keys, --rtf, --out or --no-record)')

    seed = data.get('seed', 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f'seed must be a non-negative integer, got {seed!r}')
    rtf = _number('real_time_factor', data.get('real_time_factor', DEFAULT_RTF), *RTF_RANGE)

    score = _mapping('score', data.get('score'))
    _no_unknown_keys('score', score, SCORE_KEYS)
    limits = score.get('pvn_limits_mmhg', DEFAULT_PVN_LIMITS_MMHG)
    if not isinstance(limits, list) or not limits:
        raise ValueError('score: pvn_limits_mmhg must be a non-empty list of pressures [mmHg]')
    limits = [_number('score: pvn_limits_mmhg', v, 0.0, low_open=True) for v in limits]
    total = sum(step['duration_s'] for step in protocol)
    skip = _number('score: skip_s', score.get('skip_s', 0.0), 0.0)
    if skip >= total:
        raise ValueError(f'score: skip_s ({skip:g} s) must be shorter than the protocol ({total:g} s)')

    name = data.get('name', name_default)
    if not isinstance(name, str) or not name or '/' in name or name.startswith('.'):
        raise ValueError(f'name must be a plain file-name-like string, got {short_repr(name)}')
    if len(os.fsencode(name)) > MAX_NAME_BYTES:
        raise ValueError(f'name too long: {len(os.fsencode(name))} bytes, at most {MAX_NAME_BYTES} '
                         '(it names the output folder and the bags, file names are limited to 255 bytes)')
    return Scenario(name=name, description=str(data.get('description', '')), seed=seed,
                    real_time_factor=rtf, patient=dict(patient), controller_type=ctype,
                    controller_parameters=dict(cparams), protocol=protocol,
                    pvn_limits_mmhg=limits, skip_s=skip, source=source)


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'scenario file not found: {path}')
    try:
        data = yaml.safe_load(path.read_bytes().decode('utf-8'))
    except UnicodeDecodeError as exc:
        raise ValueError(f'{path}: not UTF-8 text (byte {exc.start}: {exc.reason})') from None
    except yaml.YAMLError as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}'.replace('\n', ' ')) from None
    try:
        return parse_scenario(data, name_default=path.stem, source=path)
    except ValueError as exc:
        raise ValueError(f'{path}: {exc}') from None


def controller_class(ctype: str):
    """The Node class of a controller type (built-in name or "module:Class")."""
    target = CONTROLLERS.get(ctype, ctype)
    module_name, _, class_name = target.partition(':')
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f'controller {ctype!r}: cannot import {module_name}: {exc}') from None
    try:
        cls = getattr(module, class_name)
    except AttributeError:
        raise ValueError(f'controller {ctype!r}: {module_name} has no {class_name}') from None
    from rclpy.node import Node
    from af_hemo_ros.controllers.base import RateController
    if not (isinstance(cls, type) and issubclass(cls, Node)):
        raise ValueError(f'controller {ctype!r}: {target} is not a ROS node class (subclass '
                         'af_hemo_ros.controllers.base.RateController, docs/controllers.md)')
    if issubclass(cls, RateController) and cls.compute_rate_bpm is RateController.compute_rate_bpm:
        raise ValueError(f'controller {ctype!r}: {class_name} does not implement compute_rate_bpm '
                         '(RateController is the base class: subclass it)')
    return cls


# ---- one run ---------------------------------------------------------------------------------
@dataclass
class RunResult:
    label: str
    beats: scorecard.BeatLog
    wall_s: float
    sim_s: float                 # simulated in total
    sim_fast_s: float            # simulated at the requested factor, in wall_s
    max_lag_s: float             # largest simulated time the controller had not seen as beats
    bag_path: str | None
    commands_sent: int = 0
    notes: list[str] = field(default_factory=list)
    steps_requested_at_s: list[float] = field(default_factory=list)  # sim time of each set_exercise

    @property
    def achieved_rtf(self) -> float:
        return self.sim_fast_s / self.wall_s if self.wall_s > 0 else float('nan')


def _as_parameters(values: dict) -> list:
    from rclpy.parameter import Parameter
    return [Parameter(str(k), value=v) for k, v in values.items()]


class _Lockstep:
    """One thread, two executors: one patient callback, then every ready consumer callback.

    An executor wait round takes at most one message per subscription, and faster than real
    time one pacing tick of the patient can publish several beats: sharing one executor with
    the patient (or racing it from another thread), the controller's and the driver's beat
    queues fall behind the simulation, and more so the busier the machine is. Here everything the patient published in a tick (beats,
    /clock) is consumed — and the controller's sim-time timer has fired and its command is on
    its way — before the patient computes further. A busy machine lowers the achieved real-time
    factor, never the loop's timing in simulation time: the patient's stream is held at most
    LOCKSTEP_BEATS_AHEAD beats past the last beat everyone has seen (``seen_beat_index``), so
    however busy the machine, the controller sees the patient within a few beats
    (``max_lag_s`` measures it).
    """

    def __init__(self, context, patient, consumers_executor, lag_s, seen_beat_index):
        from rclpy.executors import SingleThreadedExecutor
        self.patient = patient
        self.patient_executor = SingleThreadedExecutor(context=context)
        self.patient_executor.add_node(patient)
        self.consumers = consumers_executor
        self._lag_s = lag_s
        self._seen_beat_index = seen_beat_index
        self.max_lag_s = 0.0

    def step(self, timeout_s: float = 0.05) -> None:
        self.patient.stream.hold_before_beat(self._seen_beat_index() + 1 + LOCKSTEP_BEATS_AHEAD)
        self.patient_executor.spin_once(timeout_sec=timeout_s)
        # before the consumers catch up: how far the patient got past what they had seen
        self.max_lag_s = max(self.max_lag_s, self._lag_s())
        self.drain()

    def drain(self) -> None:
        """Run consumer callbacks until a whole wait round finds nothing ready.

        (With a zero timeout rclpy ends each wait round with TimeoutException, after at most
        one message per subscription, whether or not it found work.)
        """
        from rclpy.executors import ShutdownException, TimeoutException
        done = 0
        while done < MAX_CALLBACKS_PER_DRAIN:
            in_round = 0
            try:
                while True:
                    handler, _, _ = self.consumers.wait_for_ready_callbacks(timeout_sec=0.0)
                    handler()
                    if handler.exception() is not None:
                        raise handler.exception()
                    in_round += 1
            except TimeoutException:
                pass
            except ShutdownException:
                return
            if in_round == 0:
                return
            done += in_round

    def until(self, done, timeout_s: float) -> bool:
        """Step until ``done()`` or timeout_s of wall time; returns done()."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return False
            self.step()
        return True

    def shutdown(self) -> None:
        self.patient_executor.shutdown()


def run_once(scenario: Scenario, *, label: str, with_controller: bool, rtf: float,
             out_dir: Path, record: bool = True, external_controller: bool = False,
             external_timeout_s: float = 120.0,
             patient_name: str = PATIENT_NODE_NAME) -> RunResult:
    """Run the protocol once (fresh context, fresh patient) and collect its beats.

    The patient starts at 1x while the recording, the first step and (controlled runs) the
    controller's first command are set up, then runs at ``rtf``. ``external_controller``:
    start no controller; wait (up to external_timeout_s of wall time) until another node
    publishes on <patient>/heart_rate_command, then start the patient.
    """
    import rclpy
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from af_hemo_msgs.msg import BeatMetrics, PatientEvent
    from af_hemo_msgs.srv import SetExercise, StartRecording
    from af_hemo_ros.ros.qos import SUBSCRIBER_QOS
    from std_srvs.srv import Trigger

    patient_fqn = f'/{patient_name}'
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)   # driver + controller
    nodes = []
    loop: _Lockstep | None = None
    patient = None
    beats = scorecard.BeatLog()
    events: list = []
    notes: list[str] = []
    result_bag = None
    try:
        driver = rclpy.create_node(f'scenario_driver_{label}', context=context)
        nodes.append(driver)
        driver_seen = [-1]          # beat_index of the driver's latest beat

        def on_driver_beat(msg) -> None:
            beats.append(msg)
            driver_seen[0] = msg.beat_index

        driver.create_subscription(BeatMetrics, f'{patient_fqn}/beat', on_driver_beat, SUBSCRIBER_QOS)
        driver.create_subscription(PatientEvent, f'{patient_fqn}/events', events.append, SUBSCRIBER_QOS)
        set_exercise = driver.create_client(SetExercise, f'{patient_fqn}/set_exercise')
        set_params = driver.create_client(SetParameters, f'{patient_fqn}/set_parameters')
        start_rec = driver.create_client(StartRecording, f'{patient_fqn}/start_recording')
        stop_rec = driver.create_client(Trigger, f'{patient_fqn}/stop_recording')

        controller = None
        if with_controller and external_controller:
            _wait_for_external_controller(driver, executor, f'{patient_fqn}/heart_rate_command',
                                          external_timeout_s)
        elif with_controller:
            cls = controller_class(scenario.controller_type)
            overrides = {**scenario.controller_parameters, 'patient': patient_fqn,
                         'use_sim_time': True}
            controller = _make_node(cls, context, overrides, f'controller {scenario.controller_type}')
            nodes.append(controller)
        for node in nodes:
            executor.add_node(node)

        # publish_clock: /clock also at 1x, which use_sim_time controllers need. An external
        # controller is not in lockstep with the patient: at 50x the node's default command
        # timeout (5 s) is 0.1 s of wall time, so it gets a longer one unless the scenario sets it.
        defaults = {'heart_rate_command_timeout_s': EXTERNAL_COMMAND_TIMEOUT_S} \
            if external_controller else {}
        patient_overrides = {**defaults, **scenario.patient, 'seed': scenario.seed,
                             'publish_clock': True,
                             'real_time_factor': START_RTF, 'recording_dir': str(out_dir)}
        patient = _make_patient(context, patient_overrides, patient_name)
        # Its events go to the bag; keep the terminal for the score card.
        patient.get_logger().set_level(LoggingSeverity.WARN)

        def seen_until_s() -> float:
            """End of the latest beat the controller (or, without one, the driver) has seen."""
            last = getattr(controller, 'beat', None)
            if last is not None:
                return last.t_start_s + last.rr_s
            return beats.columns['t_start_s'][-1] + beats.columns['rr_s'][-1] if len(beats) else 0.0

        def seen_beat_index() -> int:
            """The latest beat both the driver and the (in-process) controller have seen (-1:
            none yet). Both subscribed before the patient existed, in the same process, so
            they miss none of its beats."""
            last = getattr(controller, 'beat', None)
            if controller is None:
                return driver_seen[0]
            return min(driver_seen[0], last.beat_index if last is not None else -1)

        loop = _Lockstep(context, patient, executor,
                         lambda: patient.sim_time_ns() / NS_PER_S - seen_until_s(), seen_beat_index)

        def call(client, request, what: str, timeout_s: float = 5.0):
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise CliError(f'{what}: service {client.srv_name} not available')
            future = client.call_async(request)
            if not loop.until(future.done, timeout_s):
                raise CliError(f'{what}: no answer from {client.srv_name}')
            return future.result()

        if record:
            if start_rec.wait_for_service(timeout_sec=2.0):
                name = _free_name(out_dir, f'{scenario.name}_{label}')
                resp = call(start_rec, StartRecording.Request(name=name), 'start recording')
                if resp.success:
                    result_bag = resp.path
                else:
                    notes.append(f'recording refused: {resp.message}')
            else:
                notes.append('the patient offers no start_recording service: no MCAP written')

        step_starts = []
        t = 0.0
        for step in scenario.protocol:
            step_starts.append(t)
            t += step['duration_s']
        t_total = t
        requested_at: list[float] = []

        def beats_until_s() -> float:
            return beats.columns['t_start_s'][-1] + beats.columns['rr_s'][-1] if len(beats) else 0.0

        def request_step(i: int) -> None:
            step = scenario.protocol[i]
            at = beats_until_s()
            resp = call(set_exercise, SetExercise.Request(met=step['met'], ramp_s=step['ramp_s']),
                        f'protocol step {i + 1}')
            if not resp.success:
                raise CliError(f'protocol step {i + 1} refused: {resp.message}')
            requested_at.append(at)

        request_step(0)
        next_step = 1
        if with_controller:
            # At 50x a second of wall time is 50 s of simulation: let the controller's first
            # command reach the patient (discovery, first beat) at 1x before speeding up.
            if not loop.until(lambda: any(e.kind == 'heart_rate_command' for e in events),
                              HANDSHAKE_TIMEOUT_S):
                notes.append(f'the controller sent no command within {HANDSHAKE_TIMEOUT_S:g} s '
                             'of start-up (1x); running anyway')
        sim_fast_from = beats_until_s()
        speed = call(set_params, SetParameters.Request(parameters=[
            Parameter('real_time_factor', value=float(rtf)).to_parameter_msg()]),
            'set real_time_factor')
        if not speed.results[0].successful:
            raise CliError(f'real_time_factor {rtf:g} refused: {speed.results[0].reason}')

        loop.max_lag_s = 0.0
        wall_start = time.monotonic()
        last_progress = last_check = wall_start
        n_seen = 0
        while beats_until_s() < t_total:
            if len(beats) > n_seen:
                n_seen, last_progress = len(beats), time.monotonic()
            elif time.monotonic() - last_progress > STALL_TIMEOUT_S:
                raise CliError(f'no beat from {patient_fqn} for {STALL_TIMEOUT_S:g} s of wall time '
                               f'(simulated {beats_until_s():.1f} of {t_total:g} s)')
            if next_step < len(scenario.protocol) and beats_until_s() >= step_starts[next_step]:
                request_step(next_step)
                next_step += 1
            loop.step()
            if time.monotonic() - last_check > 1.0:
                last_check = time.monotonic()
                _check_single_patient(driver, f'{patient_fqn}/beat')
        wall_s = time.monotonic() - wall_start
        sim_now = beats_until_s()
        max_lag_s = loop.max_lag_s
        if max_lag_s > LAG_WARNING_S:
            notes.append(f'the machine was too busy for {rtf:g}x: the patient ran up to '
                         f'{max_lag_s:.1f} s of simulation ahead of what the controller had seen '
                         '(a late loop); a lower --rtf keeps it tight')

        if result_bag is not None:
            resp = call(stop_rec, Trigger.Request(), 'stop recording', timeout_s=10.0)
            if not resp.success:
                notes.append(f'stop_recording: {resp.message}')
        return RunResult(label=label, beats=beats, wall_s=wall_s, sim_s=sim_now,
                         sim_fast_s=sim_now - sim_fast_from, max_lag_s=max_lag_s,
                         bag_path=result_bag, notes=notes, steps_requested_at_s=requested_at,
                         commands_sent=getattr(controller, 'commands_sent', 0))
    finally:
        if loop is not None:
            loop.shutdown()
        if patient is not None:
            patient.close()          # stop pacing, finish the bag if still recording
            patient.destroy_node()
        for node in reversed(nodes):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def _wait_for_external_controller(driver, executor, topic: str, timeout_s: float) -> None:
    executor.add_node(driver)
    print(f'  waiting up to {timeout_s:g} s for a controller publishing on {topic} '
          '(run it with use_sim_time:=true) ...', flush=True)
    deadline = time.monotonic() + timeout_s
    while driver.count_publishers(topic) == 0:
        if time.monotonic() > deadline:
            raise CliError(f'no controller published on {topic} within {timeout_s:g} s')
        executor.spin_once(timeout_sec=0.1)
    executor.remove_node(driver)


def _free_name(directory: Path, name: str) -> str:
    """``name``, or ``name_2``, ``name_3``... if a bag of that name is already in ``directory``."""
    candidate, k = name, 1
    while (directory / candidate).exists():
        k += 1
        candidate = f'{name}_{k}'
    return candidate


def _check_single_patient(node, beat_topic: str) -> None:
    """Another patient with the same name on this ROS domain would mix its beats into ours."""
    publishers = node.count_publishers(beat_topic)
    if publishers > 1:
        raise CliError(f'{publishers} publishers on {beat_topic}: another virtual_patient is running '
                       f'on ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}; stop it or run '
                       'the scenario on another domain (export ROS_DOMAIN_ID=...)')


def _make_node(cls, context, overrides: dict, what: str, **kwargs):
    """Construct a node with parameter overrides; user errors become ValueError."""
    from rclpy.exceptions import (InvalidNamespaceException, InvalidParameterTypeException,
                                  InvalidParameterValueException, ParameterException)
    try:
        node = cls(context=context, parameter_overrides=_as_parameters(overrides), **kwargs)
    except (InvalidParameterValueException, InvalidParameterTypeException, ParameterException,
            InvalidNamespaceException, TypeError, ValueError) as exc:
        raise ValueError(f'{what}: {exc}') from None
    unknown = [name for name in overrides if not node.has_parameter(name)]
    if unknown:
        node.destroy_node()
        raise ValueError(f'{what}: unknown parameter(s) {", ".join(sorted(unknown))}')
    return node


def _make_patient(context, overrides: dict, node_name: str = PATIENT_NODE_NAME):
    from af_hemo_ros.ros.node import VirtualPatientNode
    try:
        return _make_node(VirtualPatientNode, context, overrides, 'patient', node_name=node_name)
    except ValueError:
        raise
    except Exception as exc:  # e.g. the model finds no steady state for the start-up targets
        raise CliError(f'the patient could not start: {type(exc).__name__}: {exc}') from None


# ---- the command -----------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('file', help='scenario YAML file (see config/scenarios/)')
    parser.add_argument('--out', type=Path, default=None,
                        help='output directory for MCAP bags and scorecard.json '
                             '(default: results/scenarios/<name>_<UTC time>)')
    parser.add_argument('--rtf', type=float, default=None,
                        help=f'real-time factor, {RTF_RANGE[0]:g}..{RTF_RANGE[1]:g} '
                             f'(default: the file\'s real_time_factor, else {DEFAULT_RTF:g})')
    parser.add_argument('--no-controller-baseline', action='store_true',
                        help='skip the uncontrolled baseline run')
    parser.add_argument('--no-record', action='store_true', help='do not record MCAP bags')
    parser.add_argument('--external-controller', action='store_true',
                        help='start no controller: wait for your own node to publish on '
                             '/virtual_patient/heart_rate_command, then run the protocol')


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.file)
    external = args.external_controller
    if scenario.has_controller and not external:
        controller_class(scenario.controller_type)  # import errors surface before any run
    controlled = scenario.has_controller or external
    rtf = scenario.real_time_factor if args.rtf is None else _number('--rtf', args.rtf, *RTF_RANGE)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    out_dir = args.out or Path('results') / 'scenarios' / f'{scenario.name}_{stamp}'
    out_dir.mkdir(parents=True, exist_ok=True)
    out_dir = out_dir.resolve()

    controller_label = 'external' if external else scenario.controller_type
    plan = []
    if controlled:
        plan.append(('controlled', True))
    if not controlled or not args.no_controller_baseline:
        plan.append(('uncontrolled', False))
    print(f'scenario {scenario.name}: {len(scenario.protocol)} steps, {scenario.duration_s:g} s '
          f'simulated per run, controller {controller_label}, seed {scenario.seed}, '
          f'{rtf:g}x', flush=True)

    results = {}
    for label, with_controller in plan:
        # An external controller keeps publishing to /virtual_patient: the baseline patient
        # gets another name so that it stays uncontrolled.
        name = BASELINE_PATIENT_NODE_NAME if external and not with_controller else PATIENT_NODE_NAME
        res = run_once(scenario, label=label, with_controller=with_controller, rtf=rtf,
                       out_dir=out_dir, record=not args.no_record, external_controller=external,
                       patient_name=name)
        results[label] = res
        print(f'  {label}: {res.sim_fast_s:.1f} s simulated in {res.wall_s:.1f} s wall '
              f'({res.achieved_rtf:.1f}x), {len(res.beats)} beats'
              + (f', bag {res.bag_path}' if res.bag_path else ''), flush=True)
        for note in res.notes:
            print(f'  note: {note}', file=sys.stderr)

    runs = {}
    for label, res in results.items():
        runs[label] = {
            'score': scorecard.score_run(res.beats.arrays(), scenario.protocol,
                                         scenario.pvn_limits_mmhg, scenario.skip_s),
            'achieved_rtf': res.achieved_rtf, 'wall_s': res.wall_s, 'simulated_s': res.sim_s,
            'simulated_at_rtf_s': res.sim_fast_s, 'max_lag_s': res.max_lag_s,
            'bag': res.bag_path, 'commands_sent': res.commands_sent, 'notes': res.notes,
            'steps_requested_at_s': res.steps_requested_at_s,
        }
    title = (f'score card: {scenario.name} (controller {controller_label}, seed '
             f'{scenario.seed}, scored {scenario.skip_s:g}-{scenario.duration_s:g} s)')
    print()
    print(scorecard.format_card(runs, title))
    card = {
        'scenario': scenario.name, 'file': str(scenario.source) if scenario.source else None,
        'description': scenario.description, 'seed': scenario.seed,
        'real_time_factor_requested': rtf,
        'controller': {'type': controller_label,
                       'parameters': scenario.controller_parameters},
        'patient': scenario.patient, 'protocol': scenario.protocol,
        'pvn_limits_mmhg': scenario.pvn_limits_mmhg, 'skip_s': scenario.skip_s,
        'runs': runs,
    }
    json_path = out_dir / 'scorecard.json'
    scorecard.write_json(json_path, card)
    print(f'\nscore card written to {json_path}')
    figure = scorecard.write_timeline(
        out_dir / 'timeline.png', {label: res.beats for label, res in results.items()},
        scenario.skip_s, scenario.duration_s,
        {label: res.steps_requested_at_s for label, res in results.items()}, title)
    print(f'timeline ({", ".join(results)}) written to {figure}')
    return 0
