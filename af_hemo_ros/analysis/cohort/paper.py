"""The paper's protocol per patient: its own SHR/HHR pair, 8 AF runs, its VCIs.

Patient with resting rate r: SHR series at r - g, HHR at r + g at 1 MET (g =
``paper_pair_half_gap_bpm``, 15 bpm: the paper's 70/100 bpm around 85), each + 20/40/60 bpm at
4/6/8 METs, exactly as the study's runs (analysis/runner.py: steady-state start, warm-up,
kept beats, the study's rtol), with the patient's parameters, its AF irregularity cv and its own RR
seed shared by its 8 runs (common random numbers within a patient, as in the study). Its VCIs
come from analysis/vci.py, as the study's.
"""
from __future__ import annotations

import math

from af_hemo_ros.analysis.cohort.patients import Cohort
from af_hemo_ros.analysis.runner import RunSpec, run_one
from af_hemo_ros.analysis.engine import report_progress
from af_hemo_ros.analysis.variables import EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS
from af_hemo_ros.analysis import vci as vci_mod
from af_hemo_ros.model.exercise import exercise_heart_rate

SERIES = ('SHR', 'HHR')


def run_name(patient_id: str, series: str, met: str) -> str:
    return f'{patient_id} {series} {met} MET'


def paper_tasks(cohort: Cohort, beats: int, warmup: int, rtol: float | None) -> list[dict]:
    """One task per patient x run (8 per patient), named '<id> <series> <met> MET'."""
    gap = cohort.population.pair_half_gap_bpm
    tasks = []
    for p in cohort.patients:
        params = cohort.parameter_dict(p)
        for series in SERIES:
            rest = p.resting_hr_bpm + (-gap if series == 'SHR' else gap)
            for met in MET_LEVELS:
                spec = RunSpec(name=run_name(p.id, series, met), rhythm='af', met=float(met),
                               hr_bpm=exercise_heart_rate(rest, float(met)), beats=beats, warmup=warmup,
                               seed=p.rr_seed, rtol=rtol, af_cv=p.af_cv)
                spec.check()
                tasks.append({'key': spec.name, 'patient': p.id, 'series': series, 'met': met,
                              'resting_hr_bpm': p.resting_hr_bpm, 'spec': spec, 'parameters': params})
    return tasks


def run_paper_task(task: dict) -> dict:
    """Simulate one run; the row of the results table (flat: mean_X, sd_X per variable)."""
    import warnings
    from af_hemo_ros.model import Parameters
    from af_hemo_ros.patient.rhythm import af_feasible_hr_range_bpm
    spec = task['spec']
    lo, hi = af_feasible_hr_range_bpm(spec.af_cv)
    # outside lo..hi the RR generator keeps mean and SD by its documented fallback (rhythm.py);
    # the row says so (rr_fallback) instead of a warning per worker
    fallback = not lo <= spec.hr_bpm <= hi
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        res = run_one(spec, progress=report_progress, base=Parameters.from_dict(task['parameters']))
    row = {'patient': task['patient'], 'run': spec.name.split(' ', 1)[1], 'series': task['series'],
           'met': int(task['met']), 'hr_bpm': spec.hr_bpm, 'resting_hr_bpm': task['resting_hr_bpm'],
           'af_cv': spec.af_cv, 'rr_seed': spec.seed, 'beats': spec.beats, 'warmup': spec.warmup,
           'mean_rr_s': res.mean_rr_s, 'steady_state_beats': res.extra['steady_state_beats'],
           'rr_fallback': bool(fallback)}
    for k in RESULT_KEYS:
        row[f'mean_{k}'] = res.summary[k]['mean']
        row[f'sd_{k}'] = res.summary[k]['sd']
    row['wall_s'] = res.wall_s
    return row


def patient_af(rows: list[dict]) -> dict:
    """{'SHR': {met: summary}, 'HHR': ...} of one patient's rows (the shape vci.py takes)."""
    af = {s: {} for s in SERIES}
    for r in rows:
        af[r['series']][str(r['met'])] = {k: {'mean': r[f'mean_{k}'], 'sd': r[f'sd_{k}']} for k in RESULT_KEYS}
    return af


def vci_rows(cohort: Cohort, rows: list[dict]) -> list[dict]:
    """One row per patient x variable x grade: vci, direction, relevant (analysis/vci.py)."""
    by_patient: dict[str, list] = {}
    for r in rows:
        by_patient.setdefault(r['patient'], []).append(r)
    out = []
    for p in cohort.patients:
        af = patient_af(by_patient[p.id])
        values = vci_mod.compute_vci(af)
        dirs = vci_mod.directions(af)
        for var in RESULT_KEYS:
            for g in EXERCISE_GRADES:
                v = values[var][g]
                out.append({'patient': p.id, 'resting_hr_bpm': p.resting_hr_bpm, 'variable': var,
                            'grade_met': int(g), 'vci': v, 'direction': dirs[var][g],
                            'relevant': bool(vci_mod.is_relevant(v))})
    return out


def vci_summary(vrows: list[dict]) -> list[dict]:
    """Per variable x grade across patients: median, quartiles, share relevant (>= 1.15 / <= 0.85)."""
    import numpy as np
    out = []
    for var in RESULT_KEYS:
        for g in EXERCISE_GRADES:
            vals = np.array([r['vci'] for r in vrows if r['variable'] == var and r['grade_met'] == int(g)])
            finite = vals[np.isfinite(vals)]
            n = vals.size
            q = np.percentile(finite, [25, 50, 75]) if finite.size else [math.nan] * 3
            out.append({'variable': var, 'grade_met': int(g), 'patients': int(n),
                        'q25': float(q[0]), 'median': float(q[1]), 'q75': float(q[2]),
                        'pct_high': 100.0 * float(np.sum(finite >= vci_mod.RELEVANT_HIGH)) / n,
                        'pct_low': 100.0 * float(np.sum(finite <= vci_mod.RELEVANT_LOW)) / n})
    return out

