"""Wall time and per-core throughput of the full study protocol (12 runs), as `af-hemo study` runs it.

    .venv/bin/python benchmarks/bench_study.py [--beats 5000] [--jobs 2] [--rtol R] [--repeat 1]
    .venv/bin/python benchmarks/bench_study.py --compare-before [--beats 1000]

Prints, per repetition, the wall time, the simulated beats per second and the slowest run,
then the median. With --jobs 1 the runs happen in this process, and the beats per CPU-second
printed are the per-core throughput (robust when the machine is shared; wall time is not).
--compare-before runs the 12 runs three times in turn, run by run: in this process with today's
integrator at the study's rtol and with issue 15's first integrator at the rtol the study then
used (3e-4), and in a child process with the integrator before issue 15
(RODAS4, leaflet stops only clamped, rtol 3e-4, numba's atomic reference counts: as the study ran
then), and prints beats per CPU-second of each (steady-state searches included), their ratios, and the ratio to the issue's quoted baseline (12 x 5,050 beats in 37-43 s on 2 cores,
i.e. about 700-800 beats/s per core). The machine may be shared: compare ratios within one
invocation.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from af_hemo_ros.analysis.protocol import assemble, protocol_specs, write_outputs
from af_hemo_ros.analysis.runner import DEFAULT_WARMUP_BEATS, STUDY_RTOL, default_jobs, run_many, run_one
from af_hemo_ros.model.simulator import integrator_before_issue_15, integrator_issue_15_first

# issue 15's figure for the study before its work, per core: 12 x 5,050 beats in 37-43 s on 2 cores
ISSUE_BASELINE_BEATS_PER_CORE_S = (12 * 5050 / 43.0 / 2, 12 * 5050 / 37.0 / 2)
BEFORE_ISSUE_15 = (3e-4, integrator_before_issue_15(3e-4))
ISSUE_15_FIRST = (3e-4, integrator_issue_15_first(3e-4))     # as the study ran until the step-control change


def _baseline_text(per_core: float) -> str:
    lo, hi = ISSUE_BASELINE_BEATS_PER_CORE_S
    return (f'{per_core / hi:.2f}-{per_core / lo:.2f}x the issue\'s quoted baseline '
            f'({lo:.0f}-{hi:.0f} beats/s per core)')


def _timed_run(spec, rtol, solver) -> float:
    c0 = time.process_time()
    run_one(dataclasses.replace(spec, rtol=rtol), solver=solver)
    return time.process_time() - c0


def _child_before(beats: int, warmup: int, index: int) -> int:
    """One protocol run with the integrator before issue 15, in a process with numba's atomic
    reference counts (as it ran then); prints its CPU seconds."""
    from af_hemo_ros.model.refcounts import plain_refcounts
    assert not plain_refcounts()
    run_one(protocol_specs(10, 10, seed=1)[0])          # load the compiled kernel
    print(_timed_run(protocol_specs(beats, warmup, seed=1)[index], *BEFORE_ISSUE_15))
    return 0


def compare_before(args) -> int:
    from af_hemo_ros.model.refcounts import plain_refcounts
    specs = protocol_specs(args.beats, args.warmup, seed=1, rtol=args.rtol)
    run_one(protocol_specs(10, 10, seed=1)[0])          # load the compiled kernel
    total = sum(s.beats + s.warmup for s in specs)
    rtol_now = args.rtol if args.rtol is not None else STUDY_RTOL
    now = f'now (default integrator, rtol {rtol_now:g}, plain refcounts{"" if plain_refcounts() else " NOT active"})'
    first = f'issue 15 first (rodas3, no predictive step control, rtol {ISSUE_15_FIRST[0]:g}, plain refcounts)'
    before = f'before issue 15 (rodas4, stops clamped, rtol {BEFORE_ISSUE_15[0]:g}, atomic refcounts)'
    cpu = {now: 0.0, first: 0.0, before: 0.0}
    env = dict(os.environ, AF_HEMO_ATOMIC_REFCOUNTS='1')
    for i, spec in enumerate(specs):       # in turn, run by run; the old path in a child process
        cpu[now] += _timed_run(spec, rtol_now, {})
        cpu[first] += _timed_run(spec, *ISSUE_15_FIRST)
        out = subprocess.run([sys.executable, __file__, '--child-before', str(args.beats), str(args.warmup),
                              str(i)], env=env, check=True, capture_output=True, text=True).stdout
        cpu[before] += float(out.splitlines()[-1])
        print(f'  {spec.name}: ' + ', '.join(f'{c:.1f}' for c in cpu.values()) + ' s CPU so far',
              file=sys.stderr, flush=True)
    per_core = {name: total / c for name, c in cpu.items()}
    for name in cpu:
        print(f'{name}: {cpu[name]:.1f} s CPU for 12 runs x ({args.warmup} + {args.beats}) beats -> '
              f'{per_core[name]:.0f} beats/s per core; {_baseline_text(per_core[name])}')
    print(f'per-core throughput, measured in turn in this run: now / issue 15 first '
          f'{per_core[now] / per_core[first]:.2f}x, now / before issue 15 {per_core[now] / per_core[before]:.2f}x '
          f'(load average {os.getloadavg()[0]:.1f})')
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 4 and argv[0] == '--child-before':
        return _child_before(*(int(a) for a in argv[1:]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--beats', type=int, default=5000)
    ap.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS)
    ap.add_argument('--jobs', type=int, default=default_jobs())
    ap.add_argument('--rtol', type=float, default=None)
    ap.add_argument('--repeat', type=int, default=1)
    ap.add_argument('--compare-before', action='store_true',
                    help='per-core throughput now and before issue 15, in turn, in this process')
    args = ap.parse_args(argv)
    if args.compare_before:
        return compare_before(args)
    specs = protocol_specs(args.beats, args.warmup, seed=1, rtol=args.rtol)
    total = sum(s.beats + s.warmup for s in specs)
    walls = []
    per_core = []
    for k in range(args.repeat):
        t0 = time.perf_counter()
        c0 = time.process_time()
        results = run_many(specs, args.jobs)
        sim_wall = time.perf_counter() - t0
        sim_cpu = time.process_time() - c0
        with tempfile.TemporaryDirectory() as tmp:
            write_outputs(pathlib.Path(tmp), assemble(results), results, {})
        wall = time.perf_counter() - t0
        walls.append(wall)
        slowest = max(results, key=lambda r: r.wall_s)
        print(f'run {k + 1}: {wall:.1f} s wall ({sim_wall:.1f} s simulating, {wall - sim_wall:.1f} s '
              f'tables+figures), {total / sim_wall:.0f} beats/s on {args.jobs} process(es) = '
              f'{total / sim_wall / args.jobs:.0f} beats/s per process; slowest run {slowest.spec.name} '
              f'{slowest.wall_s:.1f} s; sum of run times {sum(r.wall_s for r in results):.1f} s')
        if args.jobs == 1:
            per_core.append(total / sim_cpu)
            print(f'       {sim_cpu:.1f} s CPU in this process -> {total / sim_cpu:.0f} beats per CPU-second '
                  f'(per-core throughput; {_baseline_text(total / sim_cpu)})')
    print(f'median wall time: {statistics.median(walls):.1f} s for 12 runs x ({args.warmup} + {args.beats}) '
          f'beats, rtol={args.rtol if args.rtol is not None else STUDY_RTOL:g}, jobs={args.jobs}')
    if per_core:
        print(f'median per-core throughput: {statistics.median(per_core):.0f} beats per CPU-second')
    return 0


if __name__ == '__main__':
    sys.exit(main())
