"""ROS-free parts of the virtual_patient: pacing clock, setpoints, beat stream, message batching.

The stream runs the real model; time is driven by hand (no wall clock involved).
"""
import math

import numpy as np
import pytest

from af_hemo_ros.model import (NumericalInstabilityError, Simulator, default_parameters,
                               exercise_heart_rate)
from af_hemo_ros.ros import conversion
from af_hemo_ros.patient.pacing import PacingClock
from af_hemo_ros.patient.setpoints import LinearRamp, Setpoints
from af_hemo_ros.patient.stream import CompletedBeat, PatientStream, SampleBlock, check_rates

NS = 1_000_000_000
EPOCH_NS = 1_700_000_000 * NS


class FakeSteadyClock:
    def __init__(self):
        self.ns = 5 * NS

    def __call__(self):
        return self.ns


# ---------------------------------------------------------------------------------------------
# pacing clock
# ---------------------------------------------------------------------------------------------
def test_clock_is_exact_after_ten_minutes_of_irregular_ticks():
    now = FakeSteadyClock()
    clock = PacingClock(1.0, now_ns=now)
    rng = np.random.default_rng(1)
    while now.ns < 5 * NS + 600 * NS:
        now.ns += int(rng.uniform(5e6, 15e6))      # jittery 100 Hz ticks
        clock.target_ns()
    assert clock.target_ns() == now.ns - 5 * NS      # integer arithmetic: no accumulated error


def test_changing_real_time_factor_does_not_jump():
    now = FakeSteadyClock()
    clock = PacingClock(1.0, now_ns=now)
    now.ns += 2 * NS
    assert clock.target_ns() == 2 * NS
    clock.set_real_time_factor(10.0)
    assert clock.target_ns() == 2 * NS              # continuous at the switch
    now.ns += NS
    assert clock.target_ns() == 12 * NS             # then 10x
    clock.set_real_time_factor(0.5)
    now.ns += 2 * NS
    assert clock.target_ns() == 13 * NS
    with pytest.raises(ValueError):
        clock.set_real_time_factor(0.0)
    assert clock.real_time_factor == 0.5


def test_rebase_drops_backlog():
    now = FakeSteadyClock()
    clock = PacingClock(2.0, now_ns=now)
    now.ns += 3 * NS
    assert clock.lag_wall_s(2 * NS) == pytest.approx(2.0)
    clock.rebase(2 * NS)
    assert clock.target_ns() == 2 * NS and clock.lag_wall_s(2 * NS) == 0.0


# ---------------------------------------------------------------------------------------------
# setpoints
# ---------------------------------------------------------------------------------------------
def test_linear_ramp():
    r = LinearRamp.constant(1.0).towards(4.0, t_now_s=10.0, duration_s=30.0)
    assert [r.value_at(t) for t in (0.0, 10.0, 25.0, 40.0, 100.0)] == [1.0, 1.0, 2.5, 4.0, 4.0]
    # a new ramp starts from where the old one is
    r2 = r.towards(1.0, t_now_s=25.0, duration_s=0.0)
    assert r2.value_at(25.0) == 1.0 and r2.start == 2.5


def test_setpoints_precedence_and_command_timeout():
    sp = Setpoints(1.0, 70.0, exercise_heart_rate, command_timeout_s=5.0)
    assert sp.at(0.0).mean_heart_rate_bpm == pytest.approx(70.0)
    sp.set_met(4.0, 0.0, 1.0)
    assert sp.at(1.0).mean_heart_rate_bpm == pytest.approx(exercise_heart_rate(70.0, 4.0))
    assert sp.command(110.0, 2.0) is True
    assert sp.command(115.0, 3.0) is False
    assert sp.at(3.0).source == 'command' and sp.at(3.0).mean_heart_rate_bpm == 115.0
    assert not sp.expire_command(8.0)                       # 5 s after the last command
    assert sp.expire_command(8.01)
    assert sp.at(9.0).source == 'exercise'
    sp.set_resting_heart_rate(80.0, 0.0, 9.0, hold=True)
    assert sp.at(9.0).mean_heart_rate_bpm == 80.0 and sp.at(9.0).source == 'hold'


@pytest.mark.parametrize('call', [
    lambda sp: sp.set_met(-3.0, 0.0, 0.0),
    lambda sp: sp.set_met(math.nan, 0.0, 0.0),
    lambda sp: sp.set_met(9.0, 0.0, 0.0),
    lambda sp: sp.set_met(4.0, -1.0, 0.0),
    lambda sp: sp.set_resting_heart_rate(0.0, 0.0, 0.0),
    lambda sp: sp.set_resting_heart_rate(math.inf, 0.0, 0.0),
    lambda sp: sp.command(math.nan, 0.0),
    lambda sp: sp.command(0.0, 0.0),
    lambda sp: sp.command(251.0, 0.0),
])
def test_setpoints_reject_invalid_and_change_nothing(call):
    sp = Setpoints(1.0, 70.0, exercise_heart_rate)
    before = (sp.met_ramp, sp.resting_ramp, sp.hold, sp.command_bpm)
    with pytest.raises(ValueError):
        call(sp)
    assert (sp.met_ramp, sp.resting_ramp, sp.hold, sp.command_bpm) == before


def test_check_rates():
    assert check_rates(100.0, 500.0) == 5
    for state, sample in ((100.0, 450.0), (0.0, 500.0), (100.0, 50.0), (math.nan, 500.0)):
        with pytest.raises(ValueError):
            check_rates(state, sample)


# ---------------------------------------------------------------------------------------------
# the stream (real model)
# ---------------------------------------------------------------------------------------------
def make_stream(met=1.0, hr=70.0, rhythm='af', factory=Simulator, **kw):
    sp = Setpoints(met, hr, exercise_heart_rate)
    return PatientStream(default_parameters(), sp, rhythm, 3, 100.0, 500.0,
                         simulator_factory=factory, **kw)


def drain(stream, t_end_s, step_s=0.0137):
    """Advance in irregular steps; return (blocks, beats, incidents)."""
    blocks, beats, incidents = [], [], []
    t = 0.0
    while t < t_end_s:
        t = min(t_end_s, t + step_s)
        res = stream.advance(round(t * NS))
        blocks += [i for i in res.items if isinstance(i, SampleBlock)]
        beats += [i for i in res.items if isinstance(i, CompletedBeat)]
        incidents += res.incidents
        assert res.reached_ns == round(t * NS)
    return blocks, beats, incidents


def indices_and_times(blocks):
    idx = np.concatenate([np.arange(b.first_index, b.first_index + len(b.samples)) for b in blocks])
    times = np.array([b.time_ns(j) for b in blocks for j in range(len(b.samples))])
    return idx, times


def test_stream_emits_every_sample_once_on_time():
    stream = make_stream()
    blocks, beats, _ = drain(stream, 6.0)
    idx, times = indices_and_times(blocks)
    assert idx[0] == 0 and np.all(np.diff(idx) == 1)              # gap-free, no duplicates
    assert np.array_equal(times, idx * 2_000_000)                 # exact 500 Hz grid (ns)
    assert times[-1] <= 6 * NS < times[-1] + 2_000_000            # everything due, nothing early
    assert all(np.all(np.isfinite(b.samples)) for b in blocks)
    # beats are contiguous and each is reported once it has ended
    assert len(beats) >= 4
    for a, b in zip(beats, beats[1:]):
        assert b.beat.t_start_ns == a.beat.t_end_ns and b.beat.beat_index == a.beat.beat_index + 1
    assert beats[-1].beat.t_end_ns <= 6 * NS


def test_state_messages_follow_the_state_grid():
    stream = make_stream()
    blocks, _, _ = drain(stream, 3.0)
    msgs = [m for b in blocks for m in conversion.state_messages(b, EPOCH_NS)]
    assert [m.sample_index for m in msgs] == list(range(len(msgs)))
    assert len(msgs) == 301                                        # 0..3 s at 100 Hz inclusive
    stamps = [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in msgs]
    assert stamps == [EPOCH_NS + k * 10_000_000 for k in range(len(msgs))]
    assert all(0.0 <= m.t_in_beat_s < 2.0 for m in msgs)
    assert msgs[0].rhythm == 'af' and msgs[0].met == 1.0


def test_waveform_chunks_are_aligned_and_complete():
    stream = make_stream()
    blocks, _, _ = drain(stream, 2.0)
    chunker = conversion.WaveformChunker(0.05)
    chunks = [c for b in blocks for c in chunker.add(b, EPOCH_NS)]
    assert all(len(c.p_lv) == 25 for c in chunks)
    assert [c.first_sample_index for c in chunks] == [25 * i for i in range(len(chunks))]
    n_samples = sum(len(b.samples) for b in blocks)
    assert len(chunks) == n_samples // 25
    # values are the model's samples
    lv = np.concatenate([b.samples[:, conversion._SIGNAL_COLUMN['p_lv']] for b in blocks])
    assert np.array_equal(np.concatenate([np.asarray(c.p_lv) for c in chunks]), lv[:len(chunks) * 25])


def test_met_change_applies_at_next_beat_boundary():
    stream = make_stream(rhythm='paced')
    _, beats, _ = drain(stream, 3.0)
    in_progress = stream.current_beat
    stream.setpoints.set_met(4.0, 0.0, 3.0)
    _, later, _ = drain_from(stream, 3.0, 8.0)
    assert later[0].beat == in_progress and later[0].beat.targets.met == 1.0   # unchanged mid-beat
    assert all(b.beat.targets.met == 4.0 for b in later[1:])
    assert later[-1].beat.rr_s == pytest.approx(60.0 / exercise_heart_rate(70.0, 4.0))
    assert later[-1].metrics.heart_rate_bpm == pytest.approx(90.0)


def drain_from(stream, t0, t1, step_s=0.0137):
    blocks, beats, incidents = [], [], []
    t = t0
    while t < t1:
        t = min(t1, t + step_s)
        res = stream.advance(round(t * NS))
        blocks += [i for i in res.items if isinstance(i, SampleBlock)]
        beats += [i for i in res.items if isinstance(i, CompletedBeat)]
        incidents += res.incidents
    return blocks, beats, incidents


class FailingSimulator(Simulator):
    """Raises NumericalInstabilityError on the given step_beat calls (counted across instances)."""

    calls = 0
    fail_on = set()

    def step_beat(self, rr_s, sample_rate_hz=None):
        FailingSimulator.calls += 1
        if FailingSimulator.calls in FailingSimulator.fail_on:
            raise NumericalInstabilityError('injected', self.beat_index, self.t)
        return super().step_beat(rr_s, sample_rate_hz)


def test_numerical_error_resets_to_steady_state_without_a_gap():
    FailingSimulator.calls, FailingSimulator.fail_on = 0, {4}
    stream = make_stream(factory=FailingSimulator)
    blocks, beats, incidents = drain(stream, 8.0)
    assert [i.kind for i in incidents if i.kind != 'warning'] == ['numerical_error']
    assert 'injected' in incidents[-1].message
    idx, times = indices_and_times(blocks)
    assert np.all(np.diff(idx) == 1) and np.all(np.diff(times) > 0)
    assert np.all(np.diff(times) <= 2_000_000)                    # no hole in the stream
    assert all(np.all(np.isfinite(b.samples)) for b in blocks)
    assert len(beats) >= 6 and all(np.diff([b.beat.beat_index for b in beats]) == 1)


def test_repeated_failures_restore_start_targets():
    FailingSimulator.calls, FailingSimulator.fail_on = 0, {3, 4, 5}
    restored = []
    stream = make_stream(factory=FailingSimulator, on_restore_start=lambda: restored.append(1))
    _, beats, incidents = drain(stream, 6.0)
    errors = [i for i in incidents if i.kind == 'numerical_error']
    assert len(errors) == 3 and errors[-1].restored_start and restored == [1]
    assert beats[-1].beat.t_end_ns <= 6 * NS


def test_reset_restarts_circulation_and_keeps_time_running():
    stream = make_stream(rhythm='paced')
    drain(stream, 4.0)
    stream.setpoints.set_met(6.0, 0.0, 4.0)
    blocks1, _, _ = drain_from(stream, 4.0, 8.0)
    stream.setpoints.set_met(1.0, 0.0, 8.0)
    stream.request_reset()
    blocks2, beats2, _ = drain_from(stream, 8.0, 12.0)
    idx, times = indices_and_times(blocks1 + blocks2)
    assert np.all(np.diff(idx) == 1) and np.all(np.diff(times) == 2_000_000)
    assert beats2[-1].beat.targets.met == 1.0
    assert beats2[-1].metrics.heart_rate_bpm == pytest.approx(70.0)


# ---------------------------------------------------------------------------------------------
# RR sequence restarts (seed / rr_block_beats): the study's run series, beat for beat
# ---------------------------------------------------------------------------------------------
def test_rr_restart_with_met_change_reproduces_the_study_series_beat_for_beat():
    from af_hemo_ros.patient.rhythm import AFRhythm
    from af_hemo_ros.analysis.runner import RunSpec, rr_series_for
    stream = make_stream()
    _, before, _ = drain(stream, 3.0, step_s=0.5)
    # requested between two beats: all take effect together at the next beat boundary
    stream.set_rhythm('af', seed=11, rr_block_beats=200)
    stream.setpoints.set_met(4.0, 0.0, stream.reached_ns / NS)
    _, beats, _ = drain_beats(stream, 200)
    changed = [i for i, b in enumerate(beats) if b.beat.targets.met == 4.0]
    first = changed[0]
    assert changed == list(range(first, len(beats)))               # one boundary, then all at 4 MET
    rr = np.array([b.beat.rr_s for b in beats[first:first + 200]])
    hr = exercise_heart_rate(70.0, 4.0)
    study = rr_series_for(RunSpec('SHR 4 MET', 'af', 4.0, hr, beats=150, warmup=50, seed=11))
    assert np.array_equal(rr, study)                               # identical floats
    assert np.array_equal(rr, AFRhythm(11, block_beats=200, overlap_beats=100).rr_series(hr, 200))
    # before the boundary: the old stream (seed 3, default block), unaffected by the request
    old = AFRhythm(3).rr_series(70.0, first + len(before))
    assert np.array_equal(np.array([b.beat.rr_s for b in before + beats[:first]]), old)


def test_setting_the_same_seed_again_restarts_the_sequence():
    stream = make_stream()
    _, a, _ = drain_beats(stream, 5)
    stream.set_rhythm('af', seed=3)
    _, b, _ = drain_beats(stream, 8)
    first = next(i for i, x in enumerate(b) if x.beat.rr_s == a[0].beat.rr_s)
    assert first <= 1                                              # the beat in progress, then the restart
    assert [x.beat.rr_s for x in b[first:first + 5]] == [x.beat.rr_s for x in a]


def test_rr_block_beats_is_validated_and_a_bad_value_changes_nothing():
    from af_hemo_ros.patient.stream import check_rr_block_beats, make_rr_generator
    stream = make_stream()
    for bad in (15, 1 << 21, 100.5, True, '200'):
        with pytest.raises(ValueError):
            stream.set_rhythm('af', seed=5, rr_block_beats=bad)
        with pytest.raises(ValueError):
            check_rr_block_beats(bad)
    assert stream.seed == 3 and stream.rr_block_beats == 8192 and not stream._pending_rhythm
    with pytest.raises(ValueError):
        make_stream(rr_block_beats=8)
    assert make_rr_generator('paced', 1, 16).rr_series(60.0, 3).tolist() == [1.0, 1.0, 1.0]


def drain_beats(stream, n, step_s=1.0):
    """Advance until n more beats have completed; (blocks, beats, incidents)."""
    blocks, beats, incidents = [], [], []
    t = stream.reached_ns / NS
    while len(beats) < n:
        t += step_s
        res = stream.advance(round(t * NS))
        blocks += [i for i in res.items if isinstance(i, SampleBlock)]
        beats += [i for i in res.items if isinstance(i, CompletedBeat)]
        incidents += res.incidents
    return blocks, beats, incidents


def test_hold_before_beat_stops_at_that_boundary_and_loses_nothing():
    stream = make_stream()
    stream.hold_before_beat(3)
    blocks, beats = [], []
    for k in range(1, 17):                                              # 8 s of requests
        res = stream.advance(k * NS // 2)
        blocks += [i for i in res.items if isinstance(i, SampleBlock)]
        beats += [i for i in res.items if isinstance(i, CompletedBeat)]
    assert [b.beat.beat_index for b in beats] == [0, 1, 2] and stream.beats_computed == 3
    assert stream.reached_ns == beats[-1].beat.t_end_ns                # time stands at the boundary
    stream.set_rhythm('af', seed=9)                                     # applies to beat 3 exactly
    stream.hold_before_beat(None)
    more_blocks, more, _ = drain_beats(stream, 3)
    assert more[0].beat.beat_index == 3 and more[0].beat.t_start_ns == beats[-1].beat.t_end_ns
    from af_hemo_ros.patient.rhythm import AFRhythm
    assert more[0].beat.rr_s == AFRhythm(9).rr_series(70.0, 1)[0]
    idx, _ = indices_and_times(blocks + more_blocks)
    assert np.all(np.diff(idx) == 1)                                    # no sample lost or repeated
    with pytest.raises(ValueError):
        stream.hold_before_beat(-1)
