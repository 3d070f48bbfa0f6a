"""``af-hemo cohort``: virtual AF populations, run on Dask (docs/cohorts.md).

    af-hemo cohort make --patients N --seed S --out cohort.yaml [--population FILE]
    af-hemo cohort run cohort.yaml --protocol paper|SCENARIO.yaml [--beats B] --out DIR
                       [--jobs N | --scheduler tcp://HOST:8786]

``make`` draws and screens the patients (analysis/cohort). ``run`` plays, for every patient,
the paper's protocol (analysis/cohort/paper.py) or a closed-loop scenario file, controlled and
uncontrolled (controllers/cohort_scenario.py, ROS-free). This command lives in the controllers
layer only because the scenario protocol needs the controllers' scenario files and laws;
importing it imports no rclpy.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from af_hemo_ros.analysis.engine import Engine, add_engine_arguments, check_scheduler_address
from af_hemo_ros.analysis.runner import (DEFAULT_WARMUP_BEATS, add_solver_argument, check_beats,
                                         check_jobs, check_rtol, default_jobs)
from af_hemo_ros.errors import CliError

DEFAULT_PAPER_BEATS = 1000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='action', metavar='ACTION', required=True)
    make = sub.add_parser('make', help='draw N screened patients into a cohort file')
    make.add_argument('--patients', type=int, required=True, help='number of patients N')
    make.add_argument('--seed', type=int, default=1, help='seed of the draws (default 1)')
    make.add_argument('--out', required=True, help='cohort YAML file to write')
    make.add_argument('--population', default=None, metavar='FILE',
                      help='distributions YAML (default: the shipped population, docs/cohorts.md)')
    make.add_argument('--quiet', action='store_true', help='no progress bar')
    add_engine_arguments(make)

    run = sub.add_parser('run', help='run the paper protocol or a scenario for every patient')
    run.add_argument('cohort', help='cohort YAML file (from cohort make)')
    run.add_argument('--protocol', default='paper', metavar='paper|SCENARIO.yaml',
                     help='"paper" (default): SHR/HHR x 1/4/6/8 METs per patient, its VCIs; or a '
                          'scenario file (config/scenarios/): score cards controlled vs uncontrolled')
    run.add_argument('--beats', type=int, default=None,
                     help=f'kept beats per run of the paper protocol (default {DEFAULT_PAPER_BEATS})')
    run.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS,
                     help=f'discarded beats per paper run (default {DEFAULT_WARMUP_BEATS})')
    run.add_argument('--out', required=True, help='output directory (a killed run resumes here)')
    run.add_argument('--quiet', action='store_true', help='no progress bar')
    add_solver_argument(run)
    add_engine_arguments(run)


def _engine(args) -> Engine:
    scheduler = None if args.scheduler is None else check_scheduler_address(args.scheduler)
    jobs = check_jobs(default_jobs() if args.jobs is None else args.jobs)
    return Engine(jobs=jobs, scheduler=scheduler)


def run(args) -> int:
    return _make(args) if args.action == 'make' else _run(args)


def _make(args) -> int:
    from af_hemo_ros.analysis.cohort.make import make_cohort
    from af_hemo_ros.analysis.cohort.patients import MAX_PATIENTS, save_cohort
    from af_hemo_ros.analysis.cohort.population import load_population
    from af_hemo_ros.analysis.outdir import check_output_file
    from af_hemo_ros.analysis.progress import ProgressBar
    from af_hemo_ros.model import default_parameters

    n = args.patients
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_PATIENTS:
        raise CliError(f'--patients must be an integer in [1, {MAX_PATIENTS}], got {n!r}')
    if args.seed < 0:
        raise CliError(f'--seed must be a non-negative integer, got {args.seed!r}')
    out = check_output_file(args.out)
    population = load_population(args.population)
    engine = _engine(args)
    t0 = time.perf_counter()
    bar = None if args.quiet else ProgressBar(n, label='cohort make', unit='patients')
    try:
        with engine:
            cohort = make_cohort(population, n, args.seed, default_parameters().to_dict(), engine,
                                 progress=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    save_cohort(cohort, out)
    reasons = ', '.join(f'{k} {v}' for k, v in cohort.rejected.items()) or 'none'
    print(f'{n} patients kept out of {cohort.draws} drawn ({cohort.draws - n} redrawn: {reasons}) '
          f'in {time.perf_counter() - t0:.1f} s; seed {args.seed}')
    hr = [p.resting_hr_bpm for p in cohort.patients]
    maps = [p.steady_state_1met['MAP_mmhg'] for p in cohort.patients]
    cos = [p.steady_state_1met['CO_l_min'] for p in cohort.patients]
    print(f'resting HR {min(hr):.1f}-{max(hr):.1f} bpm, 1-MET MAP {min(maps):.1f}-{max(maps):.1f} '
          f'mmHg, CO {min(cos):.2f}-{max(cos):.2f} l/min')
    print(f'wrote {out}')
    return 0


def _run(args) -> int:
    from af_hemo_ros.analysis.cohort.patients import load_cohort
    from af_hemo_ros.analysis.outdir import prepare_out_dir

    cohort = load_cohort(args.cohort)
    rtol = None if args.rtol is None else check_rtol(args.rtol)
    engine = _engine(args)
    if args.warmup is None or args.warmup < 0:
        raise CliError(f'--warmup must be a non-negative integer, got {args.warmup!r}')
    if args.protocol == 'paper':
        beats = check_beats(DEFAULT_PAPER_BEATS if args.beats is None else args.beats)
        out_dir = prepare_out_dir(args.out)
        return _run_paper(cohort, out_dir, beats, args.warmup, rtol, engine, args.quiet)
    from af_hemo_ros.controllers import cohort_scenario
    from af_hemo_ros.controllers.scenario import load_scenario
    if args.beats is not None:
        raise CliError('--beats applies to --protocol paper; a scenario lasts its protocol\'s duration_s')
    scenario = load_scenario(args.protocol)
    cohort_scenario.check_supported(scenario)
    out_dir = prepare_out_dir(args.out)
    return cohort_scenario.run_scenario_cohort(cohort, scenario, out_dir, rtol, engine, args.quiet)


def _run_paper(cohort, out_dir: Path, beats: int, warmup: int, rtol, engine: Engine, quiet: bool) -> int:
    from af_hemo_ros.analysis.cohort.run import run_paper_cohort
    t0 = time.perf_counter()
    res = run_paper_cohort(cohort, out_dir, beats, warmup, rtol, engine, quiet)
    workers = res['workers']
    wall = time.perf_counter() - t0
    print(res['table'].text())
    n_fallback = sum(r['rr_fallback'] for r in res['rows'])
    if n_fallback:
        print(f'{n_fallback} of {len(res["rows"])} runs have a mean rate outside the AF RR law\'s '
              'range for their cv: the generator\'s fallback kept mean and SD (rr_fallback column)')
    done = res['tasks'] - res['resumed']
    print(f'{len(cohort.patients)} patients x 8 runs x ({warmup} + {beats}) beats: {done} runs computed'
          + (f', {res["resumed"]} taken from the journal' if res['resumed'] else '')
          + f' in {wall:.1f} s on {workers} worker(s)')
    print(f'wrote {len(res["written"])} files to {out_dir}')
    return 0
