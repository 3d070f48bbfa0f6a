"""One integration step of each method the beat loop offers (compiled with numba).

* :func:`rodas_step`: a KPP-form Rosenbrock method (the coefficient sets of rosenbrock.py;
  RODAS4 by default). Each stage solves (I - γhJ) k = ... with the analytic Jacobian
  (circulation.jacobian_ring_work) and the structured O(n) solver of linsolve.py, so the stiff
  aortic-sinus / sqrt-valve modes do not limit the step.
* :func:`ode23s_step`: the Shampine-Reichelt modified Rosenbrock 2(3) W-method (MATLAB's ode23s).
* :func:`rk4_step`: classic fixed-step RK4 (a reference; explicit, so only small steps are safe).

Every step takes the beat's activation context ``beat`` (heart.elastances) and returns the new
state ``ynew``; the adaptive ones also f(t+h, ynew) (``fnew``, first-same-as-last) and the local
error estimate ``err``, and return False if W = I - γhJ is singular. If the structured solver
reports a tiny pivot, W is factorised densely (linsolve.lu_factor) instead.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from . import linsolve
from .circulation import (N_RING, N_STATE, P_DYNAMIC, node_scales, jacobian, jacobian_ring_work,
                          rhs, rhs_work)
from .heart import elastances

# ode23s (Shampine & Reichelt 1997): d = 1/(2 + sqrt 2) and e32 = 6 + sqrt 2
ODE23S_D = 1.0 / (2.0 + math.sqrt(2.0))
ODE23S_E32 = 6.0 + math.sqrt(2.0)

# work arrays of the Rosenbrock steps (a namedtuple is passed to numba as one tuple)
Workspace = namedtuple('Workspace', 'k1 k2 k3 tmp f1 ft br Jc jv Wc vc J W piv sc pr dpt cj')


@njit(cache=True, error_model='numpy')
def make_workspace(prm):
    """The work arrays of one beat (sc holds the node scales of prm)."""
    ws = Workspace(np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE),
                   np.empty(N_STATE), np.empty(N_STATE), np.empty(N_RING),
                   np.empty((N_RING, N_RING)), np.empty((4, 6)), np.empty((N_RING, N_RING)),
                   np.empty((4, linsolve.N_VC)), np.empty((N_STATE, N_STATE)),
                   np.empty((N_STATE, N_STATE)), np.empty(N_STATE, dtype=np.int64),
                   np.empty(10), np.empty(10), np.empty(10), np.empty(8))
    node_scales(prm, ws.sc)
    return ws


@njit(cache=True, error_model='numpy')
def rk4_step(y, t, h, beat, prm, f0, ynew, E, dE, k2, k3, k4, tmp):
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * f0[i]
    elastances(t + 0.5 * h, beat, prm, E, dE)
    rhs(tmp, E, prm, k2)
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    rhs(tmp, E, prm, k3)
    for i in range(N_STATE):
        tmp[i] = y[i] + h * k3[i]
    elastances(t + h, beat, prm, E, dE)
    rhs(tmp, E, prm, k4)
    for i in range(N_STATE):
        ynew[i] = y[i] + h / 6.0 * (f0[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model='numpy')
def _factor_w(y, E, dE, prm, hd, ws):
    """Factorise W = I - hd·J at y: structured (returns 1), dense fallback (2), singular (0).
    ws.ft receives ∂f/∂t."""
    jacobian_ring_work(y, E, dE, prm, ws.Jc, ws.jv, ws.ft, ws.sc, ws.pr, ws.dpt)
    if linsolve.factor(ws.Jc, ws.jv, hd, prm[P_DYNAMIC] > 0.5, ws.Wc, ws.vc):
        return 1
    jacobian(y, E, dE, prm, ws.J, ws.ft)
    for i in range(N_STATE):
        for j in range(N_STATE):
            ws.W[i, j] = -hd * ws.J[i, j]
        ws.W[i, i] += 1.0
    if not linsolve.lu_factor(ws.W, ws.piv):
        return 0
    return 2


@njit(cache=True, error_model='numpy')
def _w_solve(ws, structured, hd, b, x):
    """x = W^-1 b with the factors of _factor_w."""
    if structured:
        linsolve.solve(ws.Wc, ws.vc, ws.jv, hd, b, x, ws.br)
    else:
        for i in range(N_STATE):
            x[i] = b[i]
        linsolve.lu_solve(ws.W, ws.piv, x)


@njit(cache=True, error_model='numpy')
def ode23s_step(y, t, h, beat, prm, f0, ynew, fnew, err, E, dE, ws):
    """One ode23s step; returns False if W is singular. fnew = f(t+h, ynew) (FSAL)."""
    d = ODE23S_D
    k1, k2, k3, tmp, f1, ft = ws.k1, ws.k2, ws.k3, ws.tmp, ws.f1, ws.ft
    elastances(t, beat, prm, E, dE)
    hd = h * d
    kind = _factor_w(y, E, dE, prm, hd, ws)
    if kind == 0:
        return False
    structured = kind == 1
    for i in range(N_STATE):
        tmp[i] = f0[i] + hd * ft[i]
    _w_solve(ws, structured, hd, tmp, k1)
    for i in range(N_STATE):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    elastances(t + 0.5 * h, beat, prm, E, dE)
    rhs_work(tmp, E, prm, f1, ws.sc, ws.pr)
    for i in range(N_STATE):
        tmp[i] = f1[i] - k1[i]
    _w_solve(ws, structured, hd, tmp, k2)
    for i in range(N_STATE):
        k2[i] += k1[i]
        ynew[i] = y[i] + h * k2[i]
    elastances(t + h, beat, prm, E, dE)
    rhs_work(ynew, E, prm, fnew, ws.sc, ws.pr)
    for i in range(N_STATE):
        tmp[i] = fnew[i] - ODE23S_E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]) + hd * ft[i]
    _w_solve(ws, structured, hd, tmp, k3)
    for i in range(N_STATE):
        err[i] = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i])
    return True


@njit(cache=True, error_model='numpy', inline='always')
def rodas_step(y, t, h, beat, prm, f0, ynew, fnew, err, E, dE, ws, coef, Kst, same_point):
    """One step of a KPP-form Rosenbrock method (coef = (a, c, m, e, alpha, gamma, (γ, elo))).
    fnew = f(t+h, ynew). Returns False if W = I - γhJ is singular. same_point: the last call
    was at the same (t, y) (a retry), so ws still holds its Jacobian and ∂f/∂t (the same numbers).

    The factorisation and the stage solves are written out here rather than calling
    _factor_w/_w_solve as ode23s_step does: that costs ~10-25 % of the whole integration
    (benchmarks/bench_model.py), and this is the default method. For the same reason this
    function and linsolve.factor/solve are inlined into their callers (inline='always': no
    arrays passed or reference-counted per call; ~8 % less CPU per beat, the same numbers, for
    ~20 % more compile time on the first start)."""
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
    elastances(t, beat, prm, E, dE)
    hg = h * gdiag[0]
    if not same_point:
        jacobian_ring_work(y, E, dE, prm, Jc, jv, ft, sc, pr, ws.dpt)
    structured = linsolve.factor(Jc, jv, hg, prm[P_DYNAMIC] > 0.5, Wc, vc)
    if not structured:
        jacobian(y, E, dE, prm, ws.J, ft)
        for i in range(N_STATE):
            for j in range(N_STATE):
                Wd[i, j] = -hg * ws.J[i, j]
            Wd[i, i] += 1.0
        if not linsolve.lu_factor(Wd, piv):
            return False
    inv_h = 1.0 / h
    for st in range(ns):
        if st == 0:
            for i in range(N_STATE):
                Fi[i] = f0[i]
        else:
            same_point = alpha[st] == 0.0      # a stage at (t, y) reuses f0 (RODAS3's second)
            for j in range(st):
                if a[st, j] != 0.0:
                    same_point = False
            if same_point:
                for i in range(N_STATE):
                    Fi[i] = f0[i]
            else:
                # the sums run stage by stage over whole vectors (the same additions per state,
                # in the same order, so the same numbers; contiguous rows vectorise)
                for i in range(N_STATE):
                    tmp[i] = y[i]
                for j in range(st):
                    aj = a[st, j]
                    for i in range(N_STATE):
                        tmp[i] += aj * Kst[j, i]
                elastances(t + alpha[st] * h, beat, prm, E, dE)
                rhs_work(tmp, E, prm, Fi, sc, pr)
        hgam = h * gam[st]
        for j in range(st):
            cj[j] = c[st, j] * inv_h
        for i in range(N_STATE):
            tmp[i] = Fi[i] + hgam * ft[i]
        for j in range(st):
            cjj = cj[j]
            for i in range(N_STATE):
                tmp[i] += cjj * Kst[j, i]
        for i in range(N_STATE):
            tmp[i] = hg * tmp[i]
        if structured:
            linsolve.solve(Wc, vc, jv, hg, tmp, xk, br)
        else:
            for i in range(N_STATE):
                xk[i] = tmp[i]
            linsolve.lu_solve(Wd, piv, xk)
        for i in range(N_STATE):
            Kst[st, i] = xk[i]
    for i in range(N_STATE):
        ynew[i] = y[i]
        err[i] = 0.0
    for st in range(ns):
        ms = m[st]
        es = e[st]
        for i in range(N_STATE):
            ynew[i] += ms * Kst[st, i]
            err[i] += es * Kst[st, i]
    elastances(t + h, beat, prm, E, dE)
    rhs_work(ynew, E, prm, fnew, sc, pr)
    return True


