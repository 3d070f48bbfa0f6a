"""The virtual_patient node in-process: topics, rates, parameters, services, commands, /clock.

All nodes share one rclpy Context and executor (ros_helpers.RosHarness) on the test domain;
patients run faster than real time so the module stays fast.
"""
import math
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo, WaveformChunk
from af_hemo_msgs.srv import SetExercise, SetHeartRate, StartRecording
from af_hemo_ros.model import NumericalInstabilityError, Simulator, exercise_heart_rate
from af_hemo_ros.ros.node import VirtualPatientNode
from ros_helpers import LATCHED, RosHarness, stamp_ns

NS = 1_000_000_000
_counter = iter(range(1000))


@pytest.fixture(scope='module')
def ros():
    with RosHarness() as harness:
        yield harness


@pytest.fixture
def patient(ros):
    """Factory: start a patient in a fresh namespace; it is destroyed after the test."""
    started = []

    def start(simulator_factory=Simulator, **params):
        params.setdefault('real_time_factor', 20.0)
        ns = f'/p{next(_counter)}'
        node = VirtualPatientNode(context=ros.context, namespace=ns, simulator_factory=simulator_factory,
                                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        ros.add(node)
        started.append(node)
        return node, f'{ns}/virtual_patient'

    yield start
    for node in started:
        ros.remove(node)


def wait_beats(ros, log, n, timeout_s=15.0):
    start = len(log)
    assert ros.spin_until(lambda: len(log) >= start + n, timeout_s), f'fewer than {n} beats'
    return log.messages[start:]


def accepted_at_s(ros, node, events, kind):
    """Simulation time [s] at which the node accepted a change of ``kind``: its event's stamp.
    Beats starting at or after it have the change; the beat in progress then does not. (Beats
    received after a service reply may still be older ones, delivered late on a busy machine.)"""
    assert ros.spin_until(lambda: any(e.kind == kind for e in events), 10), f'no {kind} event'
    event = next(e for e in events if e.kind == kind)
    return (stamp_ns(event) - node.epoch_ns) / NS


def beats_from(ros, log, t_s, n, timeout_s=15.0):
    """The first ``n`` beats that start at or after simulation time ``t_s``."""
    later = lambda: [b for b in log.messages if b.t_start_s >= t_s - 1e-9]  # noqa: E731
    assert ros.spin_until(lambda: len(later()) >= n, timeout_s), f'fewer than {n} beats after {t_s} s'
    return later()[:n]


def test_topics_and_services_have_the_documented_types(ros, patient):
    node, name = patient()
    expected = {f'{name}/state': 'af_hemo_msgs/msg/HemodynamicState',
                f'{name}/waveforms': 'af_hemo_msgs/msg/WaveformChunk',
                f'{name}/beat': 'af_hemo_msgs/msg/BeatMetrics',
                f'{name}/info': 'af_hemo_msgs/msg/PatientInfo',
                f'{name}/events': 'af_hemo_msgs/msg/PatientEvent',
                f'{name}/heart_rate_command': 'std_msgs/msg/Float64',
                '/clock': 'rosgraph_msgs/msg/Clock'}
    types = ros.wait_for_topics(expected)
    for topic, type_name in expected.items():
        assert types.get(topic) == [type_name], topic
    expected_services = {f'{name}/set_exercise': 'af_hemo_msgs/srv/SetExercise',
                         f'{name}/set_heart_rate': 'af_hemo_msgs/srv/SetHeartRate',
                         f'{name}/reset': 'std_srvs/srv/Trigger',
                         f'{name}/start_recording': 'af_hemo_msgs/srv/StartRecording',
                         f'{name}/stop_recording': 'std_srvs/srv/Trigger'}
    services = lambda: dict(ros.probe.get_service_names_and_types())  # noqa: E731
    assert ros.spin_until(lambda: set(expected_services) <= set(services()), 5)
    for srv, type_name in expected_services.items():
        assert services()[srv] == [type_name], srv


def test_stream_rates_stamps_and_latched_info(ros, patient):
    node, name = patient(real_time_factor=10.0)
    states = ros.subscribe(HemodynamicState, f'{name}/state')
    chunks = ros.subscribe(WaveformChunk, f'{name}/waveforms')
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    assert ros.spin_until(lambda: len(states) >= 400 and len(beats) >= 3, 15)
    idx = np.array([m.sample_index for m in states])
    stamps = np.array([stamp_ns(m) for m in states])
    assert np.all(np.diff(idx) == 1)                                 # nothing lost or repeated
    assert np.all(np.diff(stamps) == 10_000_000)                     # exactly 100 Hz of sim time
    assert np.all(stamps == node.epoch_ns + idx * 10_000_000)        # stamp = epoch + t_sim
    assert [m.t_sim_s for m in states[:3]] == pytest.approx(idx[:3] / 100.0)
    # waveforms: 500 Hz, 50 ms chunks, contiguous
    firsts = [c.first_sample_index for c in chunks]
    assert all(len(c.p_lv) == 25 and c.sample_rate_hz == 500.0 for c in chunks)
    assert np.all(np.diff(firsts) == 25)
    assert stamp_ns(chunks[0]) == node.epoch_ns + firsts[0] * 2_000_000
    # beats stamped at their end
    for b in beats:
        assert abs(stamp_ns(b) - (node.epoch_ns + round((b.t_start_s + b.rr_s) * NS))) < 1000
        assert b.rhythm == 'af' and b.met == 1.0 and math.isfinite(b.co) and b.sv > 0
    # a late subscriber still gets the latched info
    infos = ros.subscribe(PatientInfo, f'{name}/info', LATCHED)
    assert ros.spin_until(lambda: len(infos) >= 1, 5)
    info = infos[-1]
    assert info.state_rate_hz == 100.0 and info.sample_rate_hz == 500.0
    assert info.real_time_factor == 10.0 and info.rhythm == 'af'
    assert 'p_lv' in info.signal_names and info.signal_units[info.signal_names.index('p_lv')] == 'mmHg'
    assert len(info.parameter_names) == len(info.parameter_values) == len(info.parameter_units) > 40
    assert info.parameter_units[info.parameter_names.index('C_sas')] == 'ml/mmHg'
    assert stamp_ns(info.epoch) == node.epoch_ns


def test_rates_are_configurable_and_change_at_a_beat_boundary(ros, patient, tmp_path):
    """The grid is checked on the node's own recording, which holds every state it published:
    a subscriber in this (shared, busy) process can fall 2 s behind a 20x patient and lose
    states from the publisher's history (seen under load: gaps of 0.36-1.02 s)."""
    from af_hemo_ros.recording.reader import RecordingReader
    from rclpy.serialization import deserialize_message
    node, name = patient(state_rate_hz=50, sample_rate_hz=200.0, waveform_chunk_s=0.1,
                         recording_dir=str(tmp_path))
    assert ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='rates')).success
    states = ros.subscribe(HemodynamicState, f'{name}/state')
    chunks = ros.subscribe(WaveformChunk, f'{name}/waveforms')
    assert ros.spin_until(lambda: len(states) >= 60 and len(chunks) >= 5, 10)
    assert all(len(c.p_lv) == 20 and c.sample_rate_hz == 200.0 for c in chunks)
    assert all(r.successful for r in ros.set_parameters(name, sample_rate_hz=500.0, state_rate_hz=100.0))
    n = len(states)
    assert ros.spin_until(lambda: len(states) >= n + 300, 10)
    assert ros.call(Trigger, f'{name}/stop_recording', Trigger.Request()).success
    states = [deserialize_message(m.data, HemodynamicState)
              for m in RecordingReader(str(tmp_path / 'rates')).messages(topics=[f'{name}/state'])]
    stamps = np.array([stamp_ns(m) for m in states])
    steps = np.diff(stamps)
    assert set(steps.tolist()) <= {10_000_000, 20_000_000}          # only the two grids
    assert steps[0] == 20_000_000
    # the new grid starts with the first state of the beat after the change; the step into it
    # is 10 or 20 ms, depending on where that beat starts on the old 20-ms grid
    beat = states[int(np.flatnonzero(steps == 10_000_000)[0]) + 1].beat_index
    first = next(i for i, m in enumerate(states) if m.beat_index == beat)
    assert np.all(steps[:first - 1] == 20_000_000) and np.all(steps[first:] == 10_000_000)  # one switch
    first_new = states[first]
    assert first_new.beat_index != states[first - 1].beat_index and first_new.t_in_beat_s < 0.01
    assert [m.sample_index for m in states[first:first + 3]] == [round(m.t_sim_s * 100) for m in states[first:first + 3]]
    assert chunks[-1].sample_rate_hz == 500.0 and len(chunks[-1].p_lv) == 50


def test_set_exercise_raises_heart_rate_and_output(ros, patient):
    node, name = patient(rhythm='paced')
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    events = ros.subscribe(PatientEvent, f'{name}/events')
    rest = wait_beats(ros, beats, 4)
    response = ros.call(SetExercise, f'{name}/set_exercise', SetExercise.Request(met=4.0, ramp_s=0.0))
    assert response.success, response.message
    t_accepted = accepted_at_s(ros, node, events, 'met')
    assert all(b.met == 1.0 for b in beats.messages if b.t_start_s < t_accepted)  # incl. the one in progress
    after = beats_from(ros, beats, t_accepted, 4)
    assert all(b.met == 4.0 for b in after)
    assert np.mean([b.heart_rate_bpm for b in after]) == pytest.approx(exercise_heart_rate(70.0, 4.0))
    assert np.mean([b.heart_rate_bpm for b in rest]) == pytest.approx(70.0)
    assert np.mean([b.co for b in after]) > np.mean([b.co for b in rest])
    assert ros.get_parameters(name, 'met') == {'met': 4.0}
    assert ros.spin_until(lambda: any(e.kind == 'met' for e in events), 5)
    event = next(e for e in events if e.kind == 'met')
    assert event.value == 4.0 and event.name == '~/set_exercise'
    # the parameter shows the change without applying it again: an echo would have been
    # published before the service's own event on the same (reliable, ordered) topic
    assert [e.name for e in events if e.kind == 'met'] == ['~/set_exercise']


def test_set_heart_rate_ramps_linearly(ros, patient):
    node, name = patient(rhythm='paced', real_time_factor=40.0)
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    events = ros.subscribe(PatientEvent, f'{name}/events')
    wait_beats(ros, beats, 2)
    response = ros.call(SetHeartRate, f'{name}/set_heart_rate',
                        SetHeartRate.Request(heart_rate_bpm=100.0, ramp_s=10.0, hold=False))
    assert response.success and response.mean_heart_rate_bpm == pytest.approx(100.0)
    # The ramp starts at the simulation time the node accepted the call, which its event is
    # stamped with; reading the node's clock after the reply would be late by however long
    # the reply took to arrive (the patient runs at 40x).
    assert ros.spin_until(lambda: any(e.kind == 'heart_rate' for e in events), 5)
    accepted = next(e for e in events if e.kind == 'heart_rate')
    t0 = (stamp_ns(accepted) - node.epoch_ns) / NS
    ramp = wait_beats(ros, beats, 22)
    targets = [b.mean_heart_rate_bpm for b in ramp]
    assert np.all(np.diff(targets) >= 0) and targets[-1] == pytest.approx(100.0)
    for b in ramp:      # each beat's target is the ramp's value at the beat start
        expected = 70.0 + 30.0 * min(max((b.t_start_s - t0) / 10.0, 0.0), 1.0)
        assert b.mean_heart_rate_bpm == pytest.approx(expected, abs=0.01 * 30)
    assert any(75.0 < t < 95.0 for t in targets)                     # really went through the middle
    assert ros.get_parameters(name, 'resting_heart_rate_bpm') == {'resting_heart_rate_bpm': 100.0}


def test_parameters_change_targets_and_integers_are_accepted(ros, patient):
    node, name = patient(rhythm='paced')
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    results = ros.set_parameters(name, met=6, resting_heart_rate_bpm=80)      # integers
    assert all(r.successful for r in results), [r.reason for r in results]
    assert ros.get_parameters(name, 'met', 'resting_heart_rate_bpm') == {
        'met': 6.0, 'resting_heart_rate_bpm': 80.0}
    b = wait_beats(ros, beats, 3)[-1]
    assert b.met == 6.0 and b.mean_heart_rate_bpm == pytest.approx(exercise_heart_rate(80.0, 6.0))
    results = ros.set_parameters(name, rhythm='sinus', seed=7)
    assert all(r.successful for r in results)
    assert ros.spin_until(lambda: beats[-1].rhythm == 'sinus', 10)


INVALID_PARAMETERS = [
    {'met': -3.0}, {'met': math.nan}, {'met': 9.0}, {'resting_heart_rate_bpm': 0.0},
    {'state_rate_hz': 0.0}, {'rhythm': 'foo'}, {'sample_rate_hz': 450.0},
    {'state_rate_hz': 30.0}, {'real_time_factor': 0.0}, {'met': 'four'}, {'seed': -1},
]


def test_invalid_parameters_are_rejected_and_change_nothing(ros, patient):
    node, name = patient()
    events = ros.subscribe(PatientEvent, f'{name}/events')
    names = ['met', 'resting_heart_rate_bpm', 'state_rate_hz', 'sample_rate_hz', 'rhythm',
             'real_time_factor']
    before = ros.get_parameters(name, *names)
    for values in INVALID_PARAMETERS:
        results = ros.set_parameters(name, **values)
        assert not any(r.successful for r in results), values
        assert all(r.reason for r in results), values
    ros.spin_for(0.2)
    assert ros.get_parameters(name, *names) == before
    assert len(events) == 0
    assert node.stream.state_decimation == 5 and node.setpoints.final().met == 1.0


def test_invalid_service_requests_are_rejected_and_change_nothing(ros, patient):
    node, name = patient()
    events = ros.subscribe(PatientEvent, f'{name}/events')
    for req in (SetExercise.Request(met=-3.0), SetExercise.Request(met=math.nan),
                SetExercise.Request(met=4.0, ramp_s=-1.0), SetExercise.Request(met=4.0, ramp_s=math.inf)):
        response = ros.call(SetExercise, f'{name}/set_exercise', req)
        assert not response.success and response.message
    for req in (SetHeartRate.Request(heart_rate_bpm=0.0), SetHeartRate.Request(heart_rate_bpm=math.nan),
                SetHeartRate.Request(heart_rate_bpm=300.0)):
        response = ros.call(SetHeartRate, f'{name}/set_heart_rate', req)
        assert not response.success and response.message
    ros.spin_for(0.2)
    assert len(events) == 0
    final = node.setpoints.final()
    assert (final.met, final.resting_heart_rate_bpm) == (1.0, 70.0)
    assert ros.get_parameters(name, 'met', 'resting_heart_rate_bpm') == {
        'met': 1.0, 'resting_heart_rate_bpm': 70.0}


def test_heart_rate_command_overrides_until_timeout(ros, patient):
    node, name = patient(rhythm='paced', real_time_factor=20.0, heart_rate_command_timeout_s=5.0)
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    events = ros.subscribe(PatientEvent, f'{name}/events')
    command = ros.publisher(Float64, f'{name}/heart_rate_command')
    assert ros.spin_until(lambda: command.get_subscription_count() > 0, 5)
    wait_beats(ros, beats, 1)                                  # subscriptions matched
    for bad in (math.nan, 0.0, -5.0, 300.0):                   # ignored
        command.publish(Float64(data=bad))
    ros.spin_for(0.1)
    assert not node.setpoints.command_active and len(events) == 0
    # Hold the stream at a beat boundary (simulation time stands still), command 110 bpm, and
    # release it for 4 beats (2.2 s of sim time < the 5 s timeout): however slowly this test
    # process runs, those 4 beats are commanded and the command does not expire in between.
    k = node.stream.beats_computed + 1
    node.stream.hold_before_beat(k)
    assert ros.spin_until(lambda: node.stream.beats_completed >= k, 10)
    command.publish(Float64(data=110.0))
    assert ros.spin_until(lambda: node.setpoints.command_active, 10)
    node.stream.hold_before_beat(k + 4)
    assert ros.spin_until(lambda: node.stream.beats_completed >= k + 4, 10)
    node.stream.hold_before_beat(None)
    assert ros.spin_until(lambda: len([b for b in beats if b.mean_heart_rate_bpm == 110.0]) >= 4, 10)
    commanded = [b for b in beats if b.mean_heart_rate_bpm == 110.0]
    assert [b.beat_index for b in commanded] == list(range(k, k + 4))
    assert all(b.heart_rate_bpm == pytest.approx(110.0) for b in commanded)
    # no more commands: after 5 s of sim time the exercise rule (70 bpm) is back
    assert ros.spin_until(lambda: len(events) >= 2 and beats[-1].mean_heart_rate_bpm == 70.0, 10)
    kinds = [(e.kind, e.new_value) for e in events]
    assert kinds[0] == ('heart_rate_command', '110') and kinds[1] == ('heart_rate_command', 'timeout')
    gap = (stamp_ns(events[1]) - stamp_ns(events[0])) / NS
    assert gap > 5.0


def test_use_sim_time_node_follows_clock_at_real_time_factor(ros, patient):
    node, name = patient(real_time_factor=10.0)
    listener = ros.add(ros_node_with_sim_time(ros))
    clocks = ros.subscribe(Clock, '/clock')
    assert ros.spin_until(lambda: len(clocks) > 5 and listener.get_clock().now().nanoseconds > 0, 10)
    sim0, wall0 = listener.get_clock().now().nanoseconds, time.monotonic()
    ros.spin_for(1.0)
    sim1, wall1 = listener.get_clock().now().nanoseconds, time.monotonic()
    speed = (sim1 - sim0) / NS / (wall1 - wall0)
    assert 7.0 < speed < 13.0, speed           # ~10x (tolerant: shared 2-core machine)
    # /clock is the patient's stamp clock, epoch + t_sim (the last one received may be a few
    # ticks old on a busy machine)
    assert 0 <= node.epoch_ns + node.sim_time_ns() - stamp_ns(clocks[-1].clock) < 5 * NS
    # changing real_time_factor re-anchors without a jump in sim time
    states = ros.subscribe(HemodynamicState, f'{name}/state')
    ros.spin_until(lambda: len(states) > 20, 5)
    assert all(r.successful for r in ros.set_parameters(name, real_time_factor=2.0))
    ros.spin_for(0.5)
    idx = np.array([m.sample_index for m in states])
    assert np.all(np.diff(idx) == 1)
    stamps = [stamp_ns(c.clock) for c in clocks]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))


def ros_node_with_sim_time(ros):
    import rclpy
    return rclpy.create_node('sim_time_listener', context=ros.context,
                             parameter_overrides=[Parameter('use_sim_time', value=True)])


class InjectedFailure(Simulator):
    """Fails the 4th beat it is asked for (counting across instances)."""

    calls = 0

    def step_beat(self, rr_s, sample_rate_hz=None):
        InjectedFailure.calls += 1
        if InjectedFailure.calls == 4:
            raise NumericalInstabilityError('injected instability', self.beat_index, self.t)
        return super().step_beat(rr_s, sample_rate_hz)


def test_numerical_error_is_reported_and_the_node_recovers(ros, patient):
    InjectedFailure.calls = 0
    node, name = patient(simulator_factory=InjectedFailure)
    events = ros.subscribe(PatientEvent, f'{name}/events')
    states = ros.subscribe(HemodynamicState, f'{name}/state')
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    assert ros.spin_until(lambda: any(e.kind == 'numerical_error' for e in events), 15)
    n = len(beats)
    wait_beats(ros, beats, 3)
    assert len(beats) >= n + 3
    error = next(e for e in events if e.kind == 'numerical_error')
    assert 'injected instability' in error.message and 'steady state' in error.message
    idx = np.array([m.sample_index for m in states])
    assert np.all(np.diff(idx) == 1)
    assert all(math.isfinite(m.p_lv) for m in states)


def test_reset_restores_start_targets(ros, patient):
    node, name = patient(met=2.0, rhythm='paced')
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    events = ros.subscribe(PatientEvent, f'{name}/events')
    assert ros.call(SetExercise, f'{name}/set_exercise', SetExercise.Request(met=6.0)).success
    wait_beats(ros, beats, 3)
    response = ros.call(Trigger, f'{name}/reset', Trigger.Request())
    assert response.success and 'reset' in response.message
    after = beats_from(ros, beats, accepted_at_s(ros, node, events, 'reset'), 3)
    assert all(b.met == 2.0 for b in after)
    assert ros.get_parameters(name, 'met') == {'met': 2.0}
    assert ros.spin_until(lambda: any(e.kind == 'reset' for e in events), 5)


def test_recording_writes_published_messages(ros, patient, tmp_path):
    from mcap.reader import make_reader
    node, name = patient(recording_dir=str(tmp_path))
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    response = ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='run1'))
    assert response.success, response.message
    assert not ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='x')).success
    command = ros.publisher(Float64, f'{name}/heart_rate_command')
    assert ros.spin_until(lambda: command.get_subscription_count() > 0, 10)
    command.publish(Float64(data=95.0))
    wait_beats(ros, beats, 3)
    stop = ros.call(Trigger, f'{name}/stop_recording', Trigger.Request())
    assert stop.success, stop.message
    assert not ros.call(Trigger, f'{name}/stop_recording', Trigger.Request()).success
    bag = tmp_path / 'run1'
    assert (bag / 'metadata.yaml').is_file()
    counts = {}
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            for _schema, channel, message in make_reader(f).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts.get(f'{name}/state', 0) > 100
    assert counts.get(f'{name}/beat', 0) >= 3
    assert counts.get(f'{name}/info', 0) >= 1
    assert counts.get(f'{name}/events', 0) >= 1          # the 'recording' start event
    assert counts.get(f'{name}/heart_rate_command', 0) == 1   # commands are kept too
    bad = ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='../x'))
    assert not bad.success and 'invalid' in bad.message


def test_one_parameter_call_restarts_the_rr_sequence_with_the_met_change(ros, patient):
    """met + resting HR + seed + rr_block_beats in one call: from one beat on, the study's RR
    series of that run, beat for beat; setting the same seed again restarts it again."""
    from af_hemo_ros.analysis.runner import RunSpec, rr_series_for
    # 20x, not 100x: on a loaded machine a 100x patient keeps its timer always ready and the
    # probe's subscriptions fall hundreds of beats behind (seen at load average 11)
    node, name = patient(real_time_factor=20.0, seed=2)
    beats = ros.subscribe(BeatMetrics, f'{name}/beat')
    events = ros.subscribe(PatientEvent, f'{name}/events')
    wait_beats(ros, beats, 2)
    results = ros.set_parameters(name, met=4.0, resting_heart_rate_bpm=80.0, seed=5, rr_block_beats=60)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert ros.spin_until(lambda: sum(b.met == 4.0 for b in beats) >= 40, 20)
    study = rr_series_for(RunSpec('x', 'af', 4.0, exercise_heart_rate(80.0, 4.0), beats=10, warmup=50, seed=5))
    first = next(i for i, b in enumerate(beats.messages) if b.met == 4.0)
    assert beats[first].resting_heart_rate_bpm == 80.0 and beats[first - 1].met == 1.0
    assert [b.rr_s for b in beats.messages[first:first + 40]] == study[:40].tolist()

    results = ros.set_parameters(name, seed=5)                    # same value: restart again
    assert results[0].successful
    assert ros.spin_until(lambda: any('set again' in e.message for e in events), 5)
    def restarted_at():
        rr = [b.rr_s for b in beats.messages[first + 1:]]
        return first + 1 + rr.index(study[0]) if study[0] in rr else None
    assert ros.spin_until(lambda: restarted_at() is not None and len(beats) >= restarted_at() + 10, 20)
    k = restarted_at()
    assert k >= first + 40
    assert [b.rr_s for b in beats.messages[k:k + 10]] == study[:10].tolist()
    kinds = {e.name: e.kind for e in events}
    assert kinds['seed'] == 'seed' and kinds['rr_block_beats'] == 'parameter'
    assert not ros.set_parameters(name, rr_block_beats=8)[0].successful


class RecordsTolerance(Simulator):
    seen: list = []

    def __init__(self, *args, rtol=None, **kwargs):
        RecordsTolerance.seen.append(rtol)
        super().__init__(*args, rtol=rtol, **kwargs)


def test_rtol_is_a_read_only_start_up_parameter_used_by_the_model(ros, patient):
    RecordsTolerance.seen = []
    node, name = patient(simulator_factory=RecordsTolerance, rtol=3e-4)
    assert RecordsTolerance.seen and set(RecordsTolerance.seen) == {3e-4}
    assert ros.get_parameters(name, 'rtol') == {'rtol': 3e-4}
    assert not ros.set_parameters(name, rtol=1e-4)[0].successful   # read-only
    node2, name2 = patient()
    assert ros.get_parameters(name2, 'rtol', 'rr_block_beats') == {'rtol': 1e-3, 'rr_block_beats': 8192}
