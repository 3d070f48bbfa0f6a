"""The beat-by-beat stepping API (docs/architecture.md) and its guarantees."""

import numpy as np
import pytest

from af_hemo_ros.model import (METRIC_NAMES, SIGNAL_NAMES, SIGNAL_UNITS, BeatResult,
                               NumericalInstabilityError, Simulator, default_parameters,
                               parameters_at_met, run_to_steady_state, summarize, total_volume)


@pytest.fixture(scope='module')
def base():
    return default_parameters()


def test_names_and_units():
    assert len(SIGNAL_NAMES) == 28 and set(SIGNAL_UNITS) == set(SIGNAL_NAMES)
    assert SIGNAL_NAMES[:3] == ('p_la', 'p_lv', 'p_ra') and SIGNAL_NAMES[-1] == 'theta_po'
    assert METRIC_NAMES[0] == 'beat_index' and 'sw_min' in METRIC_NAMES and len(METRIC_NAMES) == 24


def test_step_beat_samples_on_global_grid(base):
    sim = Simulator(base)
    fs = 500.0
    results = [sim.step_beat(rr, sample_rate_hz=fs) for rr in (0.8571, 0.6003, 0.7777, 0.5)]
    assert all(isinstance(r, BeatResult) for r in results)
    idx = np.concatenate([r.first_sample_index + np.arange(len(r.t)) for r in results])
    assert np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx)))      # gap-free, no duplicates
    t_all = np.concatenate([r.t for r in results])
    np.testing.assert_allclose(t_all, idx / fs)
    t0 = 0.0
    for r, rr in zip(results, (0.8571, 0.6003, 0.7777, 0.5)):
        assert r.samples.shape == (len(r.t), len(SIGNAL_NAMES))
        assert r.t[0] >= t0 - 1e-12 and r.t[-1] < t0 + rr
        assert r.metrics.t_start_s == pytest.approx(t0) and r.metrics.rr_s == rr
        t0 += rr
    assert sim.t == pytest.approx(t0) and sim.beat_index == 4
    assert [r.metrics.beat_index for r in results] == [0, 1, 2, 3]
    assert sim.step_beat(0.8).samples.shape == (0, len(SIGNAL_NAMES))   # no samples requested


def test_samples_and_metrics_agree_with_fast_path(base):
    a = Simulator(base)
    b = Simulator(base)
    rr = [0.8, 0.65, 0.9]
    ma = [a.step_beat(r, sample_rate_hz=250.0).metrics for r in rr]
    mb = b.run_beats(rr)
    for k, m in enumerate(ma):
        for name in METRIC_NAMES:
            assert getattr(m, name) == pytest.approx(mb[name][k], rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(a.state, b.state)


def test_set_parameters_next_beat_and_volume(base):
    sim = Simulator(base)
    sim.run_beats([0.857] * 3)
    p4 = parameters_at_met(base, 4.0)
    sim.set_parameters(p4)
    assert sim.parameters == p4
    y_before = sim.state
    sim.run_beats([0.667])
    assert total_volume(sim.state, p4) == pytest.approx(p4.stressed_volume_ml, rel=1e-9)
    assert not np.array_equal(sim.state, y_before)


def test_atria_switch_changes_left_atrial_filling(base):
    sr = Simulator(base, atria_active=True)
    af = Simulator(base, atria_active=False)
    msr = summarize(sr.run_beats([0.857] * 40)[-5:])
    maf = summarize(af.run_beats([0.857] * 40)[-5:])
    assert maf['SV']['mean'] < msr['SV']['mean']          # loss of the atrial kick
    sr.set_atria_active(False)
    assert not sr.atria_active


def test_reset_and_steady_state(base):
    sim = Simulator(base)
    y0 = sim.state
    sim.run_beats([0.857] * 5)
    sim.reset()
    assert sim.t == 0.0 and sim.beat_index == 0
    np.testing.assert_array_equal(sim.state, y0)
    n = sim.reset_to_steady_state(0.857)
    assert 5 <= n < 300 and sim.t == 0.0 and sim.beat_index == 0
    m1 = sim.run_beats([0.857] * 3)
    later = Simulator(base, rtol=1e-4)     # the tolerance steady states are found with
    later.run_beats([0.857] * 300)
    m2 = later.run_beats([0.857] * 3)
    for name in ('sv', 'p_sas_mean', 'p_pvn_mean', 'v_lved', 'p_lved'):   # default rtol: ~0.3 %
        assert m1[name].mean() == pytest.approx(m2[name].mean(), rel=5e-3)


def test_steady_state_detection_reports_failure(base):
    sim = Simulator(base)
    with pytest.raises(RuntimeError, match='no steady state'):
        run_to_steady_state(sim, 0.857, tol=1e-15, max_beats=15)


def test_volume_conserved_over_1000_beats(base):
    sim = Simulator(base, atria_active=False)
    v0 = sim.circulating_volume_ml()
    rng = np.random.default_rng(11)
    sim.run_beats(rng.uniform(0.4, 1.1, 1000))
    assert abs(sim.circulating_volume_ml() / v0 - 1.0) < 1e-6
    assert v0 == pytest.approx(base.stressed_volume_ml)


def test_instability_raises_with_beat_and_time_and_restores_state(base):
    sim = Simulator(base, method='rk4', dt_s=5e-5)
    sim.run_beats([0.857] * 2)
    y, t, k = sim.state, sim.t, sim.beat_index
    unstable = Simulator(base, method='rk4', dt_s=2e-2, initial_state=y)   # far too large a step
    with pytest.raises(NumericalInstabilityError) as info:
        unstable.run_beats([0.857] * 5)
    err = info.value
    assert err.beat_index == unstable.beat_index and 0.0 <= err.t <= 5 * 0.857
    assert np.all(np.isfinite(unstable.state))
    assert unstable.t == pytest.approx(0.857 * unstable.beat_index)   # left before the failed beat
    before = unstable.state
    with pytest.raises(NumericalInstabilityError):
        unstable.step_beat(0.857, sample_rate_hz=100.0)
    np.testing.assert_array_equal(unstable.state, before)
    assert (sim.t, sim.beat_index) == (t, k)


@pytest.mark.parametrize('rr', [0.0, -0.5, float('nan'), float('inf'), 0.2, 'x'])
def test_bad_rr_is_rejected_and_changes_nothing(base, rr):
    sim = Simulator(base)
    sim.run_beats([0.857])
    y, t = sim.state, sim.t
    with pytest.raises(ValueError, match='rr'):
        sim.step_beat(rr)
    with pytest.raises(ValueError):
        sim.run_beats([0.8, rr] if rr != 'x' else ['x'])
    np.testing.assert_array_equal(sim.state, y)
    assert sim.t == t and sim.beat_index == 1


def test_bad_options_rejected(base):
    with pytest.raises(ValueError, match='method'):
        Simulator(base, method='euler')
    with pytest.raises(ValueError, match='rtol'):
        Simulator(base, rtol=-1.0)
    with pytest.raises(ValueError, match='sample_rate_hz'):
        Simulator(base).step_beat(0.8, sample_rate_hz=0.0)
    with pytest.raises(ValueError, match='initial_state'):
        Simulator(base, initial_state=np.zeros(5))
    with pytest.raises(ValueError, match='parameters'):
        Simulator(base).set_parameters({'C_sas': 1.0})


def test_running_mean_timing_equals_beat_timing_at_constant_rr_and_differs_in_af(base):
    """timing_rr='running_mean' is the beat's RR at constant RR (so Table 2 cannot tell them
    apart) and smooths the activation durations when RR varies."""
    mean = base.replace(timing_rr='running_mean', timing_rr_beats=20.0)
    a, b = Simulator(base), Simulator(mean)
    ma, mb = a.run_beats([0.8] * 30), b.run_beats([0.8] * 30)
    assert np.array_equal(ma['p_lved'], mb['p_lved']) and np.array_equal(ma['sv'], mb['sv'])
    rr = np.random.default_rng(3).uniform(0.5, 1.1, 40)
    ra, rb = a.run_beats(rr), b.run_beats(rr)
    assert not np.allclose(ra['sv'], rb['sv'], rtol=1e-3)
    # the running mean is state: stepping beat by beat equals one call
    c = Simulator(mean)
    c.run_beats([0.8] * 30)
    rc = np.concatenate([c.run_beats([r]) for r in rr])
    assert np.allclose(rc['sv'], rb['sv'], rtol=1e-12)


def test_timing_law_exponents(base):
    from af_hemo_ros.model.heart import activation_durations, atrial_timing
    timing = np.array([0.3, 0.15, 0.91, 0.09, 0.25, 0.0, 0.0])
    vcp, vrp, lead, width = activation_durations(0.64, timing)
    assert vcp == pytest.approx(0.3 * 0.64 ** 0.25) and vrp == pytest.approx(0.15 * 0.64 ** 0.25)
    assert lead == pytest.approx(0.09) and width == pytest.approx(0.09)      # fixed in seconds
    onset, w = atrial_timing(0.5, 0.91, 0.09, 0.5, rr_timing_s=0.64)
    assert onset == pytest.approx(0.5 - 0.09 * 0.8) and w == pytest.approx(0.09 * 0.8)
    # the atrial exponent changes sinus rhythm (active atria), not AF (passive atria)
    sqrt_law = base.replace(atrial_timing_exponent=0.5, atrial_width_exponent=0.5)
    fixed = base.replace(atrial_timing_exponent=0.0, atrial_width_exponent=0.0)
    sr = [Simulator(p, atria_active=True).run_beats([0.5] * 5)['p_lved'][-1] for p in (sqrt_law, fixed)]
    af = [Simulator(p, atria_active=False).run_beats([0.5] * 5)['p_lved'][-1] for p in (sqrt_law, fixed)]
    assert sr[0] != sr[1] and af[0] == af[1]
