"""What a beat's metrics need, gathered step by step by the beat loop (compiled with numba).

Per accepted step the loop calls :func:`valve_events` (mitral closure, aortic opening and
closure, located inside the step on the cubic Hermite interpolant) and :func:`accumulate_step`
(the beat integrals, exact for the interpolant: trapezoid + end-slope correction, Simpson for
the PV-loop area; the pressure extrema). :func:`write_metric_row` turns the accumulator into
the beat's metric row (layout metrics.ROW_COLUMN, definitions in metrics.py).

The accumulator is one float64 array with the A_* layout below (flags are 0.0/1.0), so the
pieces can be separate functions without changing a single floating-point operation.
carry = the last mitral closure (found, p_la, p_lv, V_la, V_lv), carried across beats.
"""
from __future__ import annotations

import math

from numba import njit

from .circulation import (I_PPAS, I_PPVN, I_PSAS, I_THETA, I_VLA, I_VLV, P_DYNAMIC, P_P0, P_THMIN,
                          P_V0, VALVE_FROM, VALVE_TO)
from .heart import elastances
from .interpolation import crossing_fraction, hermite, step_moments
from .metrics import ROW_COLUMN

(A_INT_PLV, A_INT_PSAS, A_INT_PSAS2, A_INT_PPAS, A_INT_PPAS2, A_INT_PPVN, A_INT_PPVN2, A_PV_WORK,
 A_PSAS_MAX, A_PSAS_MIN, A_PPAS_MAX, A_PPAS_MIN, A_VLV_MAX, A_VLV_MIN, A_REF_SAS, A_REF_PAS,
 A_REF_PVN, A_ED_TAKEN, A_ES_TAKEN, A_AO_OPENED, A_ED_P_LA, A_ED_P_LV, A_ED_V_LA, A_ED_V_LV,
 A_ES_V_LV) = range(25)
N_ACC = 25
# A_PV_WORK: ∮ p_lv dV_lv [mmHg ml], the PV-loop area is its negative

N_CARRY = 5
MMHG_ML_TO_J = 1.33322e-4

# metric row columns (generated from metrics.METRIC_NAMES)
M_T_START = ROW_COLUMN['t_start_s']
M_RR = ROW_COLUMN['rr_s']
M_HR = ROW_COLUMN['heart_rate_bpm']
M_P_LAED = ROW_COLUMN['p_laed']
M_P_LVED = ROW_COLUMN['p_lved']
M_V_LAED = ROW_COLUMN['v_laed']
M_V_LVED = ROW_COLUMN['v_lved']
M_V_LVES = ROW_COLUMN['v_lves']
M_PSAS_MEAN = ROW_COLUMN['p_sas_mean']
M_PSAS_SYST = ROW_COLUMN['p_sas_syst']
M_PSAS_DIAS = ROW_COLUMN['p_sas_dias']
M_PPAS_MEAN = ROW_COLUMN['p_pas_mean']
M_PPAS_SYST = ROW_COLUMN['p_pas_syst']
M_PPAS_DIAS = ROW_COLUMN['p_pas_dias']
M_PPVN_MEAN = ROW_COLUMN['p_pvn_mean']
M_SV = ROW_COLUMN['sv']
M_EF = ROW_COLUMN['ef']
M_CO = ROW_COLUMN['co']
M_TTI = ROW_COLUMN['tti_min']
M_SW = ROW_COLUMN['sw_min']
M_PSAS_SD = ROW_COLUMN['p_sas_sd']
M_PPAS_SD = ROW_COLUMN['p_pas_sd']
M_PPVN_SD = ROW_COLUMN['p_pvn_sd']
M_N_STEPS = ROW_COLUMN['n_steps']
M_N_REJECTED = ROW_COLUMN['n_rejected']
M_ED_FALLBACK = ROW_COLUMN['ed_fallback']
M_ES_FALLBACK = ROW_COLUMN['es_fallback']


@njit(cache=True, error_model='numpy', inline='always')
def begin_beat(acc, y):
    """Reset the accumulator at the beat's first point y (pressures integrate as deviations
    from their value there)."""
    for i in range(N_ACC):
        acc[i] = 0.0
    for i in (A_PSAS_MAX, A_PPAS_MAX, A_VLV_MAX):
        acc[i] = -1e300
    for i in (A_PSAS_MIN, A_PPAS_MIN, A_VLV_MIN):
        acc[i] = 1e300
    acc[A_REF_SAS] = y[I_PSAS]
    acc[A_REF_PAS] = y[I_PPAS]
    acc[A_REF_PVN] = y[I_PPVN]


@njit(cache=True, error_model='numpy', inline='always')
def valve_openness(y, pr, prm, k):
    """> 0 when valve k is open (theta above its stop, or forward pressure drop for an orifice)."""
    if prm[P_DYNAMIC] > 0.5:
        return y[I_THETA + k] - prm[P_THMIN]
    return pr[VALVE_FROM[k]] - pr[VALVE_TO[k]]


@njit(cache=True, error_model='numpy', inline='always')
def valve_events(acc, carry, y, f0, yb, fb, t, h, pra, prb, beat, prm, E, dE, ye):
    """Detect the valve events of the step [t, t + h] from (y, f0, pra) to (yb, fb, prb):
    a mitral closure updates carry; the beat's first aortic opening takes end-diastole from
    the last mitral closure; the first aortic closure after it is end-systole.
    E, dE, ye are scratch."""
    mi_a = valve_openness(y, pra, prm, 0)
    mi_b = valve_openness(yb, prb, prm, 0)
    ao_a = valve_openness(y, pra, prm, 1)
    ao_b = valve_openness(yb, prb, prm, 1)
    dynamic = prm[P_DYNAMIC] > 0.5
    if mi_a > 0.0 and mi_b <= 0.0:        # mitral closure: remember it
        s = mi_a / (mi_a - mi_b)
        if dynamic:
            s = crossing_fraction(y, f0, yb, fb, h, I_THETA + 0, prm[P_THMIN], s)
        hermite(y, f0, yb, fb, h, s, ye)
        elastances(t + s * h, beat, prm, E, dE)
        carry[0] = 1.0
        carry[1] = prm[P_P0] + E[0] * (ye[I_VLA] - prm[P_V0 + 0])
        carry[2] = prm[P_P0] + E[1] * (ye[I_VLV] - prm[P_V0 + 1])
        carry[3] = ye[I_VLA]
        carry[4] = ye[I_VLV]
    if acc[A_AO_OPENED] < 0.5 and ao_a <= 0.0 and ao_b > 0.0:   # first aortic opening: end-diastole
        acc[A_AO_OPENED] = 1.0
        if carry[0] > 0.5:
            acc[A_ED_TAKEN] = 1.0
            acc[A_ED_P_LA] = carry[1]
            acc[A_ED_P_LV] = carry[2]
            acc[A_ED_V_LA] = carry[3]
            acc[A_ED_V_LV] = carry[4]
    if acc[A_AO_OPENED] > 0.5 and acc[A_ES_TAKEN] < 0.5 and ao_a > 0.0 and ao_b <= 0.0:   # aortic closure
        s = ao_a / (ao_a - ao_b)
        if dynamic:
            s = crossing_fraction(y, f0, yb, fb, h, I_THETA + 1, prm[P_THMIN], s)
        hermite(y, f0, yb, fb, h, s, ye)
        acc[A_ES_TAKEN] = 1.0
        acc[A_ES_V_LV] = ye[I_VLV]


@njit(cache=True, error_model='numpy', inline='always')
def _extrema(acc, y):
    acc[A_PSAS_MAX] = max(acc[A_PSAS_MAX], y[I_PSAS])
    acc[A_PSAS_MIN] = min(acc[A_PSAS_MIN], y[I_PSAS])
    acc[A_PPAS_MAX] = max(acc[A_PPAS_MAX], y[I_PPAS])
    acc[A_PPAS_MIN] = min(acc[A_PPAS_MIN], y[I_PPAS])
    acc[A_VLV_MAX] = max(acc[A_VLV_MAX], y[I_VLV])
    acc[A_VLV_MIN] = min(acc[A_VLV_MIN], y[I_VLV])


@njit(cache=True, error_model='numpy', inline='always')
def accumulate_step(acc, y, f0, yb, fb, t, hh, first_step, pra, prb, lv_a, lv_b, beat, prm, E, dE):
    """Add the step [t, t + hh] to the beat integrals and extrema. lv_a, lv_b = (E_lv, dE_lv/dt)
    at the step's ends; first_step: the beat's first point counts for the extrema too.
    E, dE are scratch."""
    p0 = prm[P_P0]
    V0_lv = prm[P_V0 + 1]
    c2 = hh * hh / 12.0
    plv_a = pra[1]
    plv_b = prb[1]
    dplv_a = lv_a[1] * (y[I_VLV] - V0_lv) + lv_a[0] * f0[I_VLV]
    dplv_b = lv_b[1] * (yb[I_VLV] - V0_lv) + lv_b[0] * fb[I_VLV]
    acc[A_INT_PLV] += 0.5 * hh * (plv_a + plv_b) + c2 * (dplv_a - dplv_b)
    m1, m2 = step_moments(y, f0, yb, fb, I_PSAS, acc[A_REF_SAS], hh, c2)
    acc[A_INT_PSAS] += m1
    acc[A_INT_PSAS2] += m2
    m1, m2 = step_moments(y, f0, yb, fb, I_PPAS, acc[A_REF_PAS], hh, c2)
    acc[A_INT_PPAS] += m1
    acc[A_INT_PPAS2] += m2
    m1, m2 = step_moments(y, f0, yb, fb, I_PPVN, acc[A_REF_PVN], hh, c2)
    acc[A_INT_PPVN] += m1
    acc[A_INT_PPVN2] += m2
    if first_step:
        _extrema(acc, y)
    _extrema(acc, yb)
    # PV work by Simpson on the Hermite interpolant of V_lv (p_lv follows from V_lv and E)
    vm = 0.5 * (y[I_VLV] + yb[I_VLV]) + hh / 8.0 * (f0[I_VLV] - fb[I_VLV])
    dvm = 1.5 * (yb[I_VLV] - y[I_VLV]) / hh - 0.25 * (f0[I_VLV] + fb[I_VLV])
    elastances(t + 0.5 * hh, beat, prm, E, dE)
    plv_m = p0 + E[1] * (vm - V0_lv)
    acc[A_PV_WORK] += hh / 6.0 * (plv_a * f0[I_VLV] + 4.0 * plv_m * dvm + plv_b * fb[I_VLV])


@njit(cache=True, error_model='numpy', inline='always')
def _signal_mean_sd(acc, i_int, i_int2, i_ref, rr):
    m = acc[i_int] / rr
    return acc[i_ref] + m, math.sqrt(max(acc[i_int2] / rr - m * m, 0.0))


@njit(cache=True, error_model='numpy')
def write_metric_row(row, acc, carry, y_end, pr_end, t_start, rr, n_steps, n_rejected):
    """The beat's metric row from the accumulator (y_end, pr_end: state and node pressures at
    the beat's end, for the end-diastole fallback when no mitral closure was ever seen)."""
    ed_p_la = acc[A_ED_P_LA]
    ed_p_lv = acc[A_ED_P_LV]
    ed_v_la = acc[A_ED_V_LA]
    ed_v_lv = acc[A_ED_V_LV]
    es_v_lv = acc[A_ES_V_LV]
    row[M_ED_FALLBACK] = 0.0
    row[M_ES_FALLBACK] = 0.0
    if acc[A_ED_TAKEN] < 0.5:
        row[M_ED_FALLBACK] = 1.0
        if carry[0] > 0.5:
            ed_p_la, ed_p_lv, ed_v_la, ed_v_lv = carry[1], carry[2], carry[3], carry[4]
        else:
            ed_v_lv = acc[A_VLV_MAX]
            ed_v_la = y_end[I_VLA]
            ed_p_la = pr_end[0]
            ed_p_lv = pr_end[1]
    if acc[A_ES_TAKEN] < 0.5:
        row[M_ES_FALLBACK] = 1.0
        es_v_lv = acc[A_VLV_MIN]
    hr = 60.0 / rr
    row[M_T_START] = t_start
    row[M_RR] = rr
    row[M_HR] = hr
    row[M_P_LAED] = ed_p_la
    row[M_P_LVED] = ed_p_lv
    row[M_V_LAED] = ed_v_la
    row[M_V_LVED] = ed_v_lv
    row[M_V_LVES] = es_v_lv
    row[M_PSAS_MEAN], row[M_PSAS_SD] = _signal_mean_sd(acc, A_INT_PSAS, A_INT_PSAS2, A_REF_SAS, rr)
    row[M_PSAS_SYST] = acc[A_PSAS_MAX]
    row[M_PSAS_DIAS] = acc[A_PSAS_MIN]
    row[M_PPAS_MEAN], row[M_PPAS_SD] = _signal_mean_sd(acc, A_INT_PPAS, A_INT_PPAS2, A_REF_PAS, rr)
    row[M_PPAS_SYST] = acc[A_PPAS_MAX]
    row[M_PPAS_DIAS] = acc[A_PPAS_MIN]
    row[M_PPVN_MEAN], row[M_PPVN_SD] = _signal_mean_sd(acc, A_INT_PPVN, A_INT_PPVN2, A_REF_PVN, rr)
    sv = ed_v_lv - es_v_lv
    row[M_SV] = sv
    row[M_EF] = 100.0 * sv / ed_v_lv if ed_v_lv > 0.0 else 0.0
    row[M_CO] = sv * hr / 1000.0
    row[M_TTI] = acc[A_INT_PLV] * hr
    row[M_SW] = -acc[A_PV_WORK] * MMHG_ML_TO_J * hr
    row[M_N_STEPS] = n_steps
    row[M_N_REJECTED] = n_rejected
