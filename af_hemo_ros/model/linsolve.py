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

# valve elimination coefficients: 1/D, s_a, s_b, W[a,θ], W[b,θ], hd·Jωθ, hd·∂θ'/∂ω (0 for orifice)
VC_DINV, VC_SA, VC_SB, VC_WA, VC_WB, VC_HJ, VC_HT = range(7)
N_VC = 7
PIVOT_RTOL = 1e-10
# the factors of the cyclic tridiagonal ring matrix, one row per ring position i, in columns of Wc:
# 1/pivot, super-diagonal W[i, i+1], multiplier of row i+1, last column W[i, last], multiplier of
# the last row (only these entries are ever non-zero: O(n) work and no divisions in solve)
F_DINV, F_UP, F_LOW, F_COL, F_ROW = range(5)
_LAST = N_RING - 1
for _k in range(4):     # every valve joins two ring neighbours, so its Schur term stays tridiagonal
    assert RING_POS[VALVE_TO[_k]] == RING_POS[VALVE_FROM[_k]] + 1


@njit(cache=True, error_model='numpy', inline='always')
def factor(Jc, jv, hd, dynamic, Wc, vc):
    """Factorise W = I - hd·J (structured); Wc (N_RING x >= 5) and vc (4 x N_VC) receive the
    factors. Returns False if a pivot is too small for the unpivoted elimination."""
    last = _LAST
    for i in range(N_RING):
        Wc[i, F_DINV] = 1.0 - hd * Jc[i, i]
        Wc[i, F_COL] = 0.0
        Wc[i, F_ROW] = 0.0
        if i < last:
            Wc[i, F_UP] = -hd * Jc[i, i + 1]
            Wc[i, F_LOW] = -hd * Jc[i + 1, i]
    ht = hd if dynamic else 0.0      # dθ/dt = ω only with leaflet dynamics
    for k in range(4):
        D = 1.0 - hd * jv[k, JV_W_W] - ht * hd * jv[k, JV_W_TH]
        if abs(D) < 1e-3:
            return False
        ia = RING_POS[VALVE_FROM[k]]
        wa = -hd * jv[k, JV_A_TH]
        wb = -hd * jv[k, JV_B_TH]
        sa = ht * hd * jv[k, JV_W_A] / D
        sb = ht * hd * jv[k, JV_W_B] / D
        vc[k, VC_DINV] = 1.0 / D
        vc[k, VC_SA] = sa
        vc[k, VC_SB] = sb
        vc[k, VC_WA] = wa
        vc[k, VC_WB] = wb
        vc[k, VC_HJ] = hd * jv[k, JV_W_TH]
        vc[k, VC_HT] = ht
        Wc[ia, F_DINV] += wa * sa
        Wc[ia, F_UP] += wa * sb
        Wc[ia, F_LOW] += wb * sa
        Wc[ia + 1, F_DINV] += wb * sb
    # the ring's closing entries become the first entries of the last column and row
    Wc[0, F_COL] = -hd * Jc[0, last]
    Wc[0, F_ROW] = -hd * Jc[last, 0]
    Wc[last - 1, F_COL] += Wc[last - 1, F_UP]
    Wc[last - 1, F_ROW] += Wc[last - 1, F_LOW]
    d_last = Wc[last, F_DINV]
    for k in range(last):
        piv = Wc[k, F_DINV]
        scale = abs(piv) + abs(Wc[k, F_UP]) + abs(Wc[k, F_COL])
        if abs(piv) <= PIVOT_RTOL * scale or piv == 0.0:
            return False
        inv = 1.0 / piv
        Wc[k, F_DINV] = inv
        mr = Wc[k, F_ROW] * inv
        Wc[k, F_ROW] = mr
        d_last -= mr * Wc[k, F_COL]
        if k < last - 1:
            m = Wc[k, F_LOW] * inv
            Wc[k, F_LOW] = m
            u = Wc[k, F_UP]
            Wc[k + 1, F_DINV] -= m * u
            Wc[k + 1, F_COL] -= m * Wc[k, F_COL]
            Wc[k + 1, F_ROW] -= mr * u
    if d_last == 0.0:
        return False
    Wc[last, F_DINV] = 1.0 / d_last
    return True


@njit(cache=True, error_model='numpy', inline='always')
def solve(Wc, vc, jv, hd, b, x, br):
    """x = W^-1 b (22-vectors in state order) with the factors of `factor`; br is a 14-work array."""
    last = _LAST
    for i in range(N_RING):
        br[i] = b[RING[i]]
    for k in range(4):
        bt = b[I_THETA + k]
        bw = b[I_OMEGA + k]
        r_th = bt + vc[k, VC_HT] * (bw + vc[k, VC_HJ] * bt) * vc[k, VC_DINV]
        br[RING_POS[VALVE_FROM[k]]] -= vc[k, VC_WA] * r_th
        br[RING_POS[VALVE_TO[k]]] -= vc[k, VC_WB] * r_th
    # forward (unit lower: sub-diagonal and last row)
    b_last = br[last]
    for k in range(last - 1):
        br[k + 1] -= Wc[k, F_LOW] * br[k]
        b_last -= Wc[k, F_ROW] * br[k]
    b_last -= Wc[last - 1, F_ROW] * br[last - 1]
    # backward
    x_last = b_last * Wc[last, F_DINV]
    br[last] = x_last
    br[last - 1] = (br[last - 1] - Wc[last - 1, F_COL] * x_last) * Wc[last - 1, F_DINV]
    for i in range(last - 2, -1, -1):
        br[i] = (br[i] - Wc[i, F_UP] * br[i + 1] - Wc[i, F_COL] * x_last) * Wc[i, F_DINV]
    for i in range(N_RING):
        x[RING[i]] = br[i]
    for k in range(4):
        bt = b[I_THETA + k]
        bw = b[I_OMEGA + k]
        xa = br[RING_POS[VALVE_FROM[k]]]
        xb = br[RING_POS[VALVE_TO[k]]]
        xw = (bw + vc[k, VC_HJ] * bt + hd * (jv[k, JV_W_A] * xa + jv[k, JV_W_B] * xb)) * vc[k, VC_DINV]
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
