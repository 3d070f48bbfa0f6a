"""Score card of a closed-loop run: what the circulation did, from the patient's beat metrics.

Pure numpy, no ROS: the scenario runner collects ``BeatMetrics`` messages into a ``BeatLog``
and scores it here; tests score synthetic beat logs.

Every average is a time average over the scored window (beats weighted by their duration rr):
    mean_t(x) = sum(rr_k * x_k) / sum(rr_k)
so the averaged CO is the volume pumped per minute, and a run of fast beats does not count
more than a run of slow ones. "Time above a P_pvn limit" sums the durations of the beats whose
mean P_pvn exceeds the limit. HR statistics are across beats of the instantaneous rate 60/rr
(mean, SD, min, max), as in the paper's tables; with irregular AF beats their mean lies above
the mean ventricular rate 60 N / T (beats per minute), which is reported beside them.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# The BeatMetrics fields a score card needs.
BEAT_FIELDS = ('t_start_s', 'rr_s', 'heart_rate_bpm', 'mean_heart_rate_bpm', 'met',
               'p_pvn_mean', 'p_sas_mean', 'co', 'p_sas_syst', 'p_sas_dias')


@dataclass
class BeatLog:
    """Columns of beat metrics, appended one beat at a time (any object with BEAT_FIELDS)."""
    columns: dict[str, list[float]] = field(
        default_factory=lambda: {name: [] for name in BEAT_FIELDS})

    def append(self, beat) -> None:
        for name in BEAT_FIELDS:
            self.columns[name].append(float(getattr(beat, name)))

    def __len__(self) -> int:
        return len(self.columns['rr_s'])

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(values, dtype=float) for name, values in self.columns.items()}


def _time_mean(x: np.ndarray, rr: np.ndarray) -> float:
    return float(np.sum(rr * x) / np.sum(rr))


def _window(beats: dict[str, np.ndarray], t_from_s: float, t_to_s: float) -> dict[str, np.ndarray]:
    """Beats that lie entirely inside [t_from_s, t_to_s]."""
    t_end = beats['t_start_s'] + beats['rr_s']
    keep = (beats['t_start_s'] >= t_from_s - 1e-9) & (t_end <= t_to_s + 1e-9)
    return {name: values[keep] for name, values in beats.items()}


def summarize(beats: dict[str, np.ndarray], pvn_limits_mmhg: list[float]) -> dict:
    """Score card numbers of one set of beats (see module docstring for definitions)."""
    rr = beats['rr_s']
    if rr.size == 0:
        raise ValueError('no complete beat in the scored window')
    duration = float(np.sum(rr))
    hr = beats['heart_rate_bpm']
    above = []
    for limit in pvn_limits_mmhg:
        seconds = float(np.sum(rr[beats['p_pvn_mean'] > limit]))
        above.append({'limit_mmhg': float(limit), 'seconds': seconds,
                      'percent': 100.0 * seconds / duration})
    return {
        'beats': int(rr.size),
        'duration_s': duration,
        'P_pvn_mmhg': _time_mean(beats['p_pvn_mean'], rr),
        'P_pvn_max_beat_mmhg': float(np.max(beats['p_pvn_mean'])),
        'MAP_mmhg': _time_mean(beats['p_sas_mean'], rr),
        'CO_l_min': _time_mean(beats['co'], rr),
        'time_above_pvn_limit': above,
        'HR_bpm': {'mean': float(np.mean(hr)), 'sd': float(np.std(hr, ddof=1)) if hr.size > 1 else 0.0,
                   'min': float(np.min(hr)), 'max': float(np.max(hr)),
                   'beats_per_min': 60.0 * rr.size / duration},
    }


def score_run(beats: dict[str, np.ndarray], steps: list[dict], pvn_limits_mmhg: list[float],
              skip_s: float = 0.0) -> dict:
    """Whole-run card (after skip_s) plus one card per protocol step.

    ``steps`` are the protocol steps (met, duration_s, ramp_s), played back to back from t = 0.
    """
    t_total = float(sum(step['duration_s'] for step in steps))
    card = summarize(_window(beats, skip_s, t_total), pvn_limits_mmhg)
    per_step = []
    t0 = 0.0
    for i, step in enumerate(steps):
        t1 = t0 + step['duration_s']
        window = _window(beats, max(t0, skip_s), t1)
        if window['rr_s'].size:
            s = summarize(window, pvn_limits_mmhg)
            per_step.append({'step': i + 1, 'met': step['met'], 't_start_s': t0, 't_end_s': t1,
                             'beats': s['beats'], 'HR_mean_bpm': s['HR_bpm']['mean'],
                             'P_pvn_mmhg': s['P_pvn_mmhg'], 'MAP_mmhg': s['MAP_mmhg'],
                             'CO_l_min': s['CO_l_min'],
                             'met_mean': _time_mean(window['met'], window['rr_s'])})
        t0 = t1
    card['steps'] = per_step
    return card


def _fmt(value: float, digits: int = 2) -> str:
    return 'n/a' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


def format_card(runs: dict[str, dict], title: str) -> str:
    """Side-by-side text table of the runs (keys = column labels, e.g. controlled/uncontrolled).

    Each run is a dict with 'score' (from score_run) and optionally 'achieved_rtf'.
    """
    labels = list(runs)
    cards = [runs[label]['score'] for label in labels]
    rows: list[tuple[str, list[str]]] = []

    def row(name: str, values: list, digits: int = 2) -> None:
        rows.append((name, [_fmt(v, digits) for v in values]))

    row('time-averaged P_pvn [mmHg]', [c['P_pvn_mmhg'] for c in cards])
    row('highest beat P_pvn [mmHg]', [c['P_pvn_max_beat_mmhg'] for c in cards])
    row('MAP = mean P_sas [mmHg]', [c['MAP_mmhg'] for c in cards])
    row('CO [l/min]', [c['CO_l_min'] for c in cards])
    for i, limit in enumerate(cards[0]['time_above_pvn_limit']):
        cells = [c['time_above_pvn_limit'][i] for c in cards]
        rows.append((f'time P_pvn > {limit["limit_mmhg"]:g} mmHg [s (%)]',
                     [f'{a["seconds"]:.1f} ({a["percent"]:.1f}%)' for a in cells]))
    for stat in ('mean', 'sd', 'min', 'max'):
        row(f'HR {stat.upper() if stat == "sd" else stat} [bpm]',
            [c['HR_bpm'][stat] for c in cards], 1)
    row('beats per minute (60 N / T)', [c['HR_bpm']['beats_per_min'] for c in cards], 1)
    row('beats', [c['beats'] for c in cards], 0)
    row('scored time [s]', [c['duration_s'] for c in cards], 1)
    row('simulated / wall time [x]', [runs[label].get('achieved_rtf') for label in labels], 1)
    row('largest loop lag [s simulated]', [runs[label].get('max_lag_s') for label in labels], 1)

    width = max(len(name) for name, _ in rows) + 2
    col = max(14, *(len(v) + 2 for _, values in rows for v in values))
    lines = [title, ' ' * width + ''.join(f'{label:>{col}}' for label in labels)]
    lines += [f'{name:<{width}}' + ''.join(f'{v:>{col}}' for v in values) for name, values in rows]

    lines += ['', 'per step: HR mean [bpm] / P_pvn [mmHg] / CO [l/min] / MAP [mmHg]   ('
              + ' | '.join(labels) + ')']
    for i, step in enumerate(cards[0]['steps']):
        cells = []
        for card in cards:
            s = card['steps'][i] if i < len(card['steps']) else None
            cells.append('n/a' if s is None else
                         f'{s["HR_mean_bpm"]:6.1f} / {s["P_pvn_mmhg"]:5.2f} / {s["CO_l_min"]:5.2f}'
                         f' / {s["MAP_mmhg"]:6.1f}')
        lines.append(f'  step {step["step"]} MET {step["met"]:g} '
                     f'[{step["t_start_s"]:g}-{step["t_end_s"]:g} s]: ' + '  |  '.join(cells))
    return '\n'.join(lines)


def write_timeline(path: Path, logs: dict, skip_s: float, duration_s: float,
                   steps_at_s: dict | None = None, title: str = '') -> Path:
    """The analyze timeline figure with every run on the same axes (controlled vs uncontrolled):
    ``logs`` = {label: BeatLog}; the scored window shaded; protocol steps (sim time each
    set_exercise was requested, of the first run) marked."""
    from af_hemo_ros.analysis.timeline import Timeline, plot_timelines
    timelines = []
    for label, log in logs.items():
        if not len(log):
            continue
        b = log.arrays()
        t_end = b['t_start_s'] + b['rr_s']
        timelines.append(Timeline.from_columns(label, t_end, b))
    if not timelines:
        raise ValueError('no beats to plot')
    timelines[0].steady = [(skip_s, duration_s, 'scored')]
    first = next(iter(logs))
    timelines[0].events = [(t, 'step', '') for t in (steps_at_s or {}).get(first, [])]
    return plot_timelines(timelines, path, title)


def write_json(path: Path, card: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(card, indent=2, sort_keys=False) + '\n')
