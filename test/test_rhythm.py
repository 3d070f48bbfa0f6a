"""RR-interval generators: AF EMG statistics, 1/f spectrum, reproducibility, rate changes."""
import math
import warnings

import numpy as np
import pytest
from scipy import signal, stats

from af_hemo_ros.patient.rhythm import (
    AF_CV, AFRhythm, PacedRhythm, PinkNoiseStream, SinusRhythm, af_feasible_hr_range_bpm,
    af_rr_parameters, emg_skewness, make_rhythm,
)

# study.md Table 3 (mu, sigma, gamma) at the eight AF rates of the paper
TABLE3 = {
    70: (0.8571, 0.2057, 6.7143), 90: (0.6667, 0.16, 8.4667), 110: (0.5455, 0.1309, 9.5818),
    130: (0.4615, 0.1108, 10.3538), 100: (0.6, 0.1440, 9.08), 120: (0.5, 0.12, 10.0),
    140: (0.4286, 0.1029, 10.6571), 160: (0.3750, 0.09, 11.15),
}


@pytest.mark.parametrize('hr', sorted(TABLE3))
def test_parameters_match_table3(hr):
    p = af_rr_parameters(hr)
    mu, sigma, gamma = TABLE3[hr]
    assert float(p.mu_s) == pytest.approx(mu, abs=6e-5)
    assert float(p.sigma_s) == pytest.approx(sigma, abs=6e-5)
    assert float(p.gamma_hz) == pytest.approx(gamma, abs=6e-5)
    assert not bool(p.fallback)
    # moment matching (model.md §3.2), from the unrounded values
    assert float(p.mu_g_s) == pytest.approx(float(p.mu_s) - 1 / float(p.gamma_hz), abs=1e-12)
    assert float(p.sigma_g_s) == pytest.approx(
        math.sqrt(float(p.sigma_s) ** 2 - 1 / float(p.gamma_hz) ** 2), abs=1e-12)


@pytest.mark.parametrize('hr, mu_g, sigma_g', [(70, 0.708, 0.142), (100, 0.490, 0.093),
                                                (130, 0.365, 0.054), (160, 0.285, 0.008)])
def test_gaussian_part_matches_model_md(hr, mu_g, sigma_g):
    p = af_rr_parameters(hr)
    assert float(p.mu_g_s) == pytest.approx(mu_g, abs=6e-4)
    assert float(p.sigma_g_s) == pytest.approx(sigma_g, abs=6e-4)


def test_feasible_range():
    lo, hi = af_feasible_hr_range_bpm()
    assert 49.3 < lo < 49.6 and 160.3 < hi < 160.81
    assert all(lo < hr < hi for hr in TABLE3)


@pytest.mark.parametrize('hr', [70, 100, 130, 160])
def test_af_series_mean_sd_cv_skew(hr):
    n = 8192 * 8
    skews, cvs = [], []
    for seed in range(4):
        rr = AFRhythm(seed=seed, rr_min_s=None).rr_series(hr, n)
        mu = 60.0 / hr
        assert rr.mean() == pytest.approx(mu, rel=5e-3)
        assert rr.std() == pytest.approx(AF_CV * mu, rel=2e-2)
        cvs.append(rr.std() / rr.mean())
        skews.append(stats.skew(rr))
    p = af_rr_parameters(hr)
    assert np.mean(cvs) == pytest.approx(AF_CV, abs=3e-3)
    # EMG skewness follows from sigma_G and gamma: checks the gamma law is in the series
    assert np.mean(skews) == pytest.approx(emg_skewness(float(p.sigma_g_s), float(p.gamma_hz)), rel=0.08)


def test_skewness_distinguishes_gamma():
    """The skew test would fail with a wrong gamma: 70 and 160 bpm differ by far more than the tolerance."""
    assert emg_skewness(*[float(x) for x in (af_rr_parameters(160).sigma_g_s, af_rr_parameters(160).gamma_hz)]) > 1.8
    assert emg_skewness(*[float(x) for x in (af_rr_parameters(70).sigma_g_s, af_rr_parameters(70).gamma_hz)]) < 0.8


def _psd_slope(x, nperseg=1024, fmin=4 / 1024, fmax=0.25):
    f, pxx = signal.welch(x, nperseg=nperseg, window='hann', detrend=False)
    m = (f >= fmin) & (f <= fmax)
    return np.polyfit(np.log(f[m]), np.log(pxx[m]), 1)[0]


def test_pink_stream_unit_variance_and_1f_slope_across_joins():
    # small blocks so that the test series crosses many joins
    stream = PinkNoiseStream(np.random.default_rng(7), block_beats=2048, overlap_beats=128)
    z = stream.take(2048 * 32)
    assert abs(z.mean()) < 0.05
    assert z.std() == pytest.approx(1.0, abs=0.03)
    assert _psd_slope(z) == pytest.approx(-1.0, abs=0.12)
    # white noise would give 0, so the test discriminates
    assert abs(_psd_slope(np.random.default_rng(1).standard_normal(z.size))) < 0.1


def test_pink_stream_join_keeps_variance():
    """Across many streams, the variance at the crossfade samples stays ~1 (no dip, no step).

    Per-block standardization of 1/f noise lifts the ensemble variance a little near any block
    edge (~4 % here); the join must not be worse than that.
    """
    block, overlap = 2048, 128
    z = np.array([PinkNoiseStream(np.random.default_rng(s), block, overlap).take(block + 2 * overlap)
                  for s in range(300)])
    var = z.var(axis=0)
    var_join = var[block:block + overlap].mean()
    var_edge = var[:overlap].mean()              # start of the first block: no crossfade
    assert var_join == pytest.approx(1.0, abs=0.06)
    assert var_join < var_edge + 0.03
    assert var[overlap:block].mean() == pytest.approx(1.0, abs=0.03)
    # consecutive samples across the join stay as close as inside a block (no step)
    step_join = np.abs(np.diff(z[:, block - 4:block + overlap + 4], axis=1)).mean()
    step_inside = np.abs(np.diff(z[:, 500:1500], axis=1)).mean()
    assert step_join < 1.1 * step_inside


def test_gaussian_part_of_rr_is_pink():
    """Recover the Gaussian part tau of an AF series (same seed, the exponential part removed)."""
    hr = 100
    gen = AFRhythm(seed=11, rr_min_s=None)
    rr = gen.rr_series(hr, 8192 * 4)
    p = gen.parameters(hr)
    # rebuild e_n: a second generator with the same seed at another rate shares z_n and e_n,
    # so the pair of equations separates them
    rr2 = AFRhythm(seed=11, rr_min_s=None).rr_series(150, rr.size)
    p2 = af_rr_parameters(150)
    a = np.array([[float(p.sigma_g_s), 1 / float(p.gamma_hz)], [float(p2.sigma_g_s), 1 / float(p2.gamma_hz)]])
    rhs = np.vstack([rr - float(p.mu_g_s), rr2 - float(p2.mu_g_s)])
    z, e = np.linalg.solve(a, rhs)
    assert _psd_slope(z) == pytest.approx(-1.0, abs=0.12)
    assert abs(_psd_slope(e)) < 0.1                   # exponential part is uncorrelated
    assert e.min() > -1e-9 and e.mean() == pytest.approx(1.0, rel=0.03)
    assert stats.skew(e) == pytest.approx(2.0, rel=0.1)


def test_reproducible_and_independent_of_call_pattern():
    a = AFRhythm(seed=5).rr_series(80.0, 10000)
    b = AFRhythm(seed=5)
    one_by_one = np.array([b.next_rr(80.0) for _ in range(3000)])
    rest = np.concatenate([b.rr_series(80.0, 4000), b.rr_series(80.0, 3000)])
    np.testing.assert_array_equal(a, np.concatenate([one_by_one, rest]))
    assert b.beats_generated == 10000
    assert not np.array_equal(a, AFRhythm(seed=6).rr_series(80.0, 10000))
    b.reset()
    np.testing.assert_array_equal(b.rr_series(80.0, 100), a[:100])


def test_follows_changing_rate_without_restarting():
    n = 6000
    hr = np.where(np.arange(n) < 3000, 70.0, 130.0)
    varying = AFRhythm(seed=3, rr_min_s=None).rr_series(hr)
    at70 = AFRhythm(seed=3, rr_min_s=None).rr_series(70.0, n)
    at130 = AFRhythm(seed=3, rr_min_s=None).rr_series(130.0, n)
    # same underlying (z_n, e_n): each beat equals the constant-rate series at its own rate
    np.testing.assert_allclose(varying[:3000], at70[:3000])
    np.testing.assert_allclose(varying[3000:], at130[3000:])
    # beat by beat from next_rr gives the same as the vectorized call
    g = AFRhythm(seed=3, rr_min_s=None)
    np.testing.assert_allclose([g.next_rr(h) for h in hr], varying)


def test_single_block_run_is_exactly_standardized():
    """A run that fits in one block (how the study runs) has the Gaussian part's exact mean/SD."""
    for seed in range(5):
        rr = AFRhythm(seed=seed, rr_min_s=None, block_beats=5050).rr_series(70.0, 5050)
        p = af_rr_parameters(70.0)
        # remaining error is the exponential part's sampling error, SE = (1/gamma)/sqrt(n)
        se = 1 / float(p.gamma_hz) / math.sqrt(rr.size)
        assert abs(rr.mean() - 60 / 70) < 4 * se
        assert rr.std() == pytest.approx(AF_CV * 60 / 70, rel=0.03)


def test_rr_floor_clamps_only_rare_short_beats():
    raw = AFRhythm(seed=2, rr_min_s=None).rr_series(130.0, 50000)
    floored = AFRhythm(seed=2).rr_series(130.0, 50000)
    assert floored.min() >= 0.24 and raw.min() < 0.24
    changed = raw != floored
    assert 0 < changed.mean() < 0.005
    np.testing.assert_array_equal(floored[~changed], raw[~changed])


def test_out_of_range_fallback_warns_and_keeps_mean_sd():
    g = AFRhythm(seed=1, rr_min_s=None)
    with pytest.warns(RuntimeWarning, match='outside the moment-matched range'):
        rr = g.rr_series(170.0, 8192 * 4)
    mu = 60 / 170
    assert rr.mean() == pytest.approx(mu, rel=5e-3)
    assert rr.std() == pytest.approx(AF_CV * mu, rel=3e-2)
    p = af_rr_parameters(170.0)
    assert bool(p.fallback) and float(p.sigma_g_s) == pytest.approx(0.05 * AF_CV * mu)
    # warns once per generator
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        g.next_rr(175.0)
    # the fallback is continuous at the edge of the range
    lo, hi = af_feasible_hr_range_bpm()
    assert af_rr_parameters(hi - 1e-6).gamma_hz == pytest.approx(af_rr_parameters(hi + 1e-6).gamma_hz, rel=1e-4)
    assert af_rr_parameters(40.0).gamma_hz > 0      # the law gives gamma ~ 0.8 Hz; fallback keeps cv


def test_out_of_range_raise_mode():
    g = AFRhythm(seed=1, out_of_range='raise')
    with pytest.raises(ValueError, match='infeasible at 165 bpm'):
        g.next_rr(165.0)
    with pytest.raises(ValueError, match='infeasible'):
        g.rr_series([100.0, 45.0])
    assert g.beats_generated == 0
    np.testing.assert_array_equal(g.rr_series(100.0, 5), AFRhythm(seed=1).rr_series(100.0, 5))


@pytest.mark.parametrize('bad', [0.0, -3.0, float('nan'), float('inf'), 300.0])
def test_bad_heart_rate_is_rejected(bad):
    for g in (AFRhythm(seed=0), SinusRhythm(), PacedRhythm()):
        with pytest.raises(ValueError, match='heart rate'):
            g.next_rr(bad)
        with pytest.raises(ValueError, match='heart rate'):
            g.rr_series([70.0, bad])
        assert g.beats_generated == 0


def test_bad_options_are_rejected():
    with pytest.raises(ValueError, match='n must be'):
        AFRhythm(seed=0).rr_series(70.0, -1)
    with pytest.raises(ValueError, match='n is required'):
        AFRhythm(seed=0).rr_series(70.0)
    with pytest.raises(ValueError, match='does not match'):
        AFRhythm(seed=0).rr_series([70.0, 80.0], 3)
    with pytest.raises(ValueError, match='seed'):
        AFRhythm(seed=-1)
    with pytest.raises(ValueError, match='cv'):
        AFRhythm(cv=0.0)
    with pytest.raises(ValueError, match='out_of_range'):
        AFRhythm(out_of_range='clip')
    with pytest.raises(ValueError, match='unknown rhythm'):
        make_rhythm('flutter')


def test_sinus_and_paced():
    assert PacedRhythm().rr_series(75.0, 3).tolist() == [0.8, 0.8, 0.8]
    assert PacedRhythm().next_rr(120.0) == 0.5
    assert SinusRhythm(seed=1).rr_series([60.0, 90.0]).tolist() == [1.0, pytest.approx(2 / 3)]
    rr = SinusRhythm(seed=1, cv=0.05).rr_series(60.0, 8192 * 2)
    assert rr.std() / rr.mean() == pytest.approx(0.05, rel=0.05)
    assert rr.mean() == pytest.approx(1.0, rel=3e-3)
    np.testing.assert_array_equal(rr, SinusRhythm(seed=1, cv=0.05).rr_series(60.0, rr.size))
    assert make_rhythm('af', seed=1).atria_active is False
    assert make_rhythm('sinus').atria_active is True
    assert isinstance(make_rhythm('paced'), PacedRhythm)
