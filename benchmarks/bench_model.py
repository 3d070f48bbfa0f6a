#!/usr/bin/env python3
"""Speed and accuracy of the compiled model core (issue 3).

Prints
  (a) the real-time factor of one patient at 70 bpm (sinus rhythm, constant RR) over BEATS beats
      with the default integrator (numba-compiled Rosenbrock RODAS3, adaptive steps, leaflet stops
      located, predictive step control, numba's reference counts plain: model/refcounts.py; all
      as shipped) and issue 15's first integrator (no predictive step control, its tolerances)
      and, measured in turn in the same run in a child process with numba's atomic reference counts
      (AF_HEMO_ATOMIC_REFCOUNTS=1), the default integrator
      and the one before issue 15 (RODAS4, stops only clamped after the step), with steps per
      beat and CPU time per step,
  (b) the same work done by scipy.integrate.solve_ivp (LSODA, rtol 1e-6) on the same right-hand
      side written in plain Python (fewer beats, scaled per simulated second), and the ratio,
  (c) the largest relative deviation of any per-beat metric of each path from a much
      smaller-step reference (fixed-step RK4, dt = 1e-5 s) over 10 beats (goal <= 2.5e-3),
and ends with one line (default integrator): realtime_factor=<x> speedup_vs_scipy=<y> max_rel_error=<z>

Timings are medians of REPEATS runs, measured as CPU time of the process that runs them (what
one core delivers; robust when the machine is shared; the load average is printed).
Usage: benchmarks/bench_model.py [--beats N] [--scipy-beats M] [--repeats R]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from af_hemo_ros.model import METRIC_NAMES, Simulator, default_parameters
from af_hemo_ros.model.circulation import N_SIGNAL, N_STATE, pack_parameters, rhs
from af_hemo_ros.model.metrics import ROW_COLUMN
from af_hemo_ros.model.simulator import integrator_before_issue_15, integrator_issue_15_first
from af_hemo_ros.model.heart import atrial_timing, ventricular_timing

RR_70 = 60.0 / 70.0
DEFAULT = 'default integrator (rodas3, stops located, rtol 1e-3, plain refcounts)'
DEFAULT_ATOMIC = 'default integrator, atomic refcounts (AF_HEMO_ATOMIC_REFCOUNTS=1)'
FIRST = 'issue 15 first (rodas3, no predictive step control, its tolerances, rtol 1e-3, plain refcounts)'
BEFORE = 'before issue 15 (rodas4, stops clamped, rtol 1e-3, atomic refcounts)'
PATHS = {DEFAULT: {}, DEFAULT_ATOMIC: {}, FIRST: integrator_issue_15_first(1e-3),
         BEFORE: integrator_before_issue_15(1e-3)}
ATOMIC_PATHS = (DEFAULT_ATOMIC, BEFORE)       # timed in a child process (AF_HEMO_ATOMIC_REFCOUNTS=1)


def time_paths(p, y_ss, beats, names) -> dict:
    """{name: (CPU s, accepted steps per beat, redone steps per beat)} of `beats` beats at 70 bpm."""
    out = {}
    for name in names:
        sim = Simulator(p, atria_active=True, initial_state=y_ss, **PATHS[name])
        c0 = time.process_time()
        rows = sim._run(np.full(beats, RR_70), np.empty(0), np.empty((0, N_SIGNAL)))
        out[name] = (time.process_time() - c0, float(rows[:, ROW_COLUMN['n_steps']].mean()),
                     float(rows[:, ROW_COLUMN['n_rejected']].mean()))
    return out


def child_timing(beats: int) -> dict:
    """time_paths of ATOMIC_PATHS in a fresh process with numba's atomic reference counts."""
    env = dict(os.environ, AF_HEMO_ATOMIC_REFCOUNTS='1')
    out = subprocess.run([sys.executable, __file__, '--child-timing', str(beats)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return {k: tuple(v) for k, v in json.loads(out.splitlines()[-1]).items()}


def _child_main(beats: int) -> int:
    from af_hemo_ros.model.refcounts import plain_refcounts
    assert not plain_refcounts()
    p = default_parameters()
    start = Simulator(p, atria_active=True)
    start.reset_to_steady_state(RR_70)
    Simulator(p).run_beats([RR_70] * 2)
    print(json.dumps(time_paths(p, start.state, beats, ATOMIC_PATHS)))
    return 0


# ------------------------------------------------------------------ plain-Python right-hand side
def python_rhs(t, y, p, t_start, rr, pw_prev):
    """The 22-state K&S right-hand side in plain Python (same equations as circulation.rhs)."""
    T_vcp, T_vrp = ventricular_timing(rr, p.T_vcp_1s, p.T_vrp_1s, p.timing_exponent)
    tb = t - t_start
    if tb < T_vcp:
        ev = 0.5 * (1 - math.cos(math.pi * tb / T_vcp))
    elif tb < T_vcp + T_vrp:
        ev = 0.5 * (1 + math.cos(math.pi * (tb - T_vcp) / T_vrp))
    else:
        ev = 0.0
    onset, width = atrial_timing(rr, p.T_pwb_1s, p.T_pww_1s, p.atrial_timing_exponent)
    ea = 0.0
    for on, w in ((t_start + onset, width), pw_prev):
        if w > 0 and on <= t < on + w:
            ea += 0.5 * (1 - math.cos(2 * math.pi * (t - on) / w))
    E = (p.E_la_min + (p.E_la_max - p.E_la_min) * ea, p.E_lv_min + (p.E_lv_max - p.E_lv_min) * ev,
         p.E_ra_min + (p.E_ra_max - p.E_ra_min) * ea, p.E_rv_min + (p.E_rv_max - p.E_rv_min) * ev)
    V0 = (p.V0_la, p.V0_lv, p.V0_ra, p.V0_rv)
    p_la, p_lv, p_ra, p_rv = (p.p0 + E[i] * (y[i] - V0[i]) for i in range(4))
    p_sas, p_sat, p_svn, p_pas, p_pat, p_pvn = y[4:10]
    Q_sas, Q_sat, Q_pas, Q_pat = y[10:14]
    ar_den = (1 - math.cos(math.radians(p.theta_max_healthy_deg))) ** 2
    th_min = math.radians(p.theta_min_deg)
    dy = [0.0] * N_STATE
    q = []
    valves = (('mi', p_la - p_lv, p.CQ_mi, p.K_v_mi, p.theta_max_mi_deg),
              ('ao', p_lv - p_sas, p.CQ_ao, p.K_v_ao, p.theta_max_ao_deg),
              ('ti', p_ra - p_rv, p.CQ_ti, p.K_v_ti, p.theta_max_ti_deg),
              ('po', p_rv - p_pas, p.CQ_po, p.K_v_po, p.theta_max_po_deg))
    for k, (_name, dp, CQ, K_v, th_max_deg) in enumerate(valves):
        th, om = y[14 + k], y[18 + k]
        ar = (1 - math.cos(th)) ** 2 / ar_den
        flow = math.copysign(CQ * ar * math.sqrt(abs(dp)), dp)
        K_p, K_f = (p.K_p_mi, p.K_f_mi) if k == 0 else (p.K_p, p.K_f)   # the mitral's own
        F = (K_p * dp * math.cos(th) - K_f * om + p.K_b * flow * math.cos(th)
             - (K_v * flow * math.sin(2 * th) if flow > 0 else 0.0))
        gate = (F > 0 and th < math.radians(th_max_deg)) or (F < 0 and th > th_min)
        dy[14 + k] = om
        dy[18 + k] = F if gate else 0.0
        q.append(flow)
    Q_mi, Q_ao, Q_ti, Q_po = q
    Q_svn = (p_svn - p_ra) / p.R_svn
    Q_pvn = (p_pvn - p_la) / p.R_pvn
    dy[0] = Q_pvn - Q_mi
    dy[1] = Q_mi - Q_ao
    dy[2] = Q_svn - Q_ti
    dy[3] = Q_ti - Q_po
    dy[4] = (Q_ao - Q_sas) / p.C_sas
    dy[5] = (Q_sas - Q_sat) / p.C_sat
    dy[6] = (Q_sat - Q_svn) / p.C_svn
    dy[7] = (Q_po - Q_pas) / p.C_pas
    dy[8] = (Q_pas - Q_pat) / p.C_pat
    dy[9] = (Q_pat - Q_pvn) / p.C_pvn
    dy[10] = (p_sas - p_sat - p.R_sas * Q_sas) / p.L_sas
    dy[11] = (p_sat - p_svn - (p.R_sat + p.R_sar + p.R_scp) * Q_sat) / p.L_sat
    dy[12] = (p_pas - p_pat - p.R_pas * Q_pas) / p.L_pas
    dy[13] = (p_pat - p_pvn - (p.R_pat + p.R_par + p.R_pcp) * Q_pat) / p.L_pat
    return dy


def scipy_beats(p, y0, n_beats, rr):
    """Integrate n_beats with solve_ivp(LSODA, rtol 1e-6), stopping at every leaflet stop
    (theta reaching theta_min/theta_max) to reset omega, as the compiled core does."""
    y = np.array(y0, dtype=float)
    th_min = math.radians(p.theta_min_deg)
    th_max = [math.radians(getattr(p, f'theta_max_{v}_deg')) for v in ('mi', 'ao', 'ti', 'po')]
    pw_prev = (-1e9, 0.0)
    t = 0.0
    n_rhs = 0

    def make_events():
        evs = []
        for k in range(4):
            for limit in (th_min, th_max[k]):
                def ev(_t, yy, *_args, k=k, limit=limit):
                    return yy[14 + k] - limit
                ev.terminal = True
                evs.append(ev)
        return evs

    events = make_events()
    for _ in range(n_beats):
        t_end = t + rr
        tc = t
        while tc < t_end - 1e-12:
            active = []
            for k in range(4):   # only watch stops the leaflet is away from
                for j, limit in enumerate((th_min, th_max[k])):
                    if abs(y[14 + k] - limit) > 1e-9:
                        active.append(events[2 * k + j])
            sol = solve_ivp(python_rhs, (tc, t_end), y, method='LSODA', rtol=1e-6, atol=1e-6,
                            args=(p, t, rr, pw_prev), events=active)
            n_rhs += sol.nfev
            y = sol.y[:, -1].copy()
            tc = sol.t[-1]
            for k in range(4):
                if y[14 + k] <= th_min + 1e-9:
                    y[14 + k], y[18 + k] = th_min, 0.0
                elif y[14 + k] >= th_max[k] - 1e-9:
                    y[14 + k], y[18 + k] = th_max[k], 0.0
        onset, width = atrial_timing(rr, p.T_pwb_1s, p.T_pww_1s, p.atrial_timing_exponent)
        pw_prev = (t + onset, width)
        t = t_end
    return y, n_rhs


def check_same_rhs(p, y):
    """The plain-Python RHS equals the compiled one (at a point in diastole, no atrial wave)."""
    rr = RR_70
    t = 0.6
    f_py = np.array(python_rhs(t, y, p, 0.0, rr, (-1e9, 0.0)))
    T_vcp, T_vrp = ventricular_timing(rr, p.T_vcp_1s, p.T_vrp_1s, p.timing_exponent)
    from af_hemo_ros.model.heart import ventricular_activation
    ev = ventricular_activation(t, T_vcp, T_vrp)[0]
    E = np.array([p.E_la_min, p.E_lv_min + (p.E_lv_max - p.E_lv_min) * ev, p.E_ra_min,
                  p.E_rv_min + (p.E_rv_max - p.E_rv_min) * ev])
    f_nb = np.empty(N_STATE)
    rhs(y, E, pack_parameters(p), f_nb)
    return float(np.max(np.abs(f_py - f_nb) / (1 + np.abs(f_nb))))


# ------------------------------------------------------------------ main
def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == '--child-timing':
        return _child_main(int(sys.argv[2]))
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--beats', type=int, default=300)
    ap.add_argument('--scipy-beats', type=int, default=3)
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()
    if args.beats < 200 or args.scipy_beats < 1 or args.repeats < 1:
        ap.error('--beats must be >= 200, --scipy-beats and --repeats >= 1')

    p = default_parameters()
    start = Simulator(p, atria_active=True)
    start.reset_to_steady_state(RR_70)
    y_ss = start.state

    # (a) compiled fast path: the default integrator here (plain reference counts, model/refcounts.py)
    # and, in a child process with numba's atomic reference counts, the default integrator and the
    # one before issue 15 (as it ran then), one repeat each in turn
    Simulator(p).run_beats([RR_70] * 2)          # load the compiled kernel from cache
    from af_hemo_ros.model.refcounts import plain_refcounts
    if not plain_refcounts():
        ap.error('the default rows need plain reference counts: unset AF_HEMO_ATOMIC_REFCOUNTS')
    cpu = {name: [] for name in PATHS}
    steps = {}
    for _ in range(args.repeats):
        for name, (t_cpu, n_acc, n_rej) in (list(time_paths(p, y_ss, args.beats, [DEFAULT, FIRST]).items())
                                            + list(child_timing(args.beats).items())):
            cpu[name].append(t_cpu)
            steps[name] = (n_acc, n_rej)
    sim_seconds = args.beats * RR_70
    for name in PATHS:
        t_cpu = statistics.median(cpu[name])
        n_acc, n_rej = steps[name]
        print(f'(a) {name}: {args.beats} beats = {sim_seconds:.1f} s simulated in {t_cpu * 1e3:.1f} ms CPU '
              f'(median of {args.repeats}) -> {sim_seconds / t_cpu:.0f}x real time on one core; per beat '
              f'{n_acc:.0f} accepted + {n_rej:.0f} redone steps, {t_cpu / args.beats / (n_acc + n_rej) * 1e6:.2f} '
              'us per step')
    t_fast = statistics.median(cpu[DEFAULT])
    rt_factor = sim_seconds / t_fast
    print(f'    CPU per beat, issue 15 first / default: {statistics.median(cpu[FIRST]) / t_fast:.2f}; '
          f'before issue 15 / default: {statistics.median(cpu[BEFORE]) / t_fast:.2f} '
          f'(load average {os.getloadavg()[0]:.1f}; measured in turn in this run)')

    # (b) scipy LSODA on the plain-Python RHS
    diff = check_same_rhs(p, y_ss)
    print(f'    plain-Python RHS vs compiled RHS: max relative difference {diff:.1e}')
    c0 = time.process_time()
    _, n_rhs = scipy_beats(p, y_ss, args.scipy_beats, RR_70)
    t_scipy = time.process_time() - c0
    scipy_rt = args.scipy_beats * RR_70 / t_scipy
    speedup = rt_factor / scipy_rt
    print(f'(b) scipy solve_ivp LSODA rtol 1e-6, plain-Python RHS: {args.scipy_beats} beats in '
          f'{t_scipy:.2f} s CPU ({n_rhs} RHS calls) -> {scipy_rt:.2f}x real time; compiled core is '
          f'{speedup:.0f}x faster')

    # (c) accuracy against a much smaller step
    n_cmp = 10
    ref = Simulator(p, atria_active=True, initial_state=y_ss, method='rk4', dt_s=1e-5).run_beats(
        [RR_70] * n_cmp)
    names = [n for n in METRIC_NAMES if n not in ('beat_index', 't_start_s', 'rr_s', 'heart_rate_bpm')]
    for name, kw in PATHS.items():
        if name == DEFAULT_ATOMIC:
            continue          # the same numbers as DEFAULT (bit-identical)
        fast = Simulator(p, atria_active=True, initial_state=y_ss, **kw).run_beats([RR_70] * n_cmp)
        rel = {n: float(np.max(np.abs(fast[n] / ref[n] - 1.0))) for n in names}
        worst = max(rel, key=rel.get)
        if name == DEFAULT:
            worst_default = rel[worst]
        print(f'(c) {name}: per-beat metrics vs RK4 dt = 1e-5 s over {n_cmp} beats: max relative error '
              f'{rel[worst]:.2e} ({worst}); ' + ', '.join(f'{n} {rel[n]:.1e}' for n in
                                                           ('sv', 'p_lved', 'p_sas_syst', 'tti_min', 'sw_min')))
    print(f'realtime_factor={rt_factor:.0f} speedup_vs_scipy={speedup:.0f} max_rel_error={worst_default:.2e}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
