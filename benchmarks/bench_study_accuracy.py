"""Accuracy and per-core cost of the study's integrator settings, old and new, on the study's runs.

    .venv/bin/python benchmarks/bench_study_accuracy.py [--beats 1000] [--warmup 50]

Runs the paper protocol (analysis/protocol.py: SR, SHR, HHR at 1, 4, 6, 8 METs, seed 1) in this
process with each integrator setting below (before issue 15; issue 15's first integrator, which the
study ran at rtol 3e-4; today's default with predictive step control), interleaved run by run, and compares every run mean
and every VCI with a tight reference (the default method at rtol 1e-5). Prints, per setting, the
largest change of a run mean [%], the largest change of a VCI relative to max(1, VCI) (a VCI of
two tiny changes from rest is ill-conditioned, e.g. V_laed at 4 METs), and the CPU time and
beats per CPU-second (steady-state search included, as `af-hemo study` runs them; all settings
in this process, so with the same reference counting: bench_study.py --compare-before times the
old path as it ran).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

from af_hemo_ros.analysis.protocol import assemble, protocol_specs
from af_hemo_ros.analysis.runner import run_one
from af_hemo_ros.model.simulator import integrator_before_issue_15, integrator_issue_15_first
from af_hemo_ros.analysis.variables import EXERCISE_GRADES, RESULT_KEYS

SETTINGS = {   # name: (rtol, Simulator keywords)
    'before issue 15: rodas4, rtol 3e-4': (3e-4, integrator_before_issue_15(3e-4)),
    'before issue 15: rodas4, rtol 1e-3': (1e-3, integrator_before_issue_15(1e-3)),
    'issue 15 first: rodas3, rtol 3e-4': (3e-4, integrator_issue_15_first(3e-4)),
    'issue 15 first: rodas3, rtol 1e-3': (1e-3, integrator_issue_15_first(1e-3)),
    'now: default method, rtol 1e-3': (1e-3, {}),
    'now: default method, rtol 7e-4': (7e-4, {}),
    'now: default method, rtol 5e-4': (5e-4, {}),
    'now: default method, rtol 3e-4': (3e-4, {}),
}
REFERENCE = (1e-5, {})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--beats', type=int, default=1000)
    ap.add_argument('--warmup', type=int, default=50)
    args = ap.parse_args(argv)
    specs = protocol_specs(args.beats, args.warmup, seed=1)
    run_one(protocol_specs(10, 10, seed=1)[0])          # load the compiled kernel
    names = list(SETTINGS) + ['reference']
    results = {n: [] for n in names}
    cpu = {n: 0.0 for n in names}
    for spec in specs:                                  # interleaved: every setting, run by run
        for n in names:
            rtol, solver = SETTINGS.get(n, REFERENCE)
            c0 = time.process_time()
            results[n].append(run_one(dataclasses.replace(spec, rtol=rtol), solver=solver))
            cpu[n] += time.process_time() - c0
        print(f'  {spec.name} done', file=sys.stderr, flush=True)
    ref = results['reference']
    ref_vci = assemble(ref)['vci']
    beats = sum(s.beats + s.warmup for s in specs)
    print(f'{len(specs)} runs x ({args.warmup} + {args.beats}) beats; reference: default method at rtol {REFERENCE[0]:g}')
    print(f'{"setting":44s} {"max run-mean change":>20s} {"max VCI change / max(1, VCI)":>28s} {"CPU s":>7s} {"beats/CPU-s":>12s}')
    for n in names[:-1]:
        worst_mean = (0.0, '')
        for r, rr in zip(results[n], ref):
            for key in RESULT_KEYS:
                m, m_ref = r.summary[key]['mean'], rr.summary[key]['mean']
                d = abs(m / m_ref - 1.0) * 100.0 if m_ref else 0.0
                worst_mean = max(worst_mean, (d, f'{key} {r.spec.name}'))
        vci = assemble(results[n])['vci']
        worst_vci = (0.0, '')
        for key in RESULT_KEYS:
            for g in EXERCISE_GRADES:
                a, b = vci[key][g], ref_vci[key][g]
                if math.isfinite(a) and math.isfinite(b):    # relative to max(1, VCI), as docs/recording.md
                    worst_vci = max(worst_vci, (abs(a - b) / max(1.0, abs(b)), f'{key} {g} MET'))
        print(f'{n:44s} {worst_mean[0]:9.3f} % {worst_mean[1]:>22s}  {worst_vci[0]:6.3f} {worst_vci[1]:>18s} '
              f'{cpu[n]:7.1f} {beats / cpu[n]:12.0f}')
    print(f'{"reference":44s} {"":>20s} {"":>15s} {cpu["reference"]:7.1f} {beats / cpu["reference"]:12.0f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
