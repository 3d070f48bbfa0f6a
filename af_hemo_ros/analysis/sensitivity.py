"""`af-hemo sensitivity`: the paper's check — each Table 1 parameter ±5 %, one at a time.

AF with the slower resting HR (SHR) at 1 MET (70 bpm) and 8 METs (130 bpm). Each parameter is
scaled by (1 ± delta) *after* the MET adjustment (the circulating volume is kept). The paper's
second check, both atrial compliances -10 % (E_la,min and E_ra,min divided by 0.9, the atria
being passive in AF), is added as one more row. Outputs: % change of the run means of P_sas,
P_pvn, P_pas,dias and SV against the unperturbed run; all runs share the RR series (same seed,
common random numbers), so the changes are not blurred by different random draws.
"""
from __future__ import annotations

import argparse
import math
import time

from af_hemo_ros.analysis.engine import add_engine_arguments, check_scheduler_address
from af_hemo_ros.analysis.outdir import prepare_out_dir
from af_hemo_ros.analysis.progress import ProgressBar
from af_hemo_ros.analysis.results_io import write_json
from af_hemo_ros.analysis.runner import (
    DEFAULT_WARMUP_BEATS, RunSpec, add_solver_argument, check_rtol, check_beats, check_jobs, check_seed, default_jobs, run_many,
)
from af_hemo_ros.analysis.tables import Table
from af_hemo_ros.analysis.variables import BY_KEY, series_hr_bpm

OUTPUTS = ('P_sas', 'P_pvn', 'P_pas_dias', 'SV')
METS = ('1', '8')
DEFAULT_BEATS = 1000
ATRIAL_ROW = 'atrial compliance -10%'


def table1_parameter_names() -> tuple[str, ...]:
    from af_hemo_ros.model.exercise import table1
    return tuple(table1()['parameters'])


def select_parameters(text: str | None) -> tuple[str, ...]:
    known = table1_parameter_names()
    if text is None:
        return known
    names = tuple(n.strip() for n in text.split(',') if n.strip())
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f'unknown Table 1 parameter(s) {", ".join(unknown) or repr(text)}; '
                         f'choose from {", ".join(known)}')
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--beats', type=int, default=DEFAULT_BEATS,
                        help=f'kept beats per run (default {DEFAULT_BEATS}; same RR series in every run)')
    parser.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS,
                        help=f'discarded beats per run (default {DEFAULT_WARMUP_BEATS})')
    parser.add_argument('--delta', type=float, default=5.0, help='relative change in %% (default 5)')
    parser.add_argument('--seed', type=int, default=1, help='seed of the AF RR series (default 1)')
    add_engine_arguments(parser)
    parser.add_argument('--parameters', default=None, metavar='NAME[,NAME...]',
                        help='only these Table 1 parameters (default: all eight)')
    parser.add_argument('--no-atrial', action='store_true',
                        help='skip the atrial-compliance -10%% row')
    parser.add_argument('--out', default=None, help='also write sensitivity.{csv,md,json} here')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_solver_argument(parser)


def sensitivity_specs(names, delta_pct: float, beats: int, warmup: int, seed: int,
                      rtol: float | None = None, atrial: bool = True) -> list[RunSpec]:
    specs = []
    for met in METS:
        common = dict(rhythm='af', met=float(met), hr_bpm=series_hr_bpm('SHR', met),
                      beats=beats, warmup=warmup, seed=seed, rtol=rtol)
        specs.append(RunSpec(name=f'{met}|base', **common))
        for name in names:
            for sign in (+1, -1):
                f = 1.0 + sign * delta_pct / 100.0
                specs.append(RunSpec(name=f'{met}|{name} {sign * delta_pct:+g}%',
                                     overrides=((name, f),), **common))
        if atrial:
            specs.append(RunSpec(name=f'{met}|{ATRIAL_ROW}',
                                 overrides=(('E_la_min', 1 / 0.9), ('E_ra_min', 1 / 0.9)), **common))
    return specs


def pct_changes(results) -> dict[str, dict[str, dict[str, float]]]:
    """{row label: {met: {output: % change}}} against each MET's base run."""
    base = {r.spec.name.split('|')[0]: r.summary for r in results if r.spec.name.endswith('|base')}
    out: dict = {}
    for r in results:
        met, label = r.spec.name.split('|')
        if label == 'base':
            continue
        out.setdefault(label, {})[met] = {
            k: 100.0 * (r.summary[k]['mean'] - base[met][k]['mean']) / abs(base[met][k]['mean'])
            for k in OUTPUTS}
    return out


def sensitivity_table(changes, delta_pct: float) -> Table:
    header = ['parameter'] + [f'{BY_KEY[k].label.split(" ")[0]} @{m} MET' for m in METS for k in OUTPUTS]
    csv_header = ['parameter'] + [f'{k}_{m}MET_pct' for m in METS for k in OUTPUTS]
    rows, csv_rows = [], []
    for label, by_met in changes.items():
        rows.append([label] + [f'{by_met[m][k]:+.2f}' for m in METS for k in OUTPUTS])
        csv_rows.append([label] + [float(by_met[m][k]) for m in METS for k in OUTPUTS])
    worst = max((abs(v) for by_met in changes.values() for m in METS for v in by_met[m].values()),
                default=math.nan)
    notes = [f'% change of the run mean against the unperturbed SHR run (AF, 70 bpm at 1 MET, '
             f'130 bpm at 8 METs); each Table 1 parameter scaled by 1 ± {delta_pct:g} % alone. '
             f'Largest |change|: {worst:.2f} %.']
    return Table('Sensitivity (the paper: all changes < 2 %)', header, rows, csv_header, csv_rows, notes)


def run(args) -> int:
    beats = check_beats(args.beats)
    if args.warmup is None or args.warmup < 0:
        raise ValueError(f'--warmup must be a non-negative integer, got {args.warmup!r}')
    delta = float(args.delta)
    if not (math.isfinite(delta) and 0.0 < delta < 50.0):
        raise ValueError(f'--delta must be in (0, 50) %, got {args.delta!r}')
    seed = check_seed(args.seed)
    jobs = check_jobs(default_jobs() if args.jobs is None else args.jobs)
    scheduler = None if args.scheduler is None else check_scheduler_address(args.scheduler)
    rtol = None if args.rtol is None else check_rtol(args.rtol)
    out_dir = prepare_out_dir(args.out) if args.out else None
    names = select_parameters(args.parameters)
    specs = sensitivity_specs(names, delta, beats, args.warmup, seed, rtol, atrial=not args.no_atrial)

    t0 = time.perf_counter()
    bar = None if args.quiet else ProgressBar(sum(s.beats + s.warmup for s in specs),
                                              label='sensitivity', unit='beats')
    try:
        results = run_many(specs, jobs, bar, scheduler=scheduler)
    finally:
        if bar is not None:
            bar.close()
    changes = pct_changes(results)
    table = sensitivity_table(changes, delta)
    print(table.text())
    print(f'{len(specs)} runs x ({args.warmup} + {beats}) beats in {time.perf_counter() - t0:.1f} s')
    if out_dir is not None:
        table.write(out_dir, 'sensitivity')
        write_json(out_dir / 'sensitivity.json',
                   {'pct_change': changes, 'base': {r.spec.name.split('|')[0]: r.summary
                                                    for r in results if r.spec.name.endswith('|base')},
                    'meta': {'beats': beats, 'warmup': args.warmup, 'delta_pct': delta, 'seed': seed}})
        print(f'wrote sensitivity.csv, sensitivity.md, sensitivity.json to {out_dir}')
    return 0
