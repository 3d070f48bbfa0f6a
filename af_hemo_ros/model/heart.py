"""Chamber activation functions (model.md §1.1), compiled with numba.

Elastance of a chamber: E(t) = E_min + (E_max - E_min)·e(t), 0 <= e <= 1, and its pressure is
p = p0 + E(t)·(V - V0). Each function returns the activation e and its time derivative de/dt
(the semi-implicit integrator needs the explicit time dependence of the right-hand side).
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, error_model='numpy')
def ventricular_activation(t_b, T_vcp, T_vrp):
    """K&S double-cosine ventricular activation at time t_b since ventricular onset [s].

    Contraction 0 <= t_b < T_vcp: e = ½[1 - cos(π t_b/T_vcp)]; relaxation
    T_vcp <= t_b < T_vcp + T_vrp: e = ½[1 + cos(π (t_b - T_vcp)/T_vrp)]; 0 otherwise.
    Returns (e, de/dt [1/s]).
    """
    if t_b < 0.0:
        return 0.0, 0.0
    if t_b < T_vcp:
        a = math.pi / T_vcp
        return 0.5 * (1.0 - math.cos(a * t_b)), 0.5 * a * math.sin(a * t_b)
    if t_b < T_vcp + T_vrp:
        a = math.pi / T_vrp
        x = a * (t_b - T_vcp)
        return 0.5 * (1.0 + math.cos(x)), -0.5 * a * math.sin(x)
    return 0.0, 0.0


@njit(cache=True, error_model='numpy')
def atrial_activation(t, t_onset, T_pww):
    """K&S P-wave atrial activation (model.md §1.1 (a)) of a wave starting at t_onset [s].

    e = ½[1 - cos(2π (t - t_onset)/T_pww)] for t_onset <= t < t_onset + T_pww, else 0.
    Returns (e, de/dt [1/s]).
    """
    s = t - t_onset
    if s < 0.0 or s >= T_pww:
        return 0.0, 0.0
    a = 2.0 * math.pi / T_pww
    return 0.5 * (1.0 - math.cos(a * s)), 0.5 * a * math.sin(a * s)


def ventricular_timing(rr_s: float, T_vcp_1s: float, T_vrp_1s: float,
                       exponent: float = 0.5) -> tuple[float, float]:
    """(T_vcp, T_vrp) of a beat of duration rr_s: both scale with RR^exponent (model.md §1.1 [D]:
    sqrt)."""
    k = rr_s ** exponent
    return T_vcp_1s * k, T_vrp_1s * k


def atrial_timing(rr_s: float, T_pwb_1s: float, T_pww_1s: float,
                  exponent: float = 0.5) -> tuple[float, float]:
    """(onset within the beat, duration) of the P-wave that precedes the next ventricular onset.

    At RR = 1 s this is K&S's T_pwb = 0.92 s, T_pww = 0.09 s. The P-wave is tied to the *next*
    ventricular onset (PR coupling): it starts (1 - T_pwb_1s)·sqrt(RR) before the end of the
    beat and lasts T_pww_1s·sqrt(RR), so it ends 0.01·sqrt(RR) s after the next onset, before
    mitral closure (model.md §10: the atrium is relaxed at end-diastole).
    """
    k = rr_s ** exponent
    return rr_s - (1.0 - T_pwb_1s) * k, T_pww_1s * k
