"""`af-hemo calibrate`: fit the genuinely unknown resting parameters on Table 2, 1 MET only.

The free parameters and their bounds are listed in FREE_PARAMETERS (argued in docs/model.md).
Everything else is K&S or A2017. The objective is the vector of relative differences
ours/paper - 1 of the 16 Table 2 variables of the sinus-rhythm 1-MET column (70 bpm), solved
with scipy.optimize.least_squares (trust-region reflective, bounded). The 4/6/8-MET columns are
never used here: they are the test (`af-hemo validate`).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from .metrics import RESULT_KEYS
from .parameters import DEFAULT_PARAMETER_FILE, Parameters, save_parameters
from .validation import paper_value, simulate_sr

# name -> (start, lower bound, upper bound)
FREE_PARAMETERS = {
    'stressed_volume_ml': (1000.0, 600.0, 1600.0),   # circulating volume: S2014 initial state unknown
    'E_lv_min': (0.06, 0.02, 0.12),                  # Table 2 ED pairs imply E_lv(ED) < K&S 0.1
    'R_par': (0.05, 0.001, 0.2),                     # pulmonary arteriole R: sets P_pas - P_pvn
    'T_pwb_1s': (0.90, 0.80, 0.95),                  # P-wave onset: atrial-ventricular coupling
}
CALIBRATION_MET = 1


def starting_point() -> Parameters:
    """K&S + A2017 1-MET set (parameters.Parameters defaults) before calibration."""
    return Parameters()


def residuals(values, names, base: Parameters, keys=RESULT_KEYS) -> np.ndarray:
    p = base.replace(**dict(zip(names, map(float, values))))
    summary, _ = simulate_sr(p, CALIBRATION_MET)
    return np.array([summary[k]['mean'] / paper_value(k, CALIBRATION_MET) - 1.0 for k in keys])


def calibrate(base: Parameters | None = None, free: dict | None = None, verbose: bool = True):
    """Least-squares fit of `free` {name: (start, lo, hi)}; returns (Parameters, report dict)."""
    base = starting_point() if base is None else base
    free = FREE_PARAMETERS if free is None else free
    names = list(free)
    x0 = np.array([free[n][0] for n in names])
    lo = np.array([free[n][1] for n in names])
    hi = np.array([free[n][2] for n in names])
    t0 = time.perf_counter()
    sol = least_squares(residuals, x0, bounds=(lo, hi), args=(names, base), x_scale=np.abs(x0),
                        diff_step=1e-3, xtol=1e-8, ftol=1e-10, verbose=0)
    fitted = base.replace(**dict(zip(names, map(float, sol.x))))
    res = residuals(sol.x, names, base)
    report = {
        'free': {n: float(v) for n, v in zip(names, sol.x)},
        'residual_percent': {k: 100.0 * float(r) for k, r in zip(RESULT_KEYS, res)},
        'rms_percent': 100.0 * float(np.sqrt(np.mean(res ** 2))),
        'evaluations': int(sol.nfev),
        'seconds': time.perf_counter() - t0,
        'status': sol.message,
    }
    if verbose:
        print(format_report(report))
    return fitted, report


def format_report(report: dict) -> str:
    lines = ['Calibration on Table 2, sinus rhythm, 1 MET (70 bpm)', '', 'fitted parameters:']
    for n, v in report['free'].items():
        lines.append(f'  {n:<22} {v:.6g}')
    lines.append('')
    lines.append('1-MET differences (ours/paper - 1):')
    for k, r in report['residual_percent'].items():
        lines.append(f'  {k:<11} {r:+6.2f} %')
    lines.append(f'rms {report["rms_percent"]:.2f} %, {report["evaluations"]} model evaluations, '
                 f'{report["seconds"]:.1f} s ({report["status"]})')
    return '\n'.join(lines)


def add_arguments(parser) -> None:
    parser.add_argument('--out', metavar='YAML', help='write the calibrated parameter set here')
    parser.add_argument('--install', action='store_true',
                        help=f'overwrite the shipped default (af_hemo_ros/model/data/{DEFAULT_PARAMETER_FILE})')


def run(args) -> int:
    if args.out and not Path(args.out).parent.exists():
        raise FileNotFoundError(f'directory does not exist: {Path(args.out).parent}')
    fitted, report = calibrate()
    header = ('Calibrated resting (1 MET) parameter set: K&S values, A2017 Table 1 (1 MET), and\n'
              'the parameters fitted by `af-hemo calibrate` on Table 2, SR 1 MET: '
              + ', '.join(f'{n}={v:.6g}' for n, v in report['free'].items()))
    targets = []
    if args.out:
        targets.append(Path(args.out))
    if args.install:
        targets.append(Path(__file__).resolve().parent / 'data' / DEFAULT_PARAMETER_FILE)
    for path in targets:
        save_parameters(fitted, path, header=header)
        print(f'wrote {path}')
    return 0
