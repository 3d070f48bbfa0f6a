"""Compiled beat-by-beat integration of the K&S model (numba, cache=True).

Two steppers share one beat loop (events, samples, metric accumulation):

* ``METHOD_RODAS`` (default, with the RODAS4 coefficients of rosenbrock.py; RODAS3 also
  available): an L-stable Rosenbrock method with adaptive steps. Each stage solves
  (I - γhJ) k = ... with the analytic Jacobian (circulation.jacobian_ring) and the structured
  O(n) solver of linsolve.py, so the stiff aortic-sinus / sqrt-valve modes do not limit the step.
* ``METHOD_ODE23S``: the Shampine-Reichelt modified Rosenbrock 2(3) W-method (MATLAB's ode23s).
* ``METHOD_RK4``: classic fixed-step RK4 (a reference; explicit, so only small steps are safe).

Per accepted step the loop (1) detects valve events (mitral closure, aortic opening/closure)
and locates them inside the step by interpolation, (2) writes the requested output samples by
cubic Hermite interpolation, (3) applies the leaflet stops (theta clamped to [theta_min,
theta_max], omega reset to 0), and (4) accumulates the beat integrals exactly for the cubic
Hermite interpolant (trapezoid + end-slope correction; Simpson for the PV-loop area).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from . import linsolve
from .circulation import (I_OMEGA, I_PPAS, I_PPVN, I_PSAS, I_THETA, I_VLA, I_VLV, N_RING, N_SIGNAL,
                          N_STATE, P_DYNAMIC, P_EMAX, P_EMIN, P_P0, P_THMAX, P_THMIN, P_V0,
                          VALVE_FROM, VALVE_TO, _node_scales, chamber_pressures, jacobian,
                          jacobian_ring, jacobian_ring_work, rhs, rhs_work, signals)
from .heart import activation_durations, atrial_activation, ventricular_activation

METHOD_RK4 = 0
METHOD_ODE23S = 1       # Shampine-Reichelt modified Rosenbrock 2(3) W-method
METHOD_RODAS = 2        # KPP-form Rosenbrock with a coefficient set from rosenbrock.py

# options vector: method, RK4 step, relative tolerance, absolute tolerances by state block
# (volumes ml, pressures mmHg, inductor flows ml/s, angles rad, angular velocities rad/s),
# largest step, first trial step of every beat, error norm (0 max, 1 RMS)
(O_METHOD, O_H_FIXED, O_RTOL, O_ATOL_V, O_ATOL_P, O_ATOL_Q, O_ATOL_TH, O_ATOL_OM, O_H_MAX, O_H_INIT,
 O_NORM, O_ELO) = range(12)
N_OPTS = 12

# raw per-beat metric row written by the kernel
(M_T_START, M_RR, M_HR, M_P_LAED, M_P_LVED, M_V_LAED, M_V_LVED, M_V_LVES, M_PSAS_MEAN, M_PSAS_SYST,
 M_PSAS_DIAS, M_PPAS_MEAN, M_PPAS_SYST, M_PPAS_DIAS, M_PPVN_MEAN, M_SV, M_EF, M_CO, M_TTI, M_SW,
 M_PSAS_SD, M_PPAS_SD, M_PPVN_SD, M_N_STEPS, M_N_REJECTED, M_ED_FALLBACK, M_ES_FALLBACK) = range(27)
N_METRIC_ROW = 27

# carry (last mitral closure, carried across beats): found, p_la, p_lv, V_la, V_lv
N_CARRY = 5

MMHG_ML_TO_J = 1.33322e-4

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_UNDERFLOW = 2


_ROS_D = 1.0 / (2.0 + math.sqrt(2.0))

# work arrays of the Rosenbrock step (a namedtuple is passed to numba as one tuple)
Workspace = namedtuple('Workspace', 'k1 k2 k3 tmp f1 ft br Jc jv Wc vc J W piv sc pr dpt cj')
_ROS_E32 = 6.0 + math.sqrt(2.0)


@njit(cache=True, error_model='numpy')
def elastances(t, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE):
    """Chamber elastances E (la, lv, ra, rv) [mmHg/ml] and dE/dt at absolute time t.

    pw = (onset0, width0, onset1, width1): the previous beat's P-wave (tail) and this beat's.
    """
    ev, dev = ventricular_activation(t - t_start, T_vcp, T_vrp)
    ea = 0.0
    dea = 0.0
    if atria_active:
        a0, d0 = atrial_activation(t, pw[0], pw[1])
        a1, d1 = atrial_activation(t, pw[2], pw[3])
        ea = a0 + a1
        dea = d0 + d1
    for i in range(4):
        act = ev if (i == 1 or i == 3) else ea
        dact = dev if (i == 1 or i == 3) else dea
        span = prm[P_EMAX + i] - prm[P_EMIN + i]
        E[i] = prm[P_EMIN + i] + span * act
        dE[i] = span * dact


@njit(cache=True, error_model='numpy')
def lu_factor(A, piv):
    """In-place LU with partial pivoting (zeros below the pivot are skipped). False if singular."""
    n = A.shape[0]
    for k in range(n):
        p = k
        m = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > m:
                m = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        akk = A[k, k]
        if akk == 0.0:
            return False
        inv = 1.0 / akk
        for i in range(k + 1, n):
            aik = A[i, k]
            if aik != 0.0:
                l = aik * inv
                A[i, k] = l
                for j in range(k + 1, n):
                    A[i, j] -= l * A[k, j]
    return True


@njit(cache=True, error_model='numpy')
def lu_solve(A, piv, b):
    """Solve A x = b in place with the factors of lu_factor."""
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@njit(cache=True, error_model='numpy')
def hermite(ya, fa, yb, fb, h, s, out):
    """Cubic Hermite interpolant at fraction s of a step of length h."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * h
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = (s3 - s2) * h
    for i in range(ya.shape[0]):
        out[i] = h00 * ya[i] + h10 * fa[i] + h01 * yb[i] + h11 * fb[i]


@njit(cache=True, error_model='numpy')
def _crossing_fraction(ya, fa, yb, fb, h, i, level, s_lin):
    """Fraction s of the step where the cubic Hermite interpolant of component i crosses
    `level` (bisection; y_a - level and y_b - level have opposite signs). s_lin is the linear
    estimate, returned if the cubic does not bracket the crossing."""
    ga = ya[i] - level
    gb = yb[i] - level
    if ga == 0.0:
        return 0.0
    if ga * gb > 0.0:
        return s_lin
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        s = 0.5 * (lo + hi)
        s2 = s * s
        s3 = s2 * s
        g = ((2.0 * s3 - 3.0 * s2 + 1.0) * ya[i] + (s3 - 2.0 * s2 + s) * h * fa[i]
             + (-2.0 * s3 + 3.0 * s2) * yb[i] + (s3 - s2) * h * fb[i]) - level
        if (g > 0.0) == (ga > 0.0):
            lo = s
        else:
            hi = s
    return 0.5 * (lo + hi)


@njit(cache=True, error_model='numpy')
def _step_moments(y, f0, yb, fb, i, ref, hh, c2):
    """Integrals of (x - ref) and (x - ref)^2 over one step of length hh for state i, exact
    for the cubic Hermite interpolant (c2 = hh^2 / 12). Pressures are integrated as deviations
    from their beat-start value: no cancellation in the variance of a slow signal like p_pvn."""
    a = y[i] - ref
    b = yb[i] - ref
    return (0.5 * hh * (a + b) + c2 * (f0[i] - fb[i]),
            0.5 * hh * (a * a + b * b) + c2 * 2.0 * (a * f0[i] - b * fb[i]))


@njit(cache=True, error_model='numpy')
def _all_finite(y):
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True


@njit(cache=True, error_model='numpy')
def _clamp_leaflets(y, prm):
    """Leaflet stops: theta limited to [theta_min, theta_max], omega reset at a stop."""
    clamped = False
    if prm[P_DYNAMIC] < 0.5:
        return clamped
    thmin = prm[P_THMIN]
    for k in range(4):
        thmax = prm[P_THMAX + k]
        if y[I_THETA + k] >= thmax:
            if y[I_THETA + k] > thmax or y[I_OMEGA + k] != 0.0:
                clamped = True
            y[I_THETA + k] = thmax
            y[I_OMEGA + k] = 0.0
        elif y[I_THETA + k] <= thmin:
            if y[I_THETA + k] < thmin or y[I_OMEGA + k] != 0.0:
                clamped = True
            y[I_THETA + k] = thmin
            y[I_OMEGA + k] = 0.0
    return clamped


@njit(cache=True, error_model='numpy')
def _valve_openness(y, pr, prm, k):
    """> 0 when valve k is open (theta above its stop, or forward pressure drop for an orifice)."""
    if prm[P_DYNAMIC] > 0.5:
        return y[I_THETA + k] - prm[P_THMIN]
    return pr[VALVE_FROM[k]] - pr[VALVE_TO[k]]


@njit(cache=True, error_model='numpy')
def _rk4_step(y, t, h, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, ynew, E, dE, k2, k3, k4, tmp):
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * f0[i]
    elastances(t + 0.5 * h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs(tmp, E, prm, k2)
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    rhs(tmp, E, prm, k3)
    for i in range(N_STATE):
        tmp[i] = y[i] + h * k3[i]
    elastances(t + h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs(tmp, E, prm, k4)
    for i in range(N_STATE):
        ynew[i] = y[i] + h / 6.0 * (f0[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model='numpy')
def _ros_step(y, t, h, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, ynew, fnew, err, E, dE, ws):
    """One ode23s step; returns False if W is singular. fnew = f(t+h, ynew) (FSAL).

    W = I - h·d·J is solved with the structured solver (linsolve), or with a dense pivoted LU
    when that reports a tiny pivot.
    """
    d = _ROS_D
    k1, k2, k3, tmp, f1, ft, br = ws.k1, ws.k2, ws.k3, ws.tmp, ws.f1, ws.ft, ws.br
    elastances(t, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    hd = h * d
    jacobian_ring(y, E, dE, prm, ws.Jc, ws.jv, ft)
    structured = linsolve.factor(ws.Jc, ws.jv, hd, prm[P_DYNAMIC] > 0.5, ws.Wc, ws.vc)
    if not structured:
        jacobian(y, E, dE, prm, ws.J, ft)
        for i in range(N_STATE):
            for j in range(N_STATE):
                ws.W[i, j] = -hd * ws.J[i, j]
            ws.W[i, i] += 1.0
        if not lu_factor(ws.W, ws.piv):
            return False
    for i in range(N_STATE):
        tmp[i] = f0[i] + hd * ft[i]
    _w_solve(ws, structured, hd, tmp, k1)
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    elastances(t + 0.5 * h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs(tmp, E, prm, f1)
    for i in range(N_STATE):
        tmp[i] = f1[i] - k1[i]
    _w_solve(ws, structured, hd, tmp, k2)
    for i in range(N_STATE):
        k2[i] += k1[i]
        ynew[i] = y[i] + h * k2[i]
    elastances(t + h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs(ynew, E, prm, fnew)
    for i in range(N_STATE):
        tmp[i] = fnew[i] - _ROS_E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]) + hd * ft[i]
    _w_solve(ws, structured, hd, tmp, k3)
    for i in range(N_STATE):
        err[i] = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i])
    return True


@njit(cache=True, error_model='numpy')
def _rodas_step(y, t, h, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, ynew, fnew, err, E, dE,
                ws, coef, Kst):
    """One step of a KPP-form Rosenbrock method (coef = (a, c, m, e, alpha, gamma, γ)).
    fnew = f(t+h, ynew). Returns False if W = I - γhJ is singular."""
    a, c, m, e, alpha, gam, gdiag = coef
    ns = m.shape[0]
    tmp = ws.tmp
    ft = ws.ft
    Fi = ws.f1
    xk = ws.k1
    cj = ws.cj
    sc = ws.sc
    pr = ws.pr
    Jc = ws.Jc
    jv = ws.jv
    Wc = ws.Wc
    vc = ws.vc
    br = ws.br
    Wd = ws.W
    piv = ws.piv
    elastances(t, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    hg = h * gdiag[0]
    jacobian_ring_work(y, E, dE, prm, Jc, jv, ft, sc, pr, ws.dpt)
    structured = linsolve.factor(Jc, jv, hg, prm[P_DYNAMIC] > 0.5, Wc, vc)
    if not structured:
        jacobian(y, E, dE, prm, ws.J, ft)
        for i in range(N_STATE):
            for j in range(N_STATE):
                Wd[i, j] = -hg * ws.J[i, j]
            Wd[i, i] += 1.0
        if not lu_factor(Wd, piv):
            return False
    inv_h = 1.0 / h
    for st in range(ns):
        if st == 0:
            for i in range(N_STATE):
                Fi[i] = f0[i]
        else:
            for i in range(N_STATE):
                acc = y[i]
                for j in range(st):
                    acc += a[st, j] * Kst[j, i]
                tmp[i] = acc
            elastances(t + alpha[st] * h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
            rhs_work(tmp, E, prm, Fi, sc, pr)
        hgam = h * gam[st]
        for j in range(st):
            cj[j] = c[st, j] * inv_h
        for i in range(N_STATE):
            acc = Fi[i] + hgam * ft[i]
            for j in range(st):
                acc += cj[j] * Kst[j, i]
            tmp[i] = hg * acc
        if structured:
            linsolve.solve(Wc, vc, jv, hg, tmp, xk, br)
        else:
            for i in range(N_STATE):
                xk[i] = tmp[i]
            lu_solve(Wd, piv, xk)
        for i in range(N_STATE):
            Kst[st, i] = xk[i]
    for i in range(N_STATE):
        acc = y[i]
        ea = 0.0
        for st in range(ns):
            acc += m[st] * Kst[st, i]
            ea += e[st] * Kst[st, i]
        ynew[i] = acc
        err[i] = ea
    elastances(t + h, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs_work(ynew, E, prm, fnew, sc, pr)
    return True


@njit(cache=True, error_model='numpy')
def _w_solve(ws, structured, hd, b, x):
    if structured:
        linsolve.solve(ws.Wc, ws.vc, ws.jv, hd, b, x, ws.br)
    else:
        for i in range(N_STATE):
            x[i] = b[i]
        lu_solve(ws.W, ws.piv, x)


@njit(cache=True, error_model='numpy')
def integrate_beat(y, t_start, rr, rr_t, prm, timing, atria_active, pw, carry, sample_times, samples,
                   row, opts, h_state, coef):
    """Advance y in place over one beat [t_start, t_start + rr) and fill the raw metric row.

    rr_t = the RR that sets the activation durations, timing = heart.py's timing vector (see
    heart.activation_durations); pw = P-wave (onset, width) of the previous and this beat;
    carry = last mitral closure (found, p_la, p_lv, V_la, V_lv), updated; sample_times must lie
    in [t_start, t_start + rr); samples gets one SIGNAL_NAMES row per sample time.
    h_state[0] carries the adaptive step size across beats.
    Returns (status, time of failure).
    """
    T_vcp, T_vrp, _lead, _width = activation_durations(rr_t, timing)
    t_end = t_start + rr
    method = int(opts[O_METHOD])
    rtol = opts[O_RTOL]
    h_max = opts[O_H_MAX]
    atol = np.empty(N_STATE)
    for i in range(N_STATE):
        if i < 4:
            atol[i] = opts[O_ATOL_V]
        elif i < 10:
            atol[i] = opts[O_ATOL_P]
        elif i < 14:
            atol[i] = opts[O_ATOL_Q]
        elif i < 18:
            atol[i] = opts[O_ATOL_TH]
        else:
            atol[i] = opts[O_ATOL_OM]
    rms = opts[O_NORM] > 0.5
    elo = opts[O_ELO]
    Kst = np.empty((coef[2].shape[0], N_STATE))
    p0 = prm[P_P0]
    V0_lv = prm[P_V0 + 1]

    E = np.empty(4)
    dE = np.empty(4)
    f0 = np.empty(N_STATE)
    fb = np.empty(N_STATE)
    yb = np.empty(N_STATE)
    err = np.empty(N_STATE)
    k2 = np.empty(N_STATE)      # RK4 stages
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    ye = np.empty(N_STATE)      # interpolated state (events, samples)
    ws = Workspace(np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE),
                   np.empty(N_STATE), np.empty(N_STATE), np.empty(N_RING),
                   np.empty((N_RING, N_RING)), np.empty((4, 6)), np.empty((N_RING, N_RING)),
                   np.empty((4, linsolve.N_VC)), np.empty((N_STATE, N_STATE)),
                   np.empty((N_STATE, N_STATE)), np.empty(N_STATE, dtype=np.int64),
                   np.empty(10), np.empty(10), np.empty(10), np.empty(8))
    _node_scales(prm, ws.sc)
    pra = np.empty(10)
    prb = np.empty(10)
    sig = np.empty(N_SIGNAL)

    # accumulators
    int_plv = 0.0
    int_psas = 0.0
    int_psas2 = 0.0
    int_ppas = 0.0
    int_ppas2 = 0.0
    int_ppvn = 0.0
    int_ppvn2 = 0.0
    pv_work = 0.0            # ∮ p_lv dV_lv [mmHg ml]; the loop area is its negative
    psas_max = -1e300
    psas_min = 1e300
    ppas_max = -1e300
    ppas_min = 1e300
    vlv_max = -1e300
    vlv_min = 1e300
    ed_taken = False
    es_taken = False
    ao_opened = False
    ed_p_la = 0.0
    ed_p_lv = 0.0
    ed_v_la = 0.0
    ed_v_lv = 0.0
    es_v_lv = 0.0
    n_steps = 0
    n_rej = 0
    j_sample = 0
    n_samples = sample_times.shape[0]

    t = t_start
    ref_sas = y[I_PSAS]
    ref_pas = y[I_PPAS]
    ref_pvn = y[I_PPVN]
    elastances(t, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
    rhs_work(y, E, prm, f0, ws.sc, ws.pr)
    chamber_pressures(y, E, prm, pra)
    E_lv_a = E[1]
    dE_lv_a = dE[1]
    # every beat starts from the same trial step, so a beat's result depends only on its start
    # state (constant-RR runs become exactly periodic, not jittered by the step history)
    h = opts[O_H_FIXED] if method == METHOD_RK4 else opts[O_H_INIT]

    while t < t_end:
        h_try = min(h, h_max)
        last = False
        if t + h_try >= t_end - 1e-12 * rr:
            h_try = t_end - t
            last = True
        # ---- one step --------------------------------------------------------------------
        if method == METHOD_RK4:
            _rk4_step(y, t, h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, yb, E, dE,
                      k2, k3, k4, tmp)
            elastances(t + h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
            rhs(yb, E, prm, fb)
        else:
            if method == METHOD_ODE23S:
                ok = _ros_step(y, t, h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, yb, fb,
                               err, E, dE, ws)
            else:
                ok = _rodas_step(y, t, h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, f0, yb,
                                 fb, err, E, dE, ws, coef, Kst)
            en = 0.0
            if ok:
                for i in range(N_STATE):
                    sc = atol[i] + rtol * max(abs(y[i]), abs(yb[i]))
                    r = abs(err[i]) / sc
                    if not math.isfinite(r):
                        r = 1e10
                    if rms:
                        en += r * r
                    elif r > en:
                        en = r
                if rms:
                    en = math.sqrt(en / N_STATE)
            else:
                en = 1e10
            if en > 1.0:
                n_rej += 1
                h = h_try * max(0.1, 0.8 * en ** (-1.0 / elo))
                if h < 1e-12:
                    return STATUS_STEP_UNDERFLOW, t
                continue
            fac = 4.0 if en < 1e-6 else min(4.0, 0.8 * en ** (-1.0 / elo))
            if not last:
                h = h_try * fac
            else:
                h = max(h, h_try * min(fac, 1.0))
        if not _all_finite(yb):
            return STATUS_NONFINITE, t + h_try
        n_steps += 1
        tb = t + h_try
        elastances(tb, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
        E_lv_b = E[1]
        dE_lv_b = dE[1]
        chamber_pressures(yb, E, prm, prb)

        # ---- valve events -------------------------------------------------------------------
        mi_a = _valve_openness(y, pra, prm, 0)
        mi_b = _valve_openness(yb, prb, prm, 0)
        ao_a = _valve_openness(y, pra, prm, 1)
        ao_b = _valve_openness(yb, prb, prm, 1)
        dynamic = prm[P_DYNAMIC] > 0.5
        if mi_a > 0.0 and mi_b <= 0.0:        # mitral closure: remember it
            s = mi_a / (mi_a - mi_b)
            if dynamic:
                s = _crossing_fraction(y, f0, yb, fb, h_try, I_THETA + 0, prm[P_THMIN], s)
            hermite(y, f0, yb, fb, h_try, s, ye)
            elastances(t + s * h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
            carry[0] = 1.0
            carry[1] = p0 + E[0] * (ye[I_VLA] - prm[P_V0 + 0])
            carry[2] = p0 + E[1] * (ye[I_VLV] - V0_lv)
            carry[3] = ye[I_VLA]
            carry[4] = ye[I_VLV]
        if (not ao_opened) and ao_a <= 0.0 and ao_b > 0.0:   # first aortic opening: end-diastole
            ao_opened = True
            if carry[0] > 0.5:
                ed_taken = True
                ed_p_la = carry[1]
                ed_p_lv = carry[2]
                ed_v_la = carry[3]
                ed_v_lv = carry[4]
        if ao_opened and (not es_taken) and ao_a > 0.0 and ao_b <= 0.0:   # aortic closure
            s = ao_a / (ao_a - ao_b)
            if dynamic:
                s = _crossing_fraction(y, f0, yb, fb, h_try, I_THETA + 1, prm[P_THMIN], s)
            hermite(y, f0, yb, fb, h_try, s, ye)
            es_taken = True
            es_v_lv = ye[I_VLV]

        # ---- output samples -------------------------------------------------------------------
        while j_sample < n_samples and (sample_times[j_sample] < tb or last):
            s = (sample_times[j_sample] - t) / h_try
            s = min(max(s, 0.0), 1.0)
            hermite(y, f0, yb, fb, h_try, s, ye)
            elastances(t + s * h_try, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
            signals(ye, E, prm, sig)
            for c in range(N_SIGNAL):
                samples[j_sample, c] = sig[c]
            j_sample += 1

        # ---- beat integrals (exact for the cubic Hermite interpolant) -------------------------
        hh = h_try
        c2 = hh * hh / 12.0
        plv_a = pra[1]
        plv_b = prb[1]
        dplv_a = dE_lv_a * (y[I_VLV] - V0_lv) + E_lv_a * f0[I_VLV]
        dplv_b = dE_lv_b * (yb[I_VLV] - V0_lv) + E_lv_b * fb[I_VLV]
        int_plv += 0.5 * hh * (plv_a + plv_b) + c2 * (dplv_a - dplv_b)
        m1, m2 = _step_moments(y, f0, yb, fb, I_PSAS, ref_sas, hh, c2)
        int_psas += m1
        int_psas2 += m2
        m1, m2 = _step_moments(y, f0, yb, fb, I_PPAS, ref_pas, hh, c2)
        int_ppas += m1
        int_ppas2 += m2
        m1, m2 = _step_moments(y, f0, yb, fb, I_PPVN, ref_pvn, hh, c2)
        int_ppvn += m1
        int_ppvn2 += m2
        if n_steps == 1:   # the beat's first point counts too
            psas_max = max(psas_max, y[I_PSAS])
            psas_min = min(psas_min, y[I_PSAS])
            ppas_max = max(ppas_max, y[I_PPAS])
            ppas_min = min(ppas_min, y[I_PPAS])
            vlv_max = max(vlv_max, y[I_VLV])
            vlv_min = min(vlv_min, y[I_VLV])
        psas_max = max(psas_max, yb[I_PSAS])
        psas_min = min(psas_min, yb[I_PSAS])
        ppas_max = max(ppas_max, yb[I_PPAS])
        ppas_min = min(ppas_min, yb[I_PPAS])
        vlv_max = max(vlv_max, yb[I_VLV])
        vlv_min = min(vlv_min, yb[I_VLV])
        # PV work by Simpson on the Hermite interpolant of V_lv (p_lv follows from V_lv and E)
        vm = 0.5 * (y[I_VLV] + yb[I_VLV]) + hh / 8.0 * (f0[I_VLV] - fb[I_VLV])
        dvm = 1.5 * (yb[I_VLV] - y[I_VLV]) / hh - 0.25 * (f0[I_VLV] + fb[I_VLV])
        elastances(t + 0.5 * hh, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
        plv_m = p0 + E[1] * (vm - V0_lv)
        pv_work += hh / 6.0 * (plv_a * f0[I_VLV] + 4.0 * plv_m * dvm + plv_b * fb[I_VLV])

        # ---- accept: stops, then move on ------------------------------------------------------
        clamped = _clamp_leaflets(yb, prm)
        if clamped:
            elastances(tb, t_start, T_vcp, T_vrp, atria_active, pw, prm, E, dE)
            rhs_work(yb, E, prm, fb, ws.sc, ws.pr)
        for i in range(N_STATE):
            y[i] = yb[i]
            f0[i] = fb[i]
        for i in range(10):
            pra[i] = prb[i]
        E_lv_a = E_lv_b
        dE_lv_a = dE_lv_b
        t = tb
        if last:
            t = t_end
            break

    if method != METHOD_RK4:
        h_state[0] = h
    # ---- the beat's metrics -------------------------------------------------------------------
    row[M_ED_FALLBACK] = 0.0
    row[M_ES_FALLBACK] = 0.0
    if not ed_taken:
        row[M_ED_FALLBACK] = 1.0
        if carry[0] > 0.5:
            ed_p_la, ed_p_lv, ed_v_la, ed_v_lv = carry[1], carry[2], carry[3], carry[4]
        else:
            ed_v_lv = vlv_max
            ed_v_la = y[I_VLA]
            ed_p_la = pra[0]
            ed_p_lv = pra[1]
    if not es_taken:
        row[M_ES_FALLBACK] = 1.0
        es_v_lv = vlv_min
    hr = 60.0 / rr
    row[M_T_START] = t_start
    row[M_RR] = rr
    row[M_HR] = hr
    row[M_P_LAED] = ed_p_la
    row[M_P_LVED] = ed_p_lv
    row[M_V_LAED] = ed_v_la
    row[M_V_LVED] = ed_v_lv
    row[M_V_LVES] = es_v_lv
    m = int_psas / rr
    row[M_PSAS_MEAN] = ref_sas + m
    row[M_PSAS_SD] = math.sqrt(max(int_psas2 / rr - m * m, 0.0))
    row[M_PSAS_SYST] = psas_max
    row[M_PSAS_DIAS] = psas_min
    m = int_ppas / rr
    row[M_PPAS_MEAN] = ref_pas + m
    row[M_PPAS_SD] = math.sqrt(max(int_ppas2 / rr - m * m, 0.0))
    row[M_PPAS_SYST] = ppas_max
    row[M_PPAS_DIAS] = ppas_min
    m = int_ppvn / rr
    row[M_PPVN_MEAN] = ref_pvn + m
    row[M_PPVN_SD] = math.sqrt(max(int_ppvn2 / rr - m * m, 0.0))
    sv = ed_v_lv - es_v_lv
    row[M_SV] = sv
    row[M_EF] = 100.0 * sv / ed_v_lv if ed_v_lv > 0.0 else 0.0
    row[M_CO] = sv * hr / 1000.0
    row[M_TTI] = int_plv * hr
    row[M_SW] = -pv_work * MMHG_ML_TO_J * hr
    row[M_N_STEPS] = n_steps
    row[M_N_REJECTED] = n_rej
    return STATUS_OK, t


@njit(cache=True, error_model='numpy')
def run_beats_kernel(y, t0, rr, rr_timing, prm, timing, atria_active, pw_prev, carry, sample_times, samples,
                     metrics, opts, h_state, coef):
    """Integrate len(rr) consecutive beats from (y, t0); y, pw_prev, carry, h_state updated.

    rr_timing[n] = the RR that sets beat n's activation durations (rr itself, or a running mean);
    timing = heart.py's timing vector. Samples are only written for the
    first beat (pass an empty sample_times for none). On failure y is restored to the start
    of the failed beat. Returns (status, beats completed, time of failure or end time).
    """
    t = t0
    y_save = np.empty(N_STATE)
    carry_save = np.empty(N_CARRY)
    pw = np.empty(4)
    no_times = np.empty(0)
    no_samples = np.empty((0, N_SIGNAL))
    for n in range(rr.shape[0]):
        r = rr[n]
        for i in range(N_STATE):
            y_save[i] = y[i]
        for i in range(N_CARRY):
            carry_save[i] = carry[i]
        h_save = h_state[0]
        r_t = rr_timing[n]
        _vcp, _vrp, lead, width = activation_durations(r_t, timing)
        pw[0] = pw_prev[0]
        pw[1] = pw_prev[1]
        pw[2] = t + r - lead
        pw[3] = width
        if n == 0:
            status, tf = integrate_beat(y, t, r, r_t, prm, timing, atria_active, pw, carry, sample_times,
                                        samples, metrics[n], opts, h_state, coef)
        else:
            status, tf = integrate_beat(y, t, r, r_t, prm, timing, atria_active, pw, carry, no_times,
                                        no_samples, metrics[n], opts, h_state, coef)
        if status != STATUS_OK:
            for i in range(N_STATE):
                y[i] = y_save[i]
            for i in range(N_CARRY):
                carry[i] = carry_save[i]
            h_state[0] = h_save
            return status, n, tf
        if atria_active:
            pw_prev[0] = pw[2]
            pw_prev[1] = pw[3]
        else:
            pw_prev[0] = -1e9
            pw_prev[1] = 0.0
        t = t + r
    return STATUS_OK, rr.shape[0], t
