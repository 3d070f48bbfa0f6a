"""How much the study's AF results depend on the integrator tolerance (docs/study.md "How the study's results depend on rtol").

    .venv/bin/python benchmarks/bench_study_rtol.py [--beats 1000] [--jobs 2] [--rtols 1e-3,3e-4,1e-4,3e-5]

Runs the study's 8 AF runs (SHR and HHR at 1/4/6/8 METs, seed 1, the same RR series) at each
tolerance and compares them with the last (tightest) one: the largest relative change of a run
mean (16 variables x 8 runs), the largest change of a VCI (16 variables x 3 grades) and which
one it is, the largest change of a VCI relative to how much that VCI amplifies errors of the
means (analysis.vci.amplification: a VCI of two tiny changes from rest is ill conditioned), and
the wall time of the 8 runs. Prints a Markdown table.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from af_hemo_ros.analysis.protocol import DEFAULT_SEED
from af_hemo_ros.analysis.runner import DEFAULT_WARMUP_BEATS, STUDY_RTOL, RunSpec, default_jobs, run_many
from af_hemo_ros.analysis.variables import EXERCISE_GRADES, MET_LEVELS, series_hr_bpm
from af_hemo_ros.analysis.vci import amplification, compute_vci
from af_hemo_ros.model import RESULT_KEYS


def af_specs(beats: int, rtol: float) -> list[RunSpec]:
    return [RunSpec(name=f'{series} {met} MET', rhythm='af', met=float(met), hr_bpm=series_hr_bpm(series, met),
                    beats=beats, warmup=DEFAULT_WARMUP_BEATS, seed=DEFAULT_SEED, rtol=rtol)
            for series in ('SHR', 'HHR') for met in MET_LEVELS]


def run_af(beats: int, rtol: float, jobs: int) -> tuple[dict, float]:
    t0 = time.perf_counter()
    results = run_many(af_specs(beats, rtol), jobs)
    wall = time.perf_counter() - t0
    af = {'SHR': {}, 'HHR': {}}
    for r in results:
        series, met = r.spec.name.split()[:2]
        af[series][met] = r.summary
    return af, wall


def compare(af: dict, ref: dict) -> tuple[float, str, float, str, float, str]:
    """(max relative change of a run mean [%], where; max |change of a VCI|, where; max of
    |change of a VCI| / (VCI x amplification), where: the relative error of the run means that
    change corresponds to, the same scale for a well- and an ill-conditioned VCI)."""
    worst_mean, where_mean = 0.0, ''
    for series in ('SHR', 'HHR'):
        for met in MET_LEVELS:
            for k in RESULT_KEYS:
                a, b = af[series][met][k]['mean'], ref[series][met][k]['mean']
                d = 100.0 * abs(a / b - 1.0) if b else 0.0
                if d > worst_mean:
                    worst_mean, where_mean = d, f'{k}, {series} {met} MET'
    va, vb = compute_vci(af), compute_vci(ref)
    worst_vci, where_vci, worst_norm, where_norm = 0.0, '', 0.0, ''
    for k in RESULT_KEYS:
        for g in EXERCISE_GRADES:
            if math.isfinite(va[k][g]) and math.isfinite(vb[k][g]):
                d = abs(va[k][g] - vb[k][g])
                amp = amplification(ref, k, g)
                if d > worst_vci:
                    worst_vci, where_vci = d, f'{k} at {g} METs, VCI {vb[k][g]:.3g}, amplification {amp:.3g}'
                norm = d / (abs(vb[k][g]) * amp) if vb[k][g] else 0.0
                if norm > worst_norm:
                    worst_norm, where_norm = norm, f'{k} at {g} METs'
    return worst_mean, where_mean, worst_vci, where_vci, worst_norm, where_norm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--beats', type=int, default=1000)
    ap.add_argument('--jobs', type=int, default=default_jobs())
    ap.add_argument('--rtols', default='1e-3,3e-4,1e-4,3e-5', help='comma-separated; the last is the reference')
    args = ap.parse_args(argv)
    rtols = [float(x) for x in args.rtols.split(',')]
    runs = {}
    for rtol in rtols:
        runs[rtol] = run_af(args.beats, rtol, args.jobs)
        print(f'rtol {rtol:g}: 8 AF runs x ({DEFAULT_WARMUP_BEATS} + {args.beats}) beats in {runs[rtol][1]:.1f} s '
              f'on {args.jobs} process(es)', flush=True)
    ref = runs[rtols[-1]][0]
    print(f'\nagainst rtol {rtols[-1]:g} (study default {STUDY_RTOL:g}), seed {DEFAULT_SEED}, {args.beats} kept beats:\n')
    print('| rtol | max change of a run mean | max change of a VCI | max change of a VCI / (VCI x amplification) '
          f'| wall time (8 runs, {args.jobs} workers) |')
    print('|---|---|---|---|---|')
    for rtol in rtols:
        af, wall = runs[rtol]
        m, wm, v, wv, n, wn = compare(af, ref)
        if rtol == rtols[-1]:
            print(f'| {rtol:g} (reference) | 0 | 0 | 0 | {wall:.1f} s |')
        else:
            print(f'| {rtol:g} | {m:.3f} % ({wm}) | {v:.4f} ({wv}) | {n:.2g} ({wn}) | {wall:.1f} s |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
