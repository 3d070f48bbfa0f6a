"""Valve laws (model.md §1.2), compiled with numba.

Dynamic (K&S) valve: Q = sign(Δp)·CQ·AR(θ)·sqrt|Δp|, AR = (1 - cos θ)²/(1 - cos θ_max,healthy)²,
and the leaflet angle obeys dθ/dt = ω, dω/dt = F·gate with
F = K_p Δp cos θ - K_f ω + K_b Q cos θ - K_v Q sin 2θ [Q > 0] and
gate = (θ < θ_max)(F > 0) + (θ > θ_min)(F < 0).
Orifice valve: Q = CQ·sqrt(Δp) for Δp > 0, else 0 (no leaflet dynamics).
"""
from __future__ import annotations

import math

from numba import njit

# Below this |Δp| [mmHg] the sqrt law's slope CQ/(2 sqrt|Δp|) is capped in the Jacobian only
# (the flow itself is exact); the semi-implicit W-method needs just a stable approximation.
DP_REGULARIZATION_MMHG = 1e-2


@njit(cache=True, error_model='numpy', inline='always')
def leaflet_trig(theta):
    """(cos θ, sin θ, sin 2θ, cos 2θ): all the trigonometry of the valve laws at angle θ. The
    integrator reads them from a table when a leaflet rests exactly on a stop
    (circulation.valve_terms), so they are computed in one place."""
    return math.cos(theta), math.sin(theta), math.sin(2.0 * theta), math.cos(2.0 * theta)


@njit(cache=True, error_model='numpy', inline='always')
def area_ratio_trig(cos_th, sin_th, ar_denominator):
    """area_ratio from cos θ and sin θ."""
    c = 1.0 - cos_th
    return c * c / ar_denominator, 2.0 * c * sin_th / ar_denominator


@njit(cache=True, error_model='numpy')
def area_ratio(theta, ar_denominator):
    """Orifice area ratio AR(θ) and dAR/dθ; ar_denominator = (1 - cos θ_max,healthy)²."""
    cos_th, sin_th, _s2, _c2 = leaflet_trig(theta)
    return area_ratio_trig(cos_th, sin_th, ar_denominator)


@njit(cache=True, error_model='numpy')
def dynamic_valve_flow(dp, theta, CQ, ar_denominator):
    """Flow [ml/s] of a dynamic valve and its partial derivatives (dQ/dΔp, dQ/dθ)."""
    cos_th, sin_th, _s2, _c2 = leaflet_trig(theta)
    return dynamic_valve_flow_trig(dp, cos_th, sin_th, CQ, ar_denominator)


@njit(cache=True, error_model='numpy', inline='always')
def dynamic_valve_flow_trig(dp, cos_th, sin_th, CQ, ar_denominator):
    """dynamic_valve_flow from cos θ and sin θ."""
    ar, dar = area_ratio_trig(cos_th, sin_th, ar_denominator)
    adp = abs(dp)
    root = math.sqrt(adp)
    sgn = 1.0 if dp >= 0.0 else -1.0
    q = sgn * CQ * ar * root
    dq_ddp = CQ * ar * 0.5 / math.sqrt(max(adp, DP_REGULARIZATION_MMHG))
    dq_dth = sgn * CQ * dar * root
    return q, dq_ddp, dq_dth


@njit(cache=True, error_model='numpy')
def orifice_valve_flow(dp, CQ):
    """Flow [ml/s] of an orifice (diode) valve and dQ/dΔp."""
    if dp <= 0.0:
        return 0.0, 0.0
    return CQ * math.sqrt(dp), CQ * 0.5 / math.sqrt(max(dp, DP_REGULARIZATION_MMHG))


@njit(cache=True, error_model='numpy')
def leaflet_force(dp, q, theta, omega, K_p, K_f, K_b, K_v):
    """Angular acceleration drive F [rad/s²] of the leaflet ODE and dF/dΔp|_Q, dF/dQ, dF/dθ|_Q."""
    return leaflet_force_trig(dp, q, leaflet_trig(theta), omega, K_p, K_f, K_b, K_v)


@njit(cache=True, error_model='numpy', inline='always')
def leaflet_force_trig(dp, q, trig, omega, K_p, K_f, K_b, K_v):
    """leaflet_force from trig = leaflet_trig(θ)."""
    c, s1, s2, c2 = trig
    fwd = 1.0 if q > 0.0 else 0.0
    f = K_p * dp * c - K_f * omega + K_b * q * c - K_v * q * s2 * fwd
    df_ddp = K_p * c
    df_dq = K_b * c - K_v * s2 * fwd
    df_dth = -K_p * dp * s1 - K_b * q * s1 - 2.0 * K_v * q * c2 * fwd
    return f, df_ddp, df_dq, df_dth


@njit(cache=True, error_model='numpy')
def leaflet_gate(f, theta, theta_min, theta_max):
    """1 if the leaflet may accelerate in the direction of F, else 0 (it rests on a stop)."""
    if f > 0.0 and theta < theta_max:
        return 1.0
    if f < 0.0 and theta > theta_min:
        return 1.0
    return 0.0
