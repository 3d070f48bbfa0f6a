"""Compiled beat-by-beat integration of the K&S model (numba, cache=True): the beat loop.

:func:`run_beats_kernel` integrates consecutive beats; per beat it evaluates the timing law
once (heart.activation_durations) and calls :func:`integrate_beat`, whose loop is made of named steps:

1. step control: one trial step of the chosen method (steppers.py), its error norm
   (:func:`error_norm`) and the next step size (:func:`next_step_size`, and by default not
   larger than Gustafsson's predictive step, :func:`predictive_step_size`, which keeps steps
   from growing into a rejection; not larger than the step just accepted if that followed a
   rejection); rejected steps retry. A step in which a
   leaflet reaches its stop (:func:`stop_fraction`) is redone up to the stop, so the kink of
   θ(t) there lies on a step boundary instead of inside a step;
2. valve events of the accepted step (beat_accumulator.valve_events: mitral closure, aortic
   opening/closure, located inside the step by interpolation);
3. sampling: the requested output samples inside the step (:func:`write_samples`, cubic
   Hermite interpolation);
4. metric accumulation (beat_accumulator.accumulate_step: integrals exact for the cubic
   Hermite interpolant);
5. the leaflet stops (circulation.clamp_leaflets: theta clamped to [theta_min, theta_max],
   omega reset to 0), then the next step.

Methods: ``METHOD_RODAS`` (default; RODAS4 coefficients of rosenbrock.py, RODAS3 also
available), ``METHOD_ODE23S`` (MATLAB's ode23s W-method) and ``METHOD_RK4`` (fixed step, a
reference).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .beat_accumulator import (N_ACC, N_CARRY, accumulate_step, begin_beat, valve_events,
                               write_metric_row)
from .circulation import (I_THETA, N_SIGNAL, N_STATE, P_DYNAMIC, P_THMAX, P_THMIN, chamber_pressures,
                          clamp_leaflets, rhs, rhs_work, signals)
from .heart import activation_durations, elastances
from .interpolation import crossing_fraction, hermite
from .steppers import make_workspace, ode23s_step, rk4_step, rodas_step

METHOD_RK4 = 0
METHOD_ODE23S = 1       # Shampine-Reichelt modified Rosenbrock 2(3) W-method
METHOD_RODAS = 2        # KPP-form Rosenbrock with a coefficient set from rosenbrock.py

# options vector: method, RK4 step, relative tolerance, absolute tolerances by state block
# (volumes ml, pressures mmHg, inductor flows ml/s, angles rad, angular velocities rad/s),
# largest step, first trial step of every beat, error norm (0 max, 1 RMS), order of the error
# estimate (the step-size exponent), locate leaflet stops (1) or only clamp after the step (0),
# no growth of the step right after a rejected one (1, as Hairer & Wanner's RODAS) or growth (0),
# Gustafsson's predictive step-size control (1, as Hairer & Wanner's RODAS) or the standard one (0)
(O_METHOD, O_H_FIXED, O_RTOL, O_ATOL_V, O_ATOL_P, O_ATOL_Q, O_ATOL_TH, O_ATOL_OM, O_H_MAX, O_H_INIT,
 O_NORM, O_ELO, O_LOCATE_STOPS, O_HOLD_AFTER_REJECT, O_PREDICTIVE) = range(15)
N_OPTS = 15

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_UNDERFLOW = 2

# a leaflet stop inside an accepted step is hit exactly by redoing the step up to it, unless it
# lies in the step's last 1 % or its first 0.1 µs (then the clamp after the step is as good)
STOP_AIM_MAX_FRACTION = 0.99
STOP_AIM_MIN_S = 1e-7

REJECTED = 1e10          # error norm of a step whose W matrix was singular or whose error is not finite
MIN_STEP_S = 1e-12       # a step size below this is an underflow


@njit(cache=True, error_model='numpy')
def _all_finite(y):
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return False
    return True


@njit(cache=True, error_model='numpy')
def atol_vector(opts):
    """Absolute tolerance of every state from the per-block options."""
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
    return atol


@njit(cache=True, error_model='numpy', inline='always')
def error_norm(y, yb, err, atol, rtol, rms):
    """Scaled norm of the local error estimate (max or RMS over the states; > 1 rejects)."""
    en = 0.0
    for i in range(N_STATE):
        sc = atol[i] + rtol * max(abs(y[i]), abs(yb[i]))
        r = abs(err[i]) / sc
        if not math.isfinite(r):
            r = REJECTED
        if rms:
            en += r * r
        elif r > en:
            en = r
    if rms:
        en = math.sqrt(en / N_STATE)
    return en


@njit(cache=True, error_model='numpy', inline='always')
def next_step_size(h, h_try, en, elo, last):
    """Step size after a trial step h_try with error norm en <= 1 (accepted): grow by at most 4;
    after the beat's last (shortened) step keep the larger of the running and the trial step."""
    fac = 4.0 if en < 1e-6 else min(4.0, 0.8 * en ** (-1.0 / elo))
    if not last:
        return h_try * fac
    return max(h, h_try * min(fac, 1.0))


@njit(cache=True, error_model='numpy', inline='always')
def predictive_step_size(h_try, en, h_acc, en_acc, elo):
    """Gustafsson's predictive step after the accepted step h_try (error norm en), the previous
    accepted one being h_acc with norm en_acc (>= 1e-2), as in Hairer & Wanner's RODAS code; the
    caller takes the smaller of it and next_step_size's (it sees the error growing and shrinks
    the step before a rejection would)."""
    fac = 0.8 * (h_try / h_acc) * (en_acc / max(en * en, 1e-300)) ** (1.0 / elo)
    return h_try * min(4.0, max(0.2, fac))


@njit(cache=True, error_model='numpy', inline='always')
def rejected_step_size(h_try, en, elo):
    """Step size to retry with after a rejected trial step (error norm en > 1)."""
    return h_try * max(0.1, 0.8 * en ** (-1.0 / elo))


@njit(cache=True, error_model='numpy', inline='always')
def stop_fraction(y, f0, yb, fb, h, prm):
    """Fraction s of the step [t, t + h] at which the first leaflet that was off its stops at the
    step's start reaches one (cubic Hermite interpolant); 1.0 if none does."""
    s_min = 1.0
    thmin = prm[P_THMIN]
    for k in range(4):
        i = I_THETA + k
        thmax = prm[P_THMAX + k]
        if thmin < y[i] < thmax:
            if yb[i] > thmax:
                level = thmax
            elif yb[i] < thmin:
                level = thmin
            else:
                continue
            s = crossing_fraction(y, f0, yb, fb, h, i, level, (level - y[i]) / (yb[i] - y[i]))
            s_min = min(s_min, s)
    return s_min


@njit(cache=True, error_model='numpy', inline='always')
def write_samples(sample_times, samples, j_sample, y, f0, yb, fb, t, h, last, beat, prm, E, dE, ye, sig):
    """Write the output samples that fall in the step [t, t + h) (all remaining ones if this is
    the beat's last step); returns the index of the next sample to write."""
    n_samples = sample_times.shape[0]
    tb = t + h
    while j_sample < n_samples and (sample_times[j_sample] < tb or last):
        s = (sample_times[j_sample] - t) / h
        s = min(max(s, 0.0), 1.0)
        hermite(y, f0, yb, fb, h, s, ye)
        elastances(t + s * h, beat, prm, E, dE)
        signals(ye, E, prm, sig)
        for c in range(N_SIGNAL):
            samples[j_sample, c] = sig[c]
        j_sample += 1
    return j_sample


@njit(cache=True, error_model='numpy')
def integrate_beat(y, rr, beat, prm, carry, sample_times, samples, row, opts, coef):
    """Advance y in place over one beat [t_start, t_start + rr) and fill the raw metric row.

    beat = the beat's activation context (heart.elastances); carry = last mitral
    closure (found, p_la, p_lv, V_la, V_lv), updated; sample_times must lie in
    [t_start, t_start + rr); samples gets one SIGNAL_NAMES row per sample time.
    Returns (status, time of failure or end time). Every beat starts from the same trial step
    (O_H_INIT), so no step size is carried from one beat to the next.
    """
    t_start = beat[0]
    t_end = t_start + rr
    method = int(opts[O_METHOD])
    rtol = opts[O_RTOL]
    h_max = opts[O_H_MAX]
    atol = atol_vector(opts)
    rms = opts[O_NORM] > 0.5
    elo = opts[O_ELO]
    Kst = np.empty((coef[2].shape[0], N_STATE))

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
    ws = make_workspace(prm)
    pra = np.empty(10)
    prb = np.empty(10)
    sig = np.empty(N_SIGNAL)
    lv_a = np.empty(2)          # (E_lv, dE_lv/dt) at the step's start and end
    lv_b = np.empty(2)
    acc = np.empty(N_ACC)
    begin_beat(acc, y)
    n_steps = 0
    n_rej = 0
    j_sample = 0

    t = t_start
    elastances(t, beat, prm, E, dE)
    rhs_work(y, E, prm, f0, ws.sc, ws.pr)
    chamber_pressures(y, E, prm, pra)
    lv_a[0] = E[1]
    lv_a[1] = dE[1]
    # every beat starts from the same trial step, so a beat's result depends only on its start
    # state (constant-RR runs become exactly periodic, not jittered by the step history)
    h = opts[O_H_FIXED] if method == METHOD_RK4 else opts[O_H_INIT]
    locate = opts[O_LOCATE_STOPS] > 0.5 and prm[P_DYNAMIC] > 0.5 and method != METHOD_RK4
    hold = opts[O_HOLD_AFTER_REJECT] > 0.5
    predictive = opts[O_PREDICTIVE] > 0.5
    h_acc = 0.0           # > 0: the beat's last regular accepted step and its error norm
    en_acc = 0.0
    h_aim = 0.0           # > 0: the step is aimed at a leaflet stop; then h_after follows it
    h_after = 0.0
    rejected = False
    retry = False         # this trial step starts where the last one did (its Jacobian holds)

    while t < t_end:
        # ---- 1. step control: one trial step, accepted or retried -------------------------
        h_try = min(h, h_max)
        last = False
        if h_aim > 0.0:
            h_try = h_aim
        if t + h_try >= t_end - 1e-12 * rr:
            h_try = t_end - t
            last = True
        if method == METHOD_RK4:
            rk4_step(y, t, h_try, beat, prm, f0, yb, E, dE, k2, k3, k4, tmp)
            elastances(t + h_try, beat, prm, E, dE)
            rhs(yb, E, prm, fb)
        else:
            if method == METHOD_ODE23S:
                ok = ode23s_step(y, t, h_try, beat, prm, f0, yb, fb, err, E, dE, ws)
            else:
                ok = rodas_step(y, t, h_try, beat, prm, f0, yb, fb, err, E, dE, ws, coef, Kst, retry)
            en = error_norm(y, yb, err, atol, rtol, rms) if ok else REJECTED
            retry = True
            if en > 1.0:
                n_rej += 1
                h = rejected_step_size(h_try, en, elo)
                h_aim = 0.0
                rejected = True
                if h < MIN_STEP_S:
                    return STATUS_STEP_UNDERFLOW, t
                continue
            if h_aim > 0.0:          # the step that ends on the stop: go on as planned before it
                h_aim = 0.0
                h = h_after
            else:
                h_new = next_step_size(h, h_try, en, elo, last)
                if predictive and not last:
                    if h_acc > 0.0:
                        h_new = min(h_new, predictive_step_size(h_try, en, h_acc, en_acc, elo))
                    h_acc = h_try
                    en_acc = max(1e-2, en)
                if hold and rejected:
                    h_new = min(h_new, h_try)
                if locate:
                    s_stop = stop_fraction(y, f0, yb, fb, h_try, prm)
                    if s_stop < STOP_AIM_MAX_FRACTION and s_stop * h_try > STOP_AIM_MIN_S:
                        # a leaflet hits its stop inside the step: redo the step up to just past
                        # it (so the clamp applies there), then go on with the step size planned
                        n_rej += 1
                        h_aim = s_stop * h_try * (1.0 + 1e-6) + 1e-9
                        h_after = h_new
                        continue
                h = h_new
            rejected = False
            retry = False
        if not _all_finite(yb):
            return STATUS_NONFINITE, t + h_try
        n_steps += 1
        tb = t + h_try
        elastances(tb, beat, prm, E, dE)
        lv_b[0] = E[1]
        lv_b[1] = dE[1]
        chamber_pressures(yb, E, prm, prb)
        # ---- 2. valve events, 3. samples, 4. beat integrals -------------------------------
        valve_events(acc, carry, y, f0, yb, fb, t, h_try, pra, prb, beat, prm, E, dE, ye)
        j_sample = write_samples(sample_times, samples, j_sample, y, f0, yb, fb, t, h_try, last,
                                 beat, prm, E, dE, ye, sig)
        accumulate_step(acc, y, f0, yb, fb, t, h_try, n_steps == 1, pra, prb, lv_a, lv_b, beat,
                        prm, E, dE)
        # ---- 5. accept: leaflet stops, then move on ----------------------------------------
        if clamp_leaflets(yb, prm):
            elastances(tb, beat, prm, E, dE)
            rhs_work(yb, E, prm, fb, ws.sc, ws.pr)
        for i in range(N_STATE):
            y[i] = yb[i]
            f0[i] = fb[i]
        for i in range(10):
            pra[i] = prb[i]
        lv_a[0] = lv_b[0]
        lv_a[1] = lv_b[1]
        t = tb
        if last:
            t = t_end
            break

    write_metric_row(row, acc, carry, y, pra, t_start, rr, n_steps, n_rej)
    return STATUS_OK, t


@njit(cache=True, error_model='numpy')
def run_beats_kernel(y, t0, rr, rr_timing, prm, timing, atria_active, pw_prev, carry, sample_times,
                     samples, metrics, opts, coef):
    """Integrate len(rr) consecutive beats from (y, t0); y, pw_prev and carry are updated.

    rr_timing[n] = the RR that sets beat n's activation durations (rr itself, or a running mean);
    timing = heart.py's timing vector (heart.activation_durations); pw_prev = (onset, width) of
    the previous beat's P-wave.
    Samples are only written for the first beat (pass an empty sample_times for none). On
    failure y is restored to the start of the failed beat. Returns (status, beats completed,
    time of failure or end time).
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
        T_vcp, T_vrp, pw_lead, pw_width = activation_durations(rr_timing[n], timing)
        pw[0] = pw_prev[0]
        pw[1] = pw_prev[1]
        pw[2] = t + r - pw_lead
        pw[3] = pw_width
        beat = (t, T_vcp, T_vrp, atria_active, pw[0], pw[1], pw[2], pw[3])
        if n == 0:
            status, tf = integrate_beat(y, r, beat, prm, carry, sample_times, samples,
                                        metrics[n], opts, coef)
        else:
            status, tf = integrate_beat(y, r, beat, prm, carry, no_times, no_samples,
                                        metrics[n], opts, coef)
        if status != STATUS_OK:
            for i in range(N_STATE):
                y[i] = y_save[i]
            for i in range(N_CARRY):
                carry[i] = carry_save[i]
            return status, n, tf
        if atria_active:
            pw_prev[0] = pw[2]
            pw_prev[1] = pw[3]
        else:
            pw_prev[0] = -1e9
            pw_prev[1] = 0.0
        t = t + r
    return STATUS_OK, rr.shape[0], t
