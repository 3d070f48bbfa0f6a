"""The AF RR intervals of a study as realised: Table 3 (target vs achieved mu, sigma, gamma), the
EMG density of Fig 2 and the gamma law of Fig 1 (study.md "AF simulations").

Target (the paper's Table 3, patient/rhythm.py): mu = 60/HR, sigma = 0.24 mu,
gamma = -9.2 mu + 14.6 Hz, and the EMG's Gaussian part mu_G = mu - 1/gamma,
sigma_G = sqrt(sigma^2 - 1/gamma^2).

Achieved, from the kept RR intervals of a run: mean, SD and the rate gamma by the method of
moments of the EMG: its third central moment is 2/gamma^3, so gamma = 1 / (sd·(skew/2)^(1/3)),
skew = the sample skewness (defined for 0 < skew < 2; outside, gamma is undefined).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import erfc

from af_hemo_ros.patient.rhythm import AF_GAMMA_INTERCEPT_HZ, AF_GAMMA_SLOPE_HZ_PER_S, af_rr_parameters


def gamma_law_hz(mean_rr_s):
    """The paper's gamma = -9.2 RR + 14.6 [Hz] (RR in s)."""
    return AF_GAMMA_SLOPE_HZ_PER_S * np.asarray(mean_rr_s, dtype=float) + AF_GAMMA_INTERCEPT_HZ


def emg_pdf(x, mu_g: float, sigma_g: float, gamma: float) -> np.ndarray:
    """Exponentially modified Gaussian density (model.md §3.2) at x [s] -> [1/s].

    Written with the scaled complementary error function's log form to stay finite in the tails.
    """
    x = np.asarray(x, dtype=float)
    arg = (mu_g + gamma * sigma_g ** 2 - x) / (math.sqrt(2.0) * sigma_g)
    expo = 0.5 * gamma * (2.0 * mu_g + gamma * sigma_g ** 2 - 2.0 * x)
    with np.errstate(over='ignore', invalid='ignore', under='ignore'):
        val = 0.5 * gamma * np.exp(expo) * erfc(arg)
    # for large arg, exp(expo)*erfc(arg) -> Gaussian limit; replace non-finite values by it
    bad = ~np.isfinite(val)
    if np.any(bad):
        z = (x[bad] - mu_g) / sigma_g
        val[bad] = np.exp(-0.5 * z ** 2) / (sigma_g * math.sqrt(2.0 * math.pi))
    return val


def realised(rr_s) -> dict:
    """{'mu_s', 'sigma_s', 'skewness', 'gamma_hz', 'n'} of a run's RR intervals."""
    rr = np.asarray(rr_s, dtype=float)
    if rr.size < 3:
        raise ValueError('need at least 3 RR intervals')
    mu = float(np.mean(rr))
    sd = float(np.std(rr))
    skew = float(np.mean((rr - mu) ** 3) / sd ** 3) if sd > 0 else math.nan
    gamma = 1.0 / (sd * (skew / 2.0) ** (1.0 / 3.0)) if 0.0 < skew < 2.0 else math.nan
    return {'mu_s': mu, 'sigma_s': sd, 'skewness': skew, 'gamma_hz': gamma, 'n': int(rr.size)}


def target(hr_bpm: float) -> dict:
    """The paper's Table 3 entry at a mean heart rate: mu, sigma, gamma and the EMG parts."""
    p = af_rr_parameters(hr_bpm, out_of_range='raise')
    return {'mu_s': float(p.mu_s), 'sigma_s': float(p.sigma_s), 'gamma_hz': float(p.gamma_hz),
            'mu_g_s': float(p.mu_g_s), 'sigma_g_s': float(p.sigma_g_s)}


def table3_rows(rr_by_run: dict[str, tuple[float, np.ndarray]]) -> dict[str, dict]:
    """{run name: {'hr_bpm', 'target': {...}, 'achieved': {...}}} from {run: (HR, kept RR)}."""
    return {name: {'hr_bpm': float(hr), 'target': target(hr), 'achieved': realised(rr)}
            for name, (hr, rr) in rr_by_run.items()}
