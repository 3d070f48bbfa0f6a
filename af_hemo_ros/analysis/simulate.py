"""`af-hemo simulate`: one configuration (rhythm, MET level, mean heart rate), its 16 variables.

    af-hemo simulate --rhythm af --met 4 --hr 90 --beats 5000 --seed 1 --json out.json

--hr is the run's mean heart rate (the rate at that MET level, not the resting rate); when
omitted it is the paper's SHR rule, 70 bpm + 20/40/60 bpm at 4/6/8 METs. Prints mean ± SD of the
16 variables (signal SD for the mean pressures, across-beat SD for the rest) and the half-split
drift; --json writes ``{"P_laed": {"mean": .., "sd": ..}, ...}``.
"""
from __future__ import annotations

import argparse

from af_hemo_ros.analysis.outdir import check_output_file
from af_hemo_ros.analysis.progress import ProgressBar
from af_hemo_ros.analysis.results_io import write_json
from af_hemo_ros.analysis.runner import (
    DEFAULT_WARMUP_BEATS, RHYTHMS, RunSpec, add_solver_argument, check_beats, check_hr, check_met,
    check_rtol, check_seed, run_one,
)
from af_hemo_ros.analysis.statistics import worst_drift
from af_hemo_ros.analysis.tables import summary_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--rhythm', choices=RHYTHMS, default='af',
                        help='sinus (constant RR, active atria) or af (EMG RR, passive atria); default af')
    parser.add_argument('--met', type=float, default=1.0, help='exercise level in [1, 8] METs (default 1)')
    parser.add_argument('--hr', type=float, default=None,
                        help='mean heart rate [bpm] of the run (default: 70 + 20/40/60 at 4/6/8 METs)')
    parser.add_argument('--beats', type=int, default=5000, help='kept beats (default 5000)')
    parser.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS,
                        help=f'discarded beats at the start (default {DEFAULT_WARMUP_BEATS})')
    parser.add_argument('--seed', type=int, default=1, help='seed of the AF RR series (default 1)')
    parser.add_argument('--json', default=None, metavar='PATH', help='write the 16 variables as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_solver_argument(parser)


def run(args) -> int:
    met = check_met(args.met)
    if args.hr is None:
        from af_hemo_ros.model import exercise_heart_rate
        hr = exercise_heart_rate(70.0, met)
    else:
        hr = check_hr(args.hr)
    spec = RunSpec(name='simulate', rhythm=args.rhythm, met=met, hr_bpm=hr,
                   beats=check_beats(args.beats), warmup=args.warmup, seed=check_seed(args.seed),
                   rtol=None if args.rtol is None else check_rtol(args.rtol))
    spec.check()
    json_path = check_output_file(args.json) if args.json else None

    bar = None if args.quiet else ProgressBar(spec.beats + spec.warmup, label='simulate', unit='beats')
    try:
        result = run_one(spec, progress=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    title = (f'{args.rhythm.upper() if args.rhythm == "af" else "Sinus"} at {met:g} MET(s), '
             f'{hr:g} bpm: {spec.beats} beats after {spec.warmup} warm-up (seed {spec.seed}); '
             f'mean RR {result.mean_rr_s:.4f} s')
    print(summary_table(result.summary, title).text())
    var, d = worst_drift(result.drift_pct)
    print(f'convergence: largest drift of a mean between the two halves: {abs(d):.2f} % ({var})')
    print(f'{spec.beats + spec.warmup} beats in {result.wall_s:.1f} s')
    if json_path is not None:
        write_json(json_path, result.summary)
        print(f'wrote {json_path}')
    return 0
