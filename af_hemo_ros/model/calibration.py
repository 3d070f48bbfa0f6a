"""`af-hemo calibrate`: fit the unknown resting parameters on all of Table 2 (sinus rhythm).

Policy (model.md §12, docs/model.md "Calibration on all of Table 2"): the four SR columns of
Table 2 (64 entries) are calibration data; the AF results are the test and never enter here.
The structural variants are declared in ``data/calibration_variants.yaml`` (written before any
fit on the exercise columns). For a variant, the objective is the vector of relative differences
ours/paper - 1 of the 16 variables in each fitted column and, when the 1- and 8-MET columns are
both fitted, the paper's rest -> 8 METs trends of systolic and diastolic P_sas and CO (+43 / +19 /
+160 %, ratios of Table 2's own entries), each residual in units of its goal's tolerance (±5 % for
an entry, ±5 percentage points for a trend); solved with scipy.optimize.least_squares
(trust-region reflective, bounded).

* ``af-hemo calibrate`` fits the chosen variant (``config/resting_calibrated.yaml``'s
  provenance, or ``--variant``) on all four columns from the declared starting point and writes
  the set with ``--out`` / ``--install``.
* ``af-hemo calibrate --variants`` fits every variant on all four columns (in-sample) and by
  leave-one-MET-column-out cross-validation (fit on three columns, predict the fourth), prints
  the table and writes it (``config/calibration_variants_fitted.yaml``, read by
  ``af-hemo study --variants``). ``--only I,J`` refits just those and takes the other rows from
  that file.

Speed: each column starts from a steady state of the same column computed once per fit
(warm start, volume adjusted to the candidate set), so one evaluation costs ~15 beats per column.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares

from .circulation import I_PSVN, compliances
from .exercise import exercise_heart_rate, parameters_at_met
from .metrics import RESULT_KEYS, summarize
from .parameters import (DEFAULT_PARAMETER_FILE, Parameters, default_parameter_path, load_parameter_file,
                         save_parameters)
from .simulator import Simulator, run_to_steady_state
from .validation import (ENTRY_TOLERANCE_PERCENT, PAPER_TREND_PERCENT, RESTING_HR_BPM, SR_LEVELS, TREND_TOLERANCE_PP,
                         paper_value, trend_percent)

CALIBRATION_RTOL = 1e-4
"""Integrator tolerance of the fits: 10x the accuracy of the real-time default; the adaptive-step
jitter of a steady-state beat (~1e-5 relative) stays far below the finite-difference steps."""
CALIBRATION_TOL = 5e-5
"""Steady-state test of an evaluation (relative change of window means)."""
MEASURE_BEATS = 2
"""Beats summarised per column once in steady state (constant RR: all beats alike)."""
STEADY_MAX_BEATS = 300
UNSETTLED_MEASURE_BEATS = 10
"""A trial point whose beats do not settle within STEADY_MAX_BEATS is summarised over 10 beats."""
FD_STEP = 1e-2
"""Relative finite-difference step of the Jacobian: 1e-2 keeps the residual changes (~1e-3) far
above the steady-state resolution of an evaluation (~1e-4); 1e-3 let fits stall early."""
FITTED_VARIANTS_FILE = 'calibration_variants_fitted.yaml'
TREND_COLUMNS = (1, 8)
"""The paper's trend check compares rest (1 MET) with vigorous exercise (8 METs)."""
CV_SELECTION_SLACK = 1.10
"""A variant with fewer free parameters is preferred within 10 % of the best CV error."""
STUDY_VARIANTS_FACTOR = 1.5
"""`af-hemo study --variants` runs every variant within 1.5x of the best CV error."""


@dataclass(frozen=True)
class Variant:
    name: str
    description: str
    fixed: dict
    free: dict                 # name -> (start, lo, hi)
    tie: dict = field(default_factory=dict)    # name -> free name it equals
    twin_of: str | None = None

    @property
    def n_free(self) -> int:
        return len(self.free)

    def parameters(self, base: Parameters, values=None) -> Parameters:
        """base + fixed + free values (default: the starting point) + ties."""
        vals = dict(zip(self.free, values)) if values is not None else {n: v[0] for n, v in self.free.items()}
        changes = dict(self.fixed)
        changes.update({n: float(v) for n, v in vals.items()})
        for name, source in self.tie.items():
            changes[name] = changes[source]
        return base.replace(**changes)


@lru_cache(maxsize=1)
def _variant_data() -> dict:
    ref = resources.files('af_hemo_ros.model') / 'data' / 'calibration_variants.yaml'
    return yaml.safe_load(ref.read_text())


def variants() -> dict[str, Variant]:
    """The declared variants, the running-mean twins ('A-mean', ...) included."""
    data = _variant_data()
    common = {n: tuple(map(float, v)) for n, v in data['common_free'].items()}
    out = {}
    for name, v in data['variants'].items():
        free = dict(common)
        free.update({n: tuple(map(float, b)) for n, b in (v.get('free') or {}).items()})
        out[name] = Variant(name, v['description'], dict(v.get('fixed') or {}), free, dict(v.get('tie') or {}))
        twin = data['running_mean_twins']
        out[f'{name}-mean'] = Variant(f'{name}-mean', v['description'] + '; durations from the running-mean RR',
                                      {**out[name].fixed, **twin['fixed']}, free, out[name].tie, twin_of=name)
    return out


def starting_point() -> Parameters:
    """K&S + A2017 1-MET set (parameters.Parameters defaults) before calibration."""
    return Parameters()


# ----------------------------------------------------------------------------- objective
def _with_volume(state: np.ndarray, p: Parameters) -> np.ndarray:
    """`state` with the systemic veins holding the difference to p's circulating volume."""
    y = state.copy()
    y[I_PSVN] += (p.stressed_volume_ml - float(compliances(p) @ y)) / p.C_svn
    return y


class Table2Objective:
    """Relative Table 2 residuals of a variant over some MET columns (vectorised over columns).

    The first evaluation computes each column's steady state from the K&S initial state (as
    `af-hemo validate` does); later ones start from those states, so the objective is a pure
    function of the parameters for one objective instance."""

    def __init__(self, variant: Variant, columns=SR_LEVELS, base: Parameters | None = None):
        self.variant = variant
        self.columns = tuple(int(c) for c in columns)
        self.base = starting_point() if base is None else base
        self._ref: dict[int, np.ndarray] = {}
        self.evaluations = 0

    def summaries(self, values) -> dict[int, dict]:
        p_rest = self.variant.parameters(self.base, values)
        out = {}
        for met in self.columns:
            p = parameters_at_met(p_rest, met)
            rr = 60.0 / exercise_heart_rate(RESTING_HR_BPM, met)
            if met in self._ref:
                sim = Simulator(p, atria_active=True, rtol=CALIBRATION_RTOL, initial_state=_with_volume(self._ref[met], p))
            else:
                sim = Simulator(p, atria_active=True, rtol=CALIBRATION_RTOL)
            measure = MEASURE_BEATS
            try:
                run_to_steady_state(sim, rr, tol=CALIBRATION_TOL, max_beats=STEADY_MAX_BEATS)
            except RuntimeError:
                # no settled beat (e.g. alternans at an extreme trial point): the mean of more beats
                measure = UNSETTLED_MEASURE_BEATS
            if met not in self._ref:
                self._ref[met] = sim.state
            out[met] = summarize(sim.run_beats([rr] * measure))
        self.evaluations += 1
        return out

    def __call__(self, values) -> np.ndarray:
        s = self.summaries(values)
        entries = [s[m][k]['mean'] / paper_value(k, m) - 1.0 for m in self.columns for k in RESULT_KEYS]
        # a trend residual of one tolerance (5 pp) weighs as much as an entry off by one (5 %)
        weight = ENTRY_TOLERANCE_PERCENT / 100.0 / TREND_TOLERANCE_PP
        trends = [weight * (t - PAPER_TREND_PERCENT[k]) for k, t in trends_percent(s).items()]
        return np.array(entries + trends)


def trends_percent(summaries: dict[int, dict]) -> dict[str, float]:
    """The rest -> 8 METs change [%] of the paper's trend variables; {} without both columns."""
    if TREND_COLUMNS[0] not in summaries or TREND_COLUMNS[1] not in summaries:
        return {}
    rest, peak = (summaries[m] for m in TREND_COLUMNS)
    return {k: trend_percent(rest[k]['mean'], peak[k]['mean']) for k in PAPER_TREND_PERCENT}


def errors_percent(summaries: dict[int, dict]) -> dict[str, dict[str, float]]:
    return {str(m): {k: 100.0 * (s[k]['mean'] / paper_value(k, m) - 1.0) for k in RESULT_KEYS}
            for m, s in summaries.items()}


def error_stats(errors: dict[str, dict[str, float]]) -> dict:
    flat = np.array([e for col in errors.values() for e in col.values()])
    return {'rms_percent': float(np.sqrt(np.mean(flat ** 2))), 'max_abs_percent': float(np.max(np.abs(flat))),
            'within_5': int(np.sum(np.abs(flat) <= 5.0)), 'within_10': int(np.sum(np.abs(flat) <= 10.0)),
            'entries': int(flat.size)}


def fit(variant: Variant, columns=SR_LEVELS, x0=None, base: Parameters | None = None) -> dict:
    """Least-squares fit of `variant` on `columns`; {'values', 'errors' (fitted columns), ...}."""
    obj = Table2Objective(variant, columns, base)
    names = list(variant.free)
    start = np.array([variant.free[n][0] for n in names]) if x0 is None else np.asarray(x0, dtype=float)
    lo = np.array([variant.free[n][1] for n in names])
    hi = np.array([variant.free[n][2] for n in names])
    start = np.clip(start, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    scale = np.maximum(np.abs(start), 0.05 * (hi - lo))
    t0 = time.perf_counter()
    sol = least_squares(obj, start, bounds=(lo, hi), x_scale=scale, diff_step=FD_STEP,
                        xtol=1e-6, ftol=1e-8, max_nfev=200)
    summaries = obj.summaries(sol.x)
    return {'variant': variant.name, 'columns': list(obj.columns),
            'values': {n: float(v) for n, v in zip(names, sol.x)},
            'errors': errors_percent(summaries), 'trends': trends_percent(summaries), 'evaluations': obj.evaluations,
            'seconds': time.perf_counter() - t0, 'status': str(sol.message)}


def predict(variant: Variant, values: dict, columns, base: Parameters | None = None) -> dict:
    """Table 2 errors [%] of `variant` with fitted `values` on `columns` (not fitted on them)."""
    obj = Table2Objective(variant, columns, base)
    return errors_percent(obj.summaries([values[n] for n in variant.free]))


def cross_validate(variant: Variant, progress=None) -> dict:
    """In-sample fit on all four columns and leave-one-MET-column-out predictions."""
    full = fit(variant)
    if progress:
        progress(f'{variant.name}: in-sample fit done ({full["evaluations"]} evaluations, {full["seconds"]:.0f} s)')
    held_out, folds = {}, {}
    x_full = [full['values'][n] for n in variant.free]
    for m in SR_LEVELS:
        train = [c for c in SR_LEVELS if c != m]
        # started at the in-sample optimum only to save time: each fold is solved to convergence
        # (xtol 1e-6) on its three columns, so its optimum does not depend on the start
        f = fit(variant, train, x0=x_full)
        held_out[str(m)] = predict(variant, f['values'], [m])[str(m)]
        folds[str(m)] = {'values': f['values'], 'evaluations': f['evaluations']}
        if progress:
            progress(f'{variant.name}: fold without {m} MET done ({f["evaluations"]} evaluations)')
    return {'variant': variant.name, 'description': variant.description, 'n_free': variant.n_free,
            'values': full['values'], 'in_sample': error_stats(full['errors']), 'in_sample_errors': full['errors'],
            'in_sample_trends': full['trends'],
            'cv': error_stats(held_out), 'cv_errors': held_out, 'folds': folds}


def _cv_worker(name: str) -> dict:
    return cross_validate(variants()[name], progress=lambda s: print('  ' + s, flush=True))


def cross_validate_all(names=None, jobs: int = 2) -> dict[str, dict]:
    """CV of every declared variant (twins share their variant's fit: constant RR)."""
    allv = variants()
    names = [n for n in (names or allv) if allv[n].twin_of is None]
    t0 = time.perf_counter()
    results = {}
    if jobs > 1:
        with mp.get_context('spawn').Pool(jobs) as pool:
            for res in pool.imap_unordered(_cv_worker, names):
                results[res['variant']] = res
                print(f'[{len(results)}/{len(names)}] variant {res["variant"]}: CV rms {res["cv"]["rms_percent"]:.2f} % '
                      f'({time.perf_counter() - t0:.0f} s)', flush=True)
    else:
        for n in names:
            results[n] = cross_validate(allv[n], progress=lambda s: print('  ' + s, flush=True))
    for n, v in allv.items():
        if v.twin_of in results:
            twin = dict(results[v.twin_of])
            twin.update(variant=n, description=v.description, twin_of=v.twin_of)
            results[n] = twin
    return {n: results[n] for n in allv if n in results}


def merge_results(earlier: dict[str, dict], fresh: dict[str, dict]) -> dict[str, dict]:
    """The fitted-variants file's entries with `fresh` results replacing theirs, in declaration
    order (a variant no longer declared is dropped)."""
    out = {}
    for n, v in variants().items():
        if n in fresh:
            out[n] = fresh[n]
        elif n in earlier:
            out[n] = dict(earlier[n], variant=n)
    return out


def choose(results: dict[str, dict]) -> str:
    """The selection rule of docs/model.md: lowest CV rms; fewer free parameters within 10 %;
    current-beat timing over its running-mean twin."""
    own = {n: r for n, r in results.items() if not r.get('twin_of')}
    best = min(r['cv']['rms_percent'] for r in own.values())
    near = [n for n, r in own.items() if r['cv']['rms_percent'] <= CV_SELECTION_SLACK * best]
    return min(near, key=lambda n: (own[n]['n_free'], own[n]['cv']['rms_percent']))


def study_variants(results: dict[str, dict]) -> list[str]:
    """Variants whose CV error is within STUDY_VARIANTS_FACTOR of the best (twins included)."""
    best = min(r['cv']['rms_percent'] for r in results.values())
    return [n for n, r in results.items() if r['cv']['rms_percent'] <= STUDY_VARIANTS_FACTOR * best]


def variant_table(results: dict[str, dict], chosen: str | None = None) -> str:
    """Markdown: per variant the in-sample and the cross-validated Table 2 error side by side,
    and the in-sample rest -> 8 METs trends (paper +43 / +19 / +160 %)."""
    lines = ['| variant | free | in-sample rms % | in-sample max % | in-sample within ±5 % | '
             'CV rms % | CV max % | CV within ±5 % | trend syst / dias / CO % | description |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for n, r in results.items():
        mark = f'**{n}** (chosen)' if n == chosen else n
        i, c = r['in_sample'], r['cv']
        t = r.get('in_sample_trends') or {}
        trend = ' / '.join(f'{t[k]:+.1f}' for k in PAPER_TREND_PERCENT) if t else 'n/a'
        lines.append(f'| {mark} | {r["n_free"]} | {i["rms_percent"]:.2f} | {i["max_abs_percent"]:.1f} | '
                     f'{i["within_5"]}/{i["entries"]} | {c["rms_percent"]:.2f} | {c["max_abs_percent"]:.1f} | '
                     f'{c["within_5"]}/{c["entries"]} | {trend} | {r["description"]} |')
    return '\n'.join(lines)


# ----------------------------------------------------------------------------- files
def fitted_variants_path() -> Path:
    return default_parameter_path().parent / FITTED_VARIANTS_FILE


def save_fitted_variants(results: dict, chosen: str, path=None) -> Path:
    path = Path(path) if path else fitted_variants_path()
    doc = {'chosen': chosen, 'study_variants': study_variants(results),
           'calibrated_on': 'study.md Table 2, sinus rhythm, 1/4/6/8 METs (64 entries); no AF data',
           'variants': {n: {k: r[k] for k in ('description', 'n_free', 'values', 'in_sample', 'in_sample_trends', 'cv', 'folds')
                            if k in r} | ({'twin_of': r['twin_of']} if r.get('twin_of') else {})
                        for n, r in results.items()}}
    header = ('Generated by `af-hemo calibrate --variants` (af_hemo_ros/model/calibration.py):\n'
              'each declared variant (af_hemo_ros/model/data/calibration_variants.yaml) fitted on the four\n'
              'SR columns of Table 2 (in_sample) and by leave-one-MET-column-out cross-validation (cv).\n')
    path.write_text(''.join(f'# {line}\n' for line in header.splitlines())
                    + yaml.dump(doc, Dumper=_NoAliasDumper, sort_keys=False))
    return path


class _NoAliasDumper(yaml.SafeDumper):
    """Write a twin's (shared) values in full instead of as a YAML alias."""
    def ignore_aliases(self, data):
        return True


def load_fitted_variants(path=None) -> dict:
    path = Path(path) if path else fitted_variants_path()
    if not path.is_file():
        raise FileNotFoundError(f'no fitted variants at {path}: run `af-hemo calibrate --variants --install` first')
    return yaml.safe_load(path.read_text())


def variant_parameters(name: str, fitted: dict | None = None) -> Parameters:
    """The fitted resting parameter set of a variant (from the fitted-variants file)."""
    fitted = load_fitted_variants() if fitted is None else fitted
    if name not in fitted['variants']:
        raise ValueError(f'unknown variant {name!r} (fitted: {", ".join(fitted["variants"])})')
    v = variants()[name]
    vals = fitted['variants'][name]['values']
    return v.parameters(starting_point(), [vals[n] for n in v.free])


def provenance(variant: Variant, result: dict) -> dict:
    stats = error_stats(result['errors'])
    return {'variant': variant.name, 'description': variant.description,
            'calibrated_on': 'study.md Table 2, sinus rhythm, 1/4/6/8 METs (64 entries); no AF data',
            'free_parameters': result['values'], 'in_sample_rms_percent': round(stats['rms_percent'], 3),
            'in_sample_within_5_percent': f'{stats["within_5"]}/{stats["entries"]}',
            'trend_rest_to_8_met_percent': {k: round(t, 2) for k, t in result.get('trends', {}).items()},
            'command': 'af-hemo calibrate --install'}


def format_fit(variant: Variant, result: dict) -> str:
    stats = error_stats(result['errors'])
    lines = [f'Calibration of variant {variant.name} ({variant.description})',
             'on Table 2, sinus rhythm, 1/4/6/8 METs (64 entries)', '', 'fitted parameters:']
    for n, v in result['values'].items():
        lines.append(f'  {n:<28} {v:.6g}')
    lines += ['', 'differences ours/paper - 1 [%]:', f'  {"":<11}' + ''.join(f'{m + " MET":>9}' for m in result['errors'])]
    for k in RESULT_KEYS:
        lines.append(f'  {k:<11}' + ''.join(f'{result["errors"][m][k]:>+9.2f}' for m in result['errors']))
    lines.append(f'rms {stats["rms_percent"]:.2f} %, max {stats["max_abs_percent"]:.1f} %, '
                 f'{stats["within_5"]}/{stats["entries"]} within +/-5 %; {result["evaluations"]} model evaluations, '
                 f'{result["seconds"]:.1f} s ({result["status"]})')
    for k, t in result.get('trends', {}).items():
        lines.append(f'trend rest -> 8 METs {k:<11} ours {t:+.1f} %, paper {PAPER_TREND_PERCENT[k]:+.1f} %')
    return '\n'.join(lines)


def calibrate(variant_name: str | None = None, verbose: bool = True, x0=None):
    """Fit a variant (default: the chosen one) on all four columns; (Parameters, result)."""
    if variant_name is None:
        variant_name = load_parameter_file(default_parameter_path())[1].get('variant', 'A')
    allv = variants()
    if variant_name not in allv:
        raise ValueError(f'unknown variant {variant_name!r} (declared: {", ".join(allv)})')
    v = allv[variant_name]
    result = fit(v, x0=x0)
    fitted = v.parameters(starting_point(), [result['values'][n] for n in v.free])
    if verbose:
        print(format_fit(v, result))
    return fitted, result


# ----------------------------------------------------------------------------- CLI
def add_arguments(parser) -> None:
    parser.add_argument('--variant', help='variant to fit (default: the shipped set\'s, see docs/model.md)')
    parser.add_argument('--variants', action='store_true',
                        help='fit every declared variant in-sample and by leave-one-MET-column-out '
                             'cross-validation and print the comparison (several minutes)')
    parser.add_argument('--only', metavar='NAMES',
                        help='with --variants: fit only these variants (comma-separated, e.g. I,J) and take '
                             'the others from the fitted-variants file')
    parser.add_argument('--jobs', type=int, default=2, help='processes for --variants (default 2)')
    parser.add_argument('--out', metavar='PATH', help='write the calibrated parameter set (or, with '
                                                      '--variants, the fitted-variants file) here')
    parser.add_argument('--install', action='store_true',
                        help=f'overwrite the shipped files (config/{DEFAULT_PARAMETER_FILE}; with --variants '
                             f'also config/{FITTED_VARIANTS_FILE})')


def run(args) -> int:
    from af_hemo_ros.errors import CliError
    if args.out and not Path(args.out).parent.exists():
        raise CliError(f'directory does not exist: {Path(args.out).parent}')
    if args.variant is not None and args.variant not in variants():
        raise CliError(f'unknown variant {args.variant!r} (declared: {", ".join(variants())})')
    if not 1 <= args.jobs <= 8:
        raise CliError(f'--jobs must be in 1..8, got {args.jobs}')
    only = None
    if args.only is not None:
        if not args.variants:
            raise CliError('--only needs --variants')
        only = [n.strip() for n in args.only.split(',') if n.strip()]
        bad = [n for n in only if n not in variants() or variants()[n].twin_of]
        if not only or bad:
            named = ', '.join(bad) if bad else repr(args.only)
            raise CliError(f'--only: unknown variant(s) {named} '
                           f'(declared: {", ".join(n for n, v in variants().items() if not v.twin_of)})')
    if args.variants:
        if only is None:
            results = cross_validate_all(jobs=args.jobs)
        else:
            try:
                earlier = load_fitted_variants()['variants']
            except FileNotFoundError as exc:
                raise CliError(str(exc)) from None
            results = merge_results(earlier, cross_validate_all(only, jobs=args.jobs))
        chosen = choose(results)
        print()
        print(variant_table(results, chosen))
        print(f'\nchosen: {chosen}; study variants (CV within {STUDY_VARIANTS_FACTOR}x of the best): '
              + ', '.join(study_variants(results)))
        targets = ([Path(args.out)] if args.out else []) + ([fitted_variants_path()] if args.install else [])
        for path in targets:
            print(f'wrote {save_fitted_variants(results, chosen, path)}')
        if args.install and 'in_sample_errors' not in results[chosen]:
            print(f'{chosen} was not refitted in this run: install its set with '
                  f'`af-hemo calibrate --variant {chosen} --install`')
        elif args.install:      # the chosen variant's in-sample fit = what `af-hemo calibrate` refits
            v = variants()[chosen]
            fitted = v.parameters(starting_point(), [results[chosen]['values'][n] for n in v.free])
            _write_set(fitted, v, {'values': results[chosen]['values'], 'errors': results[chosen]['in_sample_errors'],
                                   'trends': results[chosen].get('in_sample_trends', {})}, default_parameter_path())
        return 0
    fitted, result = calibrate(args.variant)
    v = variants()[args.variant] if args.variant else variants()[result['variant']]
    targets = ([Path(args.out)] if args.out else []) + ([default_parameter_path()] if args.install else [])
    for path in targets:
        _write_set(fitted, v, result, path)
    return 0


def _write_set(fitted: Parameters, v: Variant, result: dict, path: Path) -> None:
    header = ('Calibrated resting (1 MET) parameter set: K&S values, A2017 Table 1 (1 MET), and the\n'
              f'parameters fitted by `af-hemo calibrate` (variant {v.name}) on Table 2, SR 1/4/6/8 METs.\n'
              'This file is what af_hemo_ros.model.default_parameters() loads.')
    save_parameters(fitted, path, header=header, provenance=provenance(v, result))
    print(f'wrote {path}')
