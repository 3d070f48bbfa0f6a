"""Throughput of cohort runs on the Dask engine: beats/s per core and scaling with workers.

    .venv/bin/python benchmarks/bench_cohort.py [--patients 4] [--beats 300] [--workers 1,2]
                                                [--scheduler-workers 2,3] [--repeat 1]

Workload: the paper protocol (8 AF runs) for every patient of a cohort drawn with seed 1, as
``af-hemo cohort run`` runs it (analysis/cohort/paper.py), without the journal. Beats counted
= warm-up + kept beats of every run (each run's steady-state search is in the time, not in
the count). Every configuration runs the same tasks on workers that are already started and
warm (numba kernels loaded), so cluster start-up is not in the figures. Besides wall time it
prints the share of worker time spent in tasks (the engine's own efficiency) and beats per
CPU-second of the tasks (per-core speed, unaffected by other jobs on a shared machine):

1. ``inline``: one process, no Dask (``--jobs 1``): beats/s of one core;
2. an embedded LocalCluster with 1, 2, ... workers (``--workers``): speed-up and parallel
   efficiency = (T_1 / T_n) / n against the 1-worker cluster;
3. ``dask scheduler`` + n ``dask worker`` processes on 127.0.0.1 (``--scheduler-workers``),
   reached with ``--scheduler tcp://...``: the path of an external cluster.

The machine may be shared with other jobs: compare ratios within one invocation (the load
average is printed), and use --repeat for medians.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from af_hemo_ros.analysis.cohort.make import make_cohort
from af_hemo_ros.analysis.cohort.paper import paper_tasks, run_paper_task
from af_hemo_ros.analysis.cohort.population import load_population
from af_hemo_ros.analysis.engine import Engine
from af_hemo_ros.model import default_parameters
from bench_study import ISSUE_BASELINE_BEATS_PER_CORE_S      # (this script's directory is on sys.path)


def _warm(_=None) -> int:
    """Load the model's kernels in a worker (one short beat)."""
    import numpy as np
    from af_hemo_ros.model import Simulator, default_parameters
    Simulator(default_parameters()).run_beats(np.full(1, 0.8))
    return os.getpid()


def _measured_task(task: dict) -> tuple[float, float]:
    """Run one task; (its wall time, its CPU time) in the worker [s]."""
    w0, c0 = time.perf_counter(), time.process_time()
    run_paper_task(task)
    return time.perf_counter() - w0, time.process_time() - c0


def timed(engine: Engine, tasks: list[dict]) -> tuple[float, float, float]:
    """(wall time of the whole map, sum of the tasks' wall times, sum of their CPU times) [s]."""
    if engine.client is not None:
        engine.client.run(_warm)
    else:
        _warm()
    t0 = time.perf_counter()
    per_task = engine.map(_measured_task, tasks, weights=[t['spec'].beats + t['spec'].warmup for t in tasks])
    return time.perf_counter() - t0, sum(w for w, _ in per_task), sum(c for _, c in per_task)


def external_cluster(n_workers: int, directory: Path):
    """Start dask scheduler + n dask worker processes on 127.0.0.1; returns (address, procs)."""
    sched_file = directory / f'scheduler-{n_workers}.json'
    log = open(directory / 'dask.log', 'ab')
    procs = [subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host',
                               '127.0.0.1', '--port', '0', '--no-dashboard', '--scheduler-file',
                               str(sched_file)], stdout=log, stderr=log)]
    deadline = time.monotonic() + 120
    while not (sched_file.exists() and sched_file.stat().st_size > 0):
        if time.monotonic() > deadline or procs[0].poll() is not None:
            raise RuntimeError('dask scheduler did not start (see dask.log)')
        time.sleep(0.05)
    address = json.loads(sched_file.read_text())['address']
    for k in range(n_workers):
        procs.append(subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_worker', address,
                                       '--nthreads', '1', '--host', '127.0.0.1', '--no-dashboard',
                                       '--name', f'w{k}', '--local-directory', str(directory)],
                                      stdout=log, stderr=log))
    from distributed import Client
    with Client(address, timeout=120) as client:
        client.wait_for_workers(n_workers, timeout=120)
    return address, procs


def stop(procs) -> None:
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--patients', type=int, default=4)
    ap.add_argument('--beats', type=int, default=300)
    ap.add_argument('--warmup', type=int, default=50)
    ap.add_argument('--workers', default='1,2', help='LocalCluster sizes (comma-separated)')
    ap.add_argument('--scheduler-workers', default='2,3',
                    help='worker processes behind an explicit dask scheduler (comma-separated; '
                         'empty: skip)')
    ap.add_argument('--repeat', type=int, default=1)
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.workers.split(',') if x]
    ext_sizes = [int(x) for x in args.scheduler_workers.split(',') if x]

    with Engine(jobs=1) as engine:
        cohort = make_cohort(load_population(), args.patients, 1, default_parameters().to_dict(), engine)
    tasks = paper_tasks(cohort, args.beats, args.warmup, None)
    beats = sum(t['spec'].beats + t['spec'].warmup for t in tasks)
    print(f'workload: {args.patients} patients x 8 runs x ({args.warmup} + {args.beats}) beats = '
          f'{beats} beats; {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f} at start',
          flush=True)

    results: dict[str, list[float]] = {}

    def record(label: str, engine: Engine) -> None:
        wall, busy, cpu = timed(engine, tasks)
        results.setdefault(label, []).append((wall, busy, cpu))
        print(f'  {label}: {wall:.1f} s wall, tasks {busy:.1f} s wall / {cpu:.1f} s CPU '
              f'(load average {os.getloadavg()[0]:.1f})', flush=True)

    for _ in range(args.repeat):
        with Engine(jobs=1) as engine:
            record('inline (1 process, no Dask)', engine)
        for n in sizes:
            # an explicit LocalCluster: Engine(jobs=1) alone would run inline
            from distributed import LocalCluster
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                              dashboard_address='127.0.0.1:0', silence_logs=40) as cluster:
                with Engine(jobs=1, scheduler=cluster.scheduler_address) as engine:
                    record(f'LocalCluster, {n} worker(s)', engine)
        with tempfile.TemporaryDirectory() as tmp:
            for n in ext_sizes:
                address, procs = external_cluster(n, Path(tmp))
                try:
                    with Engine(jobs=1, scheduler=address) as engine:
                        record(f'dask scheduler + {n} dask worker(s)', engine)
                finally:
                    stop(procs)

    median = lambda xs: statistics.median(xs)
    base = median([w for w, _, _ in results.get('LocalCluster, 1 worker(s)', [(float('nan'),) * 3])])
    print(f'{"configuration":<36} {"wall [s]":>8} {"beats/s":>8} {"speed-up":>8} {"efficiency":>10} '
          f'{"busy":>6} {"beats/CPU-s":>11}')
    for label, runs in results.items():
        wall = median([w for w, _, _ in runs])
        busy = median([b / w for w, b, _ in runs])
        cpu = median([c for _, _, c in runs])
        n = 1 if label.startswith('inline') else int(label.split(',')[-1].split()[0]) \
            if label.startswith('LocalCluster') else int(label.split('+ ')[1].split()[0])
        speedup = base / wall
        print(f'{label:<36} {wall:8.1f} {beats / wall:8.0f} {speedup:8.2f} {100 * speedup / n:9.0f}% '
              f'{100 * busy / n:5.0f}% {beats / cpu:11.0f}')
    print(f'(median of {args.repeat}; speed-up and efficiency = (T_1 / T_n) / n against the 1-worker '
          'LocalCluster; busy = share of the n workers\' time spent inside tasks (what the engine '
          'controls: dispatch gaps and stragglers lower it); beats/CPU-s = beats per second of CPU '
          'the tasks got, i.e. per core, independent of other jobs on the machine; '
          f'load average {os.getloadavg()[0]:.1f} at the end)')
    per_core = median([beats / c for runs in results.values() for _, _, c in runs])
    lo, hi = ISSUE_BASELINE_BEATS_PER_CORE_S
    print(f'per core (median over all configurations): {per_core:.0f} beats per CPU-second = '
          f'{per_core / hi:.2f}-{per_core / lo:.2f}x the per-core study throughput quoted as the baseline '
          f'in issue 15 ({lo:.0f}-{hi:.0f} beats/s per core: 12 x 5,050 beats in 37-43 s on 2 cores); '
          'benchmarks/bench_study.py --compare-before measures the old integrator in the same run')
    return 0


if __name__ == '__main__':
    sys.exit(main())
