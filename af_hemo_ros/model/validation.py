"""`af-hemo validate`: the four sinus-rhythm cases of Table 2 against the paper.

Each case (1/4/6/8 METs at 70/90/110/130 bpm, constant RR, active atria) starts from the K&S
initial state, runs until run_to_steady_state detects a steady state, then records
MEASURE_BEATS more beats and summarises them with metrics.summarize.
"""
from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

import yaml

from .exercise import exercise_heart_rate, parameters_at_met
from .metrics import RESULT_KEYS, RESULT_UNITS, summarize
from .parameters import Parameters, default_parameters, load_parameters
from .simulator import Simulator, run_to_steady_state

MEASURE_BEATS = 20
# validation and calibration integrate 100x tighter than the real-time default, so that the
# beat-to-beat jitter of the adaptive steps (~1e-4 of a metric at rtol 1e-3) is far below
# the steady-state test and the calibration objective is smooth
VALIDATION_RTOL = 1e-5
SR_LEVELS = (1, 4, 6, 8)
RESTING_HR_BPM = 70.0
# the paper's rest -> 8 METs response in SR (study.md, under Table 2) [% change]
PAPER_TREND_PERCENT = {'P_sas_syst': 43.0, 'P_sas_dias': 19.0, 'CO': 160.0}
TREND_TOLERANCE_PP = 5.0
ENTRY_TOLERANCE_PERCENT = 5.0
GOAL_WITHIN_5 = 60          # issue 11: >= 60 of 64 entries within +/-5 %, none beyond +/-10 %


@lru_cache(maxsize=1)
def table2() -> dict:
    """{'met': [...], 'heart_rate_bpm': [...], 'values': {key: [4 values]}} (paper's Table 2)."""
    ref = resources.files('af_hemo_ros.model') / 'data' / 'table2_sr.yaml'
    return yaml.safe_load(ref.read_text())


def paper_value(key: str, met: int) -> float:
    tab = table2()
    return float(tab['values'][key][tab['met'].index(int(met))])


def simulate_sr(base: Parameters, met: float, resting_bpm: float = RESTING_HR_BPM,
                measure_beats: int = MEASURE_BEATS, **sim_options) -> tuple[dict, int]:
    """Steady-state sinus-rhythm summary at `met` ({key: {mean, sd}}, beats to steady state)."""
    p = parameters_at_met(base, met)
    rr = 60.0 / exercise_heart_rate(resting_bpm, met)
    sim_options.setdefault('rtol', VALIDATION_RTOL)
    sim = Simulator(p, atria_active=True, **sim_options)
    n = run_to_steady_state(sim, rr)
    return summarize(sim.run_beats([rr] * measure_beats)), n


def run_validation(base: Parameters, **sim_options) -> dict:
    """{'sr': {'1': {key: {mean, sd}}, ...}, 'paper': {...}, 'beats_to_steady_state': {...}}."""
    out = {'sr': {}, 'paper': {}, 'beats_to_steady_state': {}}
    for met in SR_LEVELS:
        summary, n = simulate_sr(base, met, **sim_options)
        out['sr'][str(met)] = summary
        out['paper'][str(met)] = {k: paper_value(k, met) for k in RESULT_KEYS}
        out['beats_to_steady_state'][str(met)] = n
    return out


def percent_errors(result: dict) -> dict:
    """{met: {key: 100·(ours/paper - 1)}}."""
    return {met: {k: 100.0 * (result['sr'][met][k]['mean'] / result['paper'][met][k] - 1.0)
                  for k in RESULT_KEYS} for met in result['sr']}


def trend_percent(rest: float, peak: float) -> float:
    """Change from rest to peak exercise [%]."""
    return 100.0 * (peak / rest - 1.0)


def trend_check(result: dict) -> dict:
    """{var: {'ours': %, 'paper': %, 'ok': bool}} of the rest -> 8 METs change of systolic and
    diastolic P_sas and CO, against the paper's +43 / +19 / +160 % (within 5 percentage points)."""
    out = {}
    for k, paper in PAPER_TREND_PERCENT.items():
        ours = trend_percent(result['sr']['1'][k]['mean'], result['sr']['8'][k]['mean'])
        out[k] = {'ours': ours, 'paper': paper, 'ok': abs(ours - paper) <= TREND_TOLERANCE_PP}
    return out


def format_report(result: dict) -> str:
    err = percent_errors(result)
    lines = ['Sinus rhythm, steady state, constant RR (Anselmino et al. 2017, Table 2)', '']
    head = f'{"variable":<11}{"unit":<11}' + ''.join(
        f'{f"{m} MET ({h:g} bpm)":>27}' for m, h in zip(SR_LEVELS, table2()['heart_rate_bpm']))
    lines.append(head)
    lines.append(f'{"":<22}' + ''.join(f'{"ours":>9}{"paper":>9}{"diff%":>9}' for _ in SR_LEVELS))
    worst = 0.0
    n_within = 0
    for k in RESULT_KEYS:
        row = f'{k:<11}{RESULT_UNITS[k]:<11}'
        for m in SR_LEVELS:
            ms = str(m)
            ours = result['sr'][ms][k]['mean']
            paper = result['paper'][ms][k]
            e = err[ms][k]
            worst = max(worst, abs(e))
            n_within += abs(e) <= 5.0
            row += f'{ours:>9.4g}{paper:>9.4g}{e:>+9.1f}'
        lines.append(row)
    total = len(RESULT_KEYS) * len(SR_LEVELS)
    lines.append('')
    lines.append(f'{n_within}/{total} entries within +/-5 %; largest |difference| {worst:.1f} %')
    goal = n_within >= GOAL_WITHIN_5 and worst <= 10.0
    lines.append(f'goal (>= {GOAL_WITHIN_5}/{total} within +/-5 %, none beyond +/-10 %): '
                 f'{"met" if goal else "NOT met"}')
    lines.append('')
    lines.append(f'rest -> 8 METs (paper\'s in-vivo trend check; ours within +/-{TREND_TOLERANCE_PP:g} '
                 'percentage points of the paper):')
    names = {'P_sas_syst': 'systolic P_sas', 'P_sas_dias': 'diastolic P_sas', 'CO': 'cardiac output'}
    for k, t in trend_check(result).items():
        lines.append(f'  {names[k]:<16} ours {t["ours"]:+6.1f} %   paper {t["paper"]:+6.1f} %   '
                     f'{"ok" if t["ok"] else "OFF"} ({t["ours"] - t["paper"]:+.1f} pp)')
    lines.append('beats to steady state: ' + ', '.join(
        f'{m} MET: {result["beats_to_steady_state"][str(m)]}' for m in SR_LEVELS))
    return '\n'.join(lines)


def add_arguments(parser) -> None:
    parser.add_argument('--json', metavar='PATH', help='also write the results as JSON')
    parser.add_argument('--params', metavar='YAML', help='parameter file (default: the shipped calibrated set)')


def run(args) -> int:
    base = load_parameters(args.params) if args.params else default_parameters()
    if args.json:
        target = Path(args.json)
        if target.parent and not target.parent.exists():
            raise FileNotFoundError(f'directory does not exist: {target.parent}')
    result = run_validation(base)
    print(format_report(result))
    if args.json:
        Path(args.json).write_text(json.dumps(
            {'sr': result['sr'], 'paper': result['paper'],
             'beats_to_steady_state': result['beats_to_steady_state'],
             'percent_errors': percent_errors(result), 'trend_rest_to_8_met_percent': trend_check(result)},
            indent=2))
        print(f'wrote {args.json}')
    return 0
