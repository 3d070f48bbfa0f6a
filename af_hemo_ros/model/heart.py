"""Chamber activation, the per-beat timing law and the elastances (model.md §1.1), numba.

Elastance of a chamber: E(t) = E_min + (E_max - E_min)·e(t), 0 <= e <= 1, and its pressure is
p = p0 + E(t)·(V - V0). Each activation function returns e and its time derivative de/dt
(the semi-implicit integrator needs the explicit time dependence of the right-hand side).

The timing law (how the activation durations and the P-wave follow the RR) is one function,
:func:`activation_durations`, evaluated once per beat by the integrator. A beat's activation
context is the tuple of scalars ``beat = (t_start, T_vcp, T_vrp, atria_active, onset0, width0,
onset1, width1)`` [s]: the beat's start, its ventricular durations, whether the atria contract,
and the previous beat's P-wave (its tail) and this beat's; :func:`elastances` turns it into E(t).
(Scalars only: a tuple holding an array would cost a reference count at every call.)
"""
from __future__ import annotations

import math

from numba import njit

from .circulation import P_EMAX, P_EMIN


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


# indices of the timing vector the compiled core reads (simulator.Simulator._timing_vector)
TIMING_T_VCP, TIMING_T_VRP, TIMING_T_PWB, TIMING_T_PWW, TIMING_K, TIMING_K_A, TIMING_K_W = range(7)
N_TIMING = 7


@njit(cache=True, error_model='numpy')
def activation_durations(rr_t, timing):
    """The timing law of one beat: (T_vcp, T_vrp, P-wave lead, P-wave width) [s].

    rr_t is the RR that sets the durations (the beat's own RR, or the running mean RR; see
    Parameters.timing_rr). Ventricles: T = T_1s·rr_t^k; P-wave: lead = (1 s - T_pwb_1s)·rr_t^k_a
    before the next ventricular onset, width = T_pww_1s·rr_t^k_w.
    """
    sv = rr_t ** timing[TIMING_K]
    return (timing[TIMING_T_VCP] * sv, timing[TIMING_T_VRP] * sv,
            (1.0 - timing[TIMING_T_PWB]) * rr_t ** timing[TIMING_K_A],
            timing[TIMING_T_PWW] * rr_t ** timing[TIMING_K_W])


def ventricular_timing(rr_s: float, T_vcp_1s: float, T_vrp_1s: float,
                       exponent: float = 0.5) -> tuple[float, float]:
    """(T_vcp, T_vrp) of a beat whose timing RR is rr_s: both scale with RR^exponent (model.md
    §1.1 [D]: sqrt)."""
    k = rr_s ** exponent
    return T_vcp_1s * k, T_vrp_1s * k


def atrial_timing(rr_s: float, T_pwb_1s: float, T_pww_1s: float,
                  exponent: float = 0.5, rr_timing_s: float | None = None) -> tuple[float, float]:
    """(onset within the beat, duration) of the P-wave that precedes the next ventricular onset.

    At RR = 1 s this is K&S's T_pwb = 0.92 s, T_pww = 0.09 s. The P-wave is tied to the *next*
    ventricular onset (PR coupling): it starts (1 - T_pwb_1s)·RR_t^exponent before the end of the
    beat and lasts T_pww_1s·RR_t^exponent (RR_t = rr_timing_s, default the beat's RR_s), so it
    ends shortly after the next onset, before mitral closure (model.md §10: the atrium is relaxed
    at end-diastole).
    """
    k = (rr_s if rr_timing_s is None else rr_timing_s) ** exponent
    return rr_s - (1.0 - T_pwb_1s) * k, T_pww_1s * k


@njit(cache=True, error_model='numpy', inline='always')
def elastances(t, beat, prm, E, dE):
    """Chamber elastances E (la, lv, ra, rv) [mmHg/ml] and dE/dt at absolute time t [s].

    beat = (t_start, T_vcp, T_vrp, atria_active, onset0, width0, onset1, width1), see the
    module docstring.
    """
    t_start, T_vcp, T_vrp, atria_active, onset0, width0, onset1, width1 = beat
    ev, dev = ventricular_activation(t - t_start, T_vcp, T_vrp)
    ea = 0.0
    dea = 0.0
    if atria_active:
        a0, d0 = atrial_activation(t, onset0, width0)
        a1, d1 = atrial_activation(t, onset1, width1)
        ea = a0 + a1
        dea = d0 + d1
    for i in range(4):
        act = ev if (i == 1 or i == 3) else ea
        dact = dev if (i == 1 or i == 3) else dea
        span = prm[P_EMAX + i] - prm[P_EMIN + i]
        E[i] = prm[P_EMIN + i] + span * act
        dE[i] = span * dact
