"""Run a cohort's tasks on the engine with a resumable journal, then write tables and figures.

Used by ``af-hemo cohort run`` for both protocols: the paper's (here, ROS-free) and a
closed-loop scenario per patient (controllers/cohort_scenario.py builds those tasks).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from af_hemo_ros.analysis.cohort import figures, paper
from af_hemo_ros.analysis.cohort.patients import Cohort
from af_hemo_ros.analysis.cohort.store import Journal, write_table
from af_hemo_ros.analysis.engine import Engine
from af_hemo_ros.analysis.progress import ProgressBar
from af_hemo_ros.analysis.tables import Table
from af_hemo_ros.analysis.variables import BY_KEY

RUNS_FILE = 'runs.parquet'
VCI_FILE = 'vci.parquet'


def run_journaled(tasks: list[dict], fn: Callable[[dict], dict], journal: Journal, engine: Engine,
                  beats_of: Callable[[dict], int], quiet: bool = False, label: str = 'cohort') -> list[dict]:
    """Rows of every task (task order); tasks already in the journal are not run again."""
    todo = [t for t in tasks if t['key'] not in journal.rows]
    total = sum(beats_of(t) for t in tasks)
    bar = None if quiet else ProgressBar(total, label=label, unit='beats')
    if bar is not None:
        bar.update(total - sum(beats_of(t) for t in todo),
                   note=f'{len(tasks) - len(todo)} runs already done' if len(todo) < len(tasks) else '')
    try:
        engine.map(fn, todo, weights=[beats_of(t) for t in todo],
                   progress=bar.update if bar is not None else None,
                   on_result=lambda i, row: journal.append(todo[i]['key'], row),
                   name=lambda t: t['key'])
        if bar is not None:      # progress events may trail the last result: all is done now
            bar.update(bar.total - bar.done)
    finally:
        if bar is not None:
            bar.close()
    return [journal.rows[t['key']] for t in tasks]


def paper_run_info(cohort: Cohort, beats: int, warmup: int, rtol) -> dict:
    return {'protocol': 'paper', 'cohort_sha256': cohort.digest(), 'beats': beats, 'warmup': warmup,
            'rtol': rtol}


def vci_summary_table(summary: list[dict], n_patients: int) -> Table:
    header = ['variable', 'grade', 'median', 'IQR', 'VCI >= 1.15', 'VCI <= 0.85']
    csv_header = ['variable', 'grade_met', 'patients', 'q25', 'median', 'q75', 'pct_high', 'pct_low']
    rows, csv_rows = [], []
    for s in summary:
        rows.append([BY_KEY[s['variable']].label, f'{s["grade_met"]} METs', f'{s["median"]:.2f}',
                     f'{s["q25"]:.2f}-{s["q75"]:.2f}', f'{s["pct_high"]:.0f} %', f'{s["pct_low"]:.0f} %'])
        csv_rows.append([s[c] for c in csv_header])
    return Table(f'VCI across {n_patients} patients (paper protocol per patient)', header, rows,
                 csv_header, csv_rows,
                 ['share of patients with a relevant VCI on each side (the paper: >= 1.15 or <= 0.85)'])


def run_paper_cohort(cohort: Cohort, out_dir: Path, beats: int, warmup: int, rtol, engine: Engine,
                     quiet: bool = False) -> dict:
    tasks = paper.paper_tasks(cohort, beats, warmup, rtol)
    # the journal first: a directory holding another run is refused before any worker starts
    with Journal(out_dir, paper_run_info(cohort, beats, warmup, rtol)) as journal, engine:
        workers = engine.workers()
        already = sum(t['key'] in journal.rows for t in tasks)
        rows = run_journaled(tasks, paper.run_paper_task, journal, engine,
                             lambda t: t['spec'].beats + t['spec'].warmup, quiet, 'cohort paper')
    vrows = paper.vci_rows(cohort, rows)
    summary = paper.vci_summary(vrows)
    written = [write_table(rows, out_dir / RUNS_FILE), write_table(vrows, out_dir / VCI_FILE)]
    table = vci_summary_table(summary, len(cohort.patients))
    written += table.write(out_dir, 'vci_summary')
    written.append(figures.vci_distributions(vrows, out_dir / 'cohort_vci.png',
                                             f'paper protocol, {beats} beats per run'))
    return {'rows': rows, 'vci_rows': vrows, 'table': table, 'written': written,
            'tasks': len(tasks), 'resumed': already, 'workers': workers}
