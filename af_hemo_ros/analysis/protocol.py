"""`af-hemo study`: the paper's 12-run protocol, its tables, VCI and figures.

Runs (study.md): sinus rhythm (SR, constant RR) at 70/90/110/130 bpm, AF with the slower resting
HR (SHR) at 70/90/110/130 bpm and AF with the higher resting HR (HHR) at 100/120/140/160 bpm, at
1/4/6/8 METs. Each run: steady-state start, ``--warmup`` beats discarded, ``--beats`` beats kept.
All AF runs share the seed (common random numbers, see runner.py).

Writes into --out: results.json, af_table.{csv,md}, vci_table.{csv,md}, sr_table.{csv,md},
sr_vs_af.{csv,md}, table3.{csv,md}, convergence.{csv,md}, fig1_gamma.png, fig2_rr_density.png,
fig3_vci.png, fig4_co_pvn.png; prints the SR table beside the paper's Table 2, Table 3 as
realised, the SR-vs-AF table, the VCI table, the headline and the convergence summary.
"""
from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from pathlib import Path

from af_hemo_ros.analysis import plots, rr_stats, tables
from af_hemo_ros.analysis.engine import add_engine_arguments, check_scheduler_address
from af_hemo_ros.analysis.outdir import prepare_out_dir
from af_hemo_ros.analysis.progress import ProgressBar
from af_hemo_ros.analysis.results_io import write_json
from af_hemo_ros.analysis.runner import (
    DEFAULT_WARMUP_BEATS, STUDY_RTOL, RunSpec, add_solver_argument, check_beats, check_jobs, check_rtol, check_seed,
    default_jobs, rr_series_for, run_many,
)
from af_hemo_ros.analysis.statistics import worst_drift
from af_hemo_ros.analysis.variables import EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS, series_hr_bpm
from af_hemo_ros.analysis.vci import RELEVANT_HIGH, RELEVANT_LOW, compute_vci, directions, headline, is_relevant

DEFAULT_BEATS = 5000
DEFAULT_SEED = 1
SERIES = (('SR', 'sinus'), ('SHR', 'af'), ('HHR', 'af'))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--beats', type=int, default=DEFAULT_BEATS,
                        help=f'kept beats per run (default {DEFAULT_BEATS}, as the paper)')
    parser.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS,
                        help=f'beats discarded at the start of every run (default {DEFAULT_WARMUP_BEATS})')
    parser.add_argument('--seed', type=int, default=DEFAULT_SEED,
                        help=f'seed of the AF RR series, shared by all AF runs (default {DEFAULT_SEED})')
    add_engine_arguments(parser)
    parser.add_argument('--out', required=True, help='output directory (created if missing)')
    parser.add_argument('--replicates', type=int, default=1,
                        help='repeat the AF runs with K seeds (seed, seed+1, ...) and report the '
                             'seed-to-seed spread of the VCIs (default 1: no repeat)')
    parser.add_argument('--variants', action='store_true',
                        help='also run the AF runs with every structural model variant whose '
                             'cross-validated Table 2 error is within 1.5x of the best '
                             '(config/calibration_variants_fitted.yaml) and report each VCI\'s range')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_solver_argument(parser)


def protocol_specs(beats: int, warmup: int, seed: int, rtol: float | None = None,
                   replicates: int = 1) -> list[RunSpec]:
    """The 12 runs of the paper (SR, SHR, HHR x 1/4/6/8 METs), then the AF runs again with seeds
    seed+1 .. seed+replicates-1 (named 'SHR 4 MET #2', ...) when replicates > 1."""
    specs = [RunSpec(name=f'{series} {met} MET', rhythm=rhythm, met=float(met),
                     hr_bpm=series_hr_bpm(series, met), beats=beats, warmup=warmup, seed=seed, rtol=rtol)
             for series, rhythm in SERIES for met in MET_LEVELS]
    for k in range(1, replicates):
        specs += [RunSpec(name=f'{series} {met} MET #{k + 1}', rhythm='af', met=float(met),
                          hr_bpm=series_hr_bpm(series, met), beats=beats, warmup=warmup,
                          seed=seed + k, rtol=rtol)
                  for series in ('SHR', 'HHR') for met in MET_LEVELS]
    return specs


def variant_specs(beats: int, warmup: int, seed: int, rtol: float | None, names) -> list[RunSpec]:
    """The 8 AF runs again for each structural variant (named 'SHR 4 MET @C-mean', ...)."""
    return [RunSpec(name=f'{series} {met} MET @{v}', rhythm='af', met=float(met),
                    hr_bpm=series_hr_bpm(series, met), beats=beats, warmup=warmup, seed=seed, rtol=rtol,
                    variant=v)
            for v in names for series in ('SHR', 'HHR') for met in MET_LEVELS]


def variant_spread(results, main_vci: dict, main_variant: str, names) -> dict:
    """VCI of every variant run and, per cell, the range [min, max] over the main run and them."""
    per = {main_variant: main_vci}
    for v in names:
        af = {'SHR': {}, 'HHR': {}}
        for r in results:
            if r.spec.variant == v:
                series, met = r.spec.name.split()[:2]
                af[series][met] = r.summary
        per[v] = compute_vci(af)
    spread = {}
    for var in RESULT_KEYS:
        spread[var] = {}
        for g in EXERCISE_GRADES:
            vals = {v: per[v][var][g] for v in per}
            finite = [x for x in vals.values() if math.isfinite(x)]
            spread[var][g] = {'values': vals, 'min': min(finite) if finite else math.nan,
                              'max': max(finite) if finite else math.nan,
                              'relevant_count': sum(is_relevant(x) for x in vals.values()),
                              'more_shr_count': sum(x >= RELEVANT_HIGH for x in finite),
                              'more_hhr_count': sum(x <= RELEVANT_LOW for x in finite)}
    return {'variants': list(per), 'vci': spread}


def _af_results(results, replicate: int) -> dict:
    tag = '' if replicate == 1 else f' #{replicate}'
    af = {'SHR': {}, 'HHR': {}}
    for r in results:
        for series in af:
            for met in MET_LEVELS:
                if r.spec.name == f'{series} {met} MET{tag}':
                    af[series][met] = r.summary
    return af


def assemble(results) -> dict:
    """{"sr": {met: summary}, "af": {"SHR": {...}, "HHR": {...}}, "vci": {var: {grade: x}},
    "vci_direction": {var: {grade: 'up' | 'down' | 'up/down' | 'down/up' ...}}} from the main runs."""
    sr = {met: r.summary for met in MET_LEVELS for r in results if r.spec.name == f'SR {met} MET'}
    af = _af_results(results, 1)
    return {'sr': sr, 'af': af, 'vci': compute_vci(af), 'vci_direction': directions(af),
            'table3': rr_stats.table3_rows(af_rr_by_run(results))}


def replicate_spread(results, replicates: int) -> dict:
    """VCI of every seed and their mean / SD / min / max (the seed-to-seed uncertainty)."""
    per_seed = [compute_vci(_af_results(results, k)) for k in range(1, replicates + 1)]
    seeds = sorted({r.spec.seed for r in results if r.spec.rhythm == 'af'})
    spread = {}
    for var in RESULT_KEYS:
        spread[var] = {}
        for g in EXERCISE_GRADES:
            vals = [v[var][g] for v in per_seed]
            finite = [x for x in vals if math.isfinite(x)]
            spread[var][g] = {
                'values': vals,
                'mean': statistics.fmean(finite) if finite else math.nan,
                'sd': statistics.stdev(finite) if len(finite) > 1 else math.nan,
                'min': min(finite) if finite else math.nan, 'max': max(finite) if finite else math.nan,
                'relevant_count': sum(is_relevant(x) for x in vals)}
    # seed-to-seed SD of every AF run mean, in % of its mean
    by_seed = {str(seed): _af_results(results, k + 1) for k, seed in enumerate(seeds)}
    mean_sd_pct = {series: {met: {var: 100.0 * statistics.stdev(
        [by_seed[str(sd)][series][met][var]['mean'] for sd in seeds]) / abs(
        statistics.fmean([by_seed[str(sd)][series][met][var]['mean'] for sd in seeds]))
        for var in RESULT_KEYS} for met in MET_LEVELS} for series in ('SHR', 'HHR')}
    return {'seeds': seeds, 'vci': spread, 'af_by_seed': by_seed, 'mean_sd_pct': mean_sd_pct}


def af_rr_by_run(results) -> dict:
    """{run name: (mean HR, kept RR intervals)} of the 8 main AF runs (regenerated from their
    specs: the RR series is a deterministic function of seed, rate and length)."""
    out = {}
    for series in ('SHR', 'HHR'):
        for met in MET_LEVELS:
            for r in results:
                if r.spec.name == f'{series} {met} MET':
                    out[r.spec.name] = (r.spec.hr_bpm, rr_series_for(r.spec)[r.spec.warmup:])
    return out


def worst_mean_spread(replicates: dict) -> tuple[str, str, str, float]:
    """(series, met, variable, SD %) of the AF run mean that varies most from seed to seed."""
    return max(((s, m, v, x) for s, by_met in replicates['mean_sd_pct'].items()
                for m, by_var in by_met.items() for v, x in by_var.items()), key=lambda t: t[3])


def write_outputs(out_dir: Path, data: dict, results, meta: dict) -> list[Path]:
    drifts = {r.spec.name: r.drift_pct for r in results}
    doc = dict(data)
    doc['convergence_drift_pct'] = drifts
    doc['runs'] = {r.spec.name: {'rhythm': r.spec.rhythm, 'met': r.spec.met, 'hr_bpm': r.spec.hr_bpm,
                                 'beats': r.spec.beats, 'warmup': r.spec.warmup, 'seed': r.spec.seed,
                                 'rtol': r.spec.rtol, 'mean_rr_s': r.mean_rr_s, 'wall_s': r.wall_s,
                                 **r.extra} for r in results}
    doc['meta'] = meta
    written = [write_json(out_dir / 'results.json', doc)]
    written += tables.af_table(data['af']).write(out_dir, 'af_table')
    written += tables.vci_table(data['vci'], data['vci_direction']).write(out_dir, 'vci_table')
    written += tables.sr_table(data['sr']).write(out_dir, 'sr_table')
    written += tables.sr_af_table(data['sr'], data['af']['SHR']).write(out_dir, 'sr_vs_af')
    rr_by_run = af_rr_by_run(results)
    written += tables.table3_table(data['table3']).write(out_dir, 'table3')
    written.append(plots.fig2_rr_density(rr_by_run, data['table3'], out_dir / 'fig2_rr_density.png'))
    written.append(plots.fig1_gamma(data['table3'], out_dir / 'fig1_gamma.png'))
    rr_drifts = {r.spec.name: r.extra.get('rr_drift_pct', float('nan')) for r in results}
    written += tables.convergence_table(drifts, rr_drifts).write(out_dir, 'convergence')
    ranges = None
    if 'variants' in data:
        ranges = {k: {g: (e['min'], e['max']) for g, e in data['variants']['vci'][k].items()}
                  for k in data['variants']['vci']}
        written += tables.vci_variants_table(data['variants'], data['vci']).write(out_dir, 'vci_variants')
    written.append(plots.fig3_vci(data['vci'], data['af'], out_dir / 'fig3_vci.png', ranges=ranges))
    written.append(plots.fig4_co_pvn(data['vci'], data['af'], out_dir / 'fig4_co_pvn.png'))
    if 'replicates' in data:
        written += tables.vci_spread_table(data['replicates']).write(out_dir, 'vci_replicates')
    return written


def run(args) -> int:
    beats = check_beats(args.beats)
    warmup = args.warmup
    if warmup is None or warmup < 0:
        raise ValueError(f'--warmup must be a non-negative integer, got {warmup!r}')
    seed = check_seed(args.seed)
    jobs = check_jobs(default_jobs() if args.jobs is None else args.jobs)
    scheduler = None if args.scheduler is None else check_scheduler_address(args.scheduler)
    rtol = None if args.rtol is None else check_rtol(args.rtol)
    replicates = args.replicates
    if isinstance(replicates, bool) or not isinstance(replicates, int) or not 1 <= replicates <= 50:
        raise ValueError(f'--replicates must be an integer in [1, 50], got {replicates!r}')
    variant_names, main_variant = [], None
    if getattr(args, 'variants', False):
        from af_hemo_ros.model.calibration import load_fitted_variants
        from af_hemo_ros.model.parameters import default_parameter_path, load_parameter_file
        try:
            fitted = load_fitted_variants()
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        main_variant = load_parameter_file(default_parameter_path())[1].get('variant', fitted['chosen'])
        variant_names = [v for v in fitted['study_variants'] if v != main_variant]
    out_dir = prepare_out_dir(args.out)
    specs = protocol_specs(beats, warmup, seed, rtol, replicates)
    specs += variant_specs(beats, warmup, seed, rtol, variant_names)

    t0 = time.perf_counter()
    total = sum(s.beats + s.warmup for s in specs)
    bar = None if args.quiet else ProgressBar(total, label='study', unit='beats')
    try:
        results = run_many(specs, jobs, bar, scheduler=scheduler)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    main_results = [r for r in results if r.spec.variant is None]
    data = assemble(main_results)
    if replicates > 1:
        data['replicates'] = replicate_spread(main_results, replicates)
    if main_variant is not None:
        data['variants'] = variant_spread(results, data['vci'], main_variant, variant_names)
    meta = {'beats_per_run': beats, 'warmup_beats': warmup, 'seed': seed, 'replicates': replicates,
            'model_variant': main_variant, 'variants': [main_variant] + variant_names if main_variant else None,
            'jobs': jobs, 'rtol': STUDY_RTOL if rtol is None else rtol,
            'wall_s': wall, 'beats_per_s': total / wall, 'python': platform.python_version()}
    written = write_outputs(out_dir, data, results, meta)

    print(tables.sr_table(data['sr']).text())
    print(tables.table3_table(data['table3']).text())
    print(tables.sr_af_table(data['sr'], data['af']['SHR']).text())
    print(tables.vci_table(data['vci'], data['vci_direction']).text())
    if replicates > 1:
        print(tables.vci_spread_table(data['replicates']).text())
        series, met, var, sd = worst_mean_spread(data['replicates'])
        print(f'Seed-to-seed SD of the AF run means: at most {sd:.2f} % of the mean '
              f'({var} in {series} at {met} MET(s)), over {replicates} realizations.')
        print()
    if 'variants' in data:
        print(tables.vci_variants_table(data['variants'], data['vci']).text())
    print('Headline:')
    for line in headline(data['vci'], data['vci_direction']):
        print('  ' + line)
    print()
    print('Convergence (largest drift of a mean between the two halves of each run):')
    for r in results:
        var, d = worst_drift(r.drift_pct)
        print(f'  {r.spec.name:<10} {r.spec.hr_bpm:5.0f} bpm  max |drift| {abs(d):5.2f} % ({var}); '
              f'mean RR drift {r.extra.get("rr_drift_pct", float("nan")):+.2f} %')
    print()
    print(f'{len(specs)} runs x ({warmup} + {beats}) beats in {wall:.1f} s on {jobs} process(es) '
          f'({total / wall:.0f} beats/s)')
    print(f'wrote {len(written)} files to {out_dir}')
    return 0


if __name__ == '__main__':  # pragma: no cover
    p = argparse.ArgumentParser()
    add_arguments(p)
    sys.exit(run(p.parse_args()))
