"""Wall time of the full study protocol (12 runs), as `af-hemo study` runs it.

    .venv/bin/python benchmarks/bench_study.py [--beats 5000] [--jobs 2] [--rtol R] [--repeat 1]

Prints, per repetition, the wall time, the simulated beats per second and the slowest run,
then the median. With --jobs 1 the runs happen in this process, and the beats per CPU-second
printed are the per-core throughput (robust when the machine is shared; wall time is not).
The machine may be shared: compare ratios within one invocation.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time

from af_hemo_ros.analysis.protocol import assemble, protocol_specs, write_outputs
from af_hemo_ros.analysis.runner import DEFAULT_WARMUP_BEATS, STUDY_RTOL, default_jobs, run_many


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--beats', type=int, default=5000)
    ap.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS)
    ap.add_argument('--jobs', type=int, default=default_jobs())
    ap.add_argument('--rtol', type=float, default=None)
    ap.add_argument('--repeat', type=int, default=1)
    args = ap.parse_args(argv)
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
            write_outputs(__import__('pathlib').Path(tmp), assemble(results), results, {})
        wall = time.perf_counter() - t0
        walls.append(wall)
        slowest = max(results, key=lambda r: r.wall_s)
        print(f'run {k + 1}: {wall:.1f} s wall ({sim_wall:.1f} s simulating, {wall - sim_wall:.1f} s '
              f'tables+figures), {total / sim_wall:.0f} beats/s on {args.jobs} process(es); '
              f'slowest run {slowest.spec.name} {slowest.wall_s:.1f} s; '
              f'sum of run times {sum(r.wall_s for r in results):.1f} s')
        if args.jobs == 1:
            per_core.append(total / sim_cpu)
            print(f'       {sim_cpu:.1f} s CPU in this process -> {total / sim_cpu:.0f} beats per CPU-second '
                  '(per-core throughput)')
    print(f'median wall time: {statistics.median(walls):.1f} s for 12 runs x ({args.warmup} + {args.beats}) '
          f'beats, rtol={args.rtol if args.rtol is not None else STUDY_RTOL:g}, jobs={args.jobs}')
    if per_core:
        print(f'median per-core throughput: {statistics.median(per_core):.0f} beats per CPU-second')
    return 0


if __name__ == '__main__':
    sys.exit(main())
