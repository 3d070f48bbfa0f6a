"""Table 3 as realised, the EMG density of Fig 2 and the gamma law (analysis/rr_stats.py)."""
import math

import numpy as np
import pytest

from af_hemo_ros.analysis import plots, rr_stats, tables
from af_hemo_ros.patient.rhythm import AFRhythm


def test_emg_density_is_a_density_with_the_emg_moments():
    t = rr_stats.target(90.0)
    x = np.linspace(0.0, 3.0, 30001)
    f = rr_stats.emg_pdf(x, t['mu_g_s'], t['sigma_g_s'], t['gamma_hz'])
    dx = x[1] - x[0]
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    assert np.sum(f) * dx == pytest.approx(1.0, abs=1e-4)
    mean = np.sum(x * f) * dx
    sd = math.sqrt(np.sum((x - mean) ** 2 * f) * dx)
    assert mean == pytest.approx(t['mu_s'], rel=1e-4) and sd == pytest.approx(t['sigma_s'], rel=1e-3)
    # a very narrow Gaussian part: still finite (Gaussian-limit branch)
    assert np.all(np.isfinite(rr_stats.emg_pdf(x, 0.3, 0.005, 11.0)))


def test_table3_targets_are_the_papers():
    assert rr_stats.target(70)['gamma_hz'] == pytest.approx(6.7143, abs=1e-4)
    assert rr_stats.target(130)['sigma_s'] == pytest.approx(0.1108, abs=1e-4)
    assert rr_stats.gamma_law_hz(0.6) == pytest.approx(9.08)


def test_realised_gamma_recovers_the_rate_of_an_emg_sample():
    rng = np.random.default_rng(5)
    mu_g, sigma_g, gamma = 0.5, 0.09, 9.0
    rr = mu_g + sigma_g * rng.standard_normal(400_000) + rng.exponential(1 / gamma, 400_000)
    r = rr_stats.realised(rr)
    assert r['mu_s'] == pytest.approx(mu_g + 1 / gamma, rel=1e-3)
    assert r['sigma_s'] == pytest.approx(math.sqrt(sigma_g ** 2 + gamma ** -2), rel=1e-2)
    assert r['gamma_hz'] == pytest.approx(gamma, rel=0.03)
    # no skew: gamma undefined
    assert math.isnan(rr_stats.realised(np.array([1.0, 2.0, 3.0]))['gamma_hz'])
    with pytest.raises(ValueError):
        rr_stats.realised([1.0])


def test_table3_table_and_figures_from_generated_series(tmp_path):
    rr_by_run = {}
    for series, rest in (('SHR', 70), ('HHR', 100)):
        for k, m in enumerate('1468'):
            hr = rest + 20 * k
            rr_by_run[f'{series} {m} MET'] = (hr, AFRhythm(seed=1, block_beats=3000).rr_series(hr, 3000))
    rows = rr_stats.table3_rows(rr_by_run)
    for name, row in rows.items():
        assert row['achieved']['mu_s'] == pytest.approx(row['target']['mu_s'], rel=0.02), name
        assert row['achieved']['sigma_s'] == pytest.approx(row['target']['sigma_s'], rel=0.1), name
    t = tables.table3_table(rows)
    assert t.rows[0][:3] == ['SHR 1 MET', '70', '0.8571'] and len(t.rows) == 8
    f2 = plots.fig2_rr_density(rr_by_run, rows, tmp_path / 'fig2.png')
    f1 = plots.fig1_gamma(rows, tmp_path / 'fig1.png')
    for f in (f1, f2):
        assert f.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
