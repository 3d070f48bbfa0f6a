"""Linear solvers for W x = b, W = I - γh·J (numba): the structured one and the dense fallback.

Structured (:func:`factor` / :func:`solve`): the four 2x2 leaflet blocks (θ, ω) of each valve
are eliminated first (a Schur complement that only touches the two ring states the valve
joins); what remains is a cyclic tridiagonal 14x14 system in circulation.RING order,
factorised without pivoting (fill only in the last row and column). If a pivot is tiny the
caller falls back to the dense pivoted LU (:func:`lu_factor` / :func:`lu_solve`).
"""
from __future__ import annotations

from numba import njit

from .circulation import (I_OMEGA, I_THETA, JV_A_TH, JV_B_TH, JV_W_A, JV_W_B, JV_W_TH, JV_W_W,
                          N_RING, RING, RING_POS, VALVE_FROM, VALVE_TO)

# valve elimination coefficients: D, s_a, s_b, W[a,θ], W[b,θ], hd·Jωθ, hd·∂θ'/∂ω (0 for orifice)
VC_D, VC_SA, VC_SB, VC_WA, VC_WB, VC_HJ, VC_HT = range(7)
N_VC = 7
PIVOT_RTOL = 1e-10


@njit(cache=True, error_model='numpy')
def factor(Jc, jv, hd, dynamic, Wc, vc):
    """Factorise W = I - hd·J (structured); Wc (14x14) and vc (4xN_VC) receive the factors.
    Returns False if a pivot is too small for the unpivoted elimination."""
    n = N_RING
    for i in range(n):
        for j in range(n):
            Wc[i, j] = -hd * Jc[i, j]
        Wc[i, i] += 1.0
    ht = hd if dynamic else 0.0      # dθ/dt = ω only with leaflet dynamics
    for k in range(4):
        D = 1.0 - hd * jv[k, JV_W_W] - ht * hd * jv[k, JV_W_TH]
        if abs(D) < 1e-3:
            return False
        ia = RING_POS[VALVE_FROM[k]]
        ib = RING_POS[VALVE_TO[k]]
        wa = -hd * jv[k, JV_A_TH]
        wb = -hd * jv[k, JV_B_TH]
        sa = ht * hd * jv[k, JV_W_A] / D
        sb = ht * hd * jv[k, JV_W_B] / D
        vc[k, VC_D] = D
        vc[k, VC_SA] = sa
        vc[k, VC_SB] = sb
        vc[k, VC_WA] = wa
        vc[k, VC_WB] = wb
        vc[k, VC_HJ] = hd * jv[k, JV_W_TH]
        vc[k, VC_HT] = ht
        Wc[ia, ia] += wa * sa
        Wc[ia, ib] += wa * sb
        Wc[ib, ia] += wb * sa
        Wc[ib, ib] += wb * sb
    last = n - 1
    for k in range(n - 1):
        piv = Wc[k, k]
        scale = abs(Wc[k, k]) + abs(Wc[k, k + 1]) + abs(Wc[k, last])
        if abs(piv) <= PIVOT_RTOL * scale or piv == 0.0:
            return False
        inv = 1.0 / piv
        for r in range(2):
            i = k + 1 if r == 0 else last
            if r == 1 and k + 1 == last:
                break
            l = Wc[i, k] * inv
            Wc[i, k] = l
            if l != 0.0:
                Wc[i, k + 1] -= l * Wc[k, k + 1]
                if k + 1 != last:
                    Wc[i, last] -= l * Wc[k, last]
    if Wc[last, last] == 0.0:
        return False
    return True


@njit(cache=True, error_model='numpy')
def solve(Wc, vc, jv, hd, b, x, br):
    """x = W^-1 b (22-vectors in state order) with the factors of `factor`; br is a 14-work array."""
    n = N_RING
    last = n - 1
    for i in range(n):
        br[i] = b[RING[i]]
    for k in range(4):
        bt = b[I_THETA + k]
        bw = b[I_OMEGA + k]
        r_th = bt + vc[k, VC_HT] * (bw + vc[k, VC_HJ] * bt) / vc[k, VC_D]
        br[RING_POS[VALVE_FROM[k]]] -= vc[k, VC_WA] * r_th
        br[RING_POS[VALVE_TO[k]]] -= vc[k, VC_WB] * r_th
    # forward (unit lower: sub-diagonal and last row)
    for k in range(n - 1):
        br[k + 1] -= Wc[k + 1, k] * br[k]
        if k + 1 != last:
            br[last] -= Wc[last, k] * br[k]
    # backward
    br[last] = br[last] / Wc[last, last]
    for i in range(n - 2, -1, -1):
        s = br[i] - Wc[i, i + 1] * br[i + 1]
        if i + 1 != last:
            s -= Wc[i, last] * br[last]
        br[i] = s / Wc[i, i]
    for i in range(n):
        x[RING[i]] = br[i]
    for k in range(4):
        bt = b[I_THETA + k]
        bw = b[I_OMEGA + k]
        xa = br[RING_POS[VALVE_FROM[k]]]
        xb = br[RING_POS[VALVE_TO[k]]]
        xw = (bw + vc[k, VC_HJ] * bt + hd * (jv[k, JV_W_A] * xa + jv[k, JV_W_B] * xb)) / vc[k, VC_D]
        x[I_OMEGA + k] = xw
        x[I_THETA + k] = bt + vc[k, VC_HT] * xw


@njit(cache=True, error_model='numpy')
def lu_factor(A, piv):
    """Dense in-place LU with partial pivoting (zeros below the pivot are skipped).
    Returns False if A is singular."""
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
    """Solve A x = b in place (b becomes x) with the factors of lu_factor."""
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
