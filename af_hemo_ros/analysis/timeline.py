"""The session timeline figure (PNG): HR, MET, BP systolic/diastolic, CO and P_pvn against time,
steady segments shaded, ramps hatched, events marked. ROS-free (matplotlib, Agg).

Used by ``af-hemo analyze`` (one figure per recorded patient) and by the scenario score cards
(controlled and uncontrolled on the same axes). Several timelines on one figure share the time
axis; shading and events are drawn for the first one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

ROLLING_BEATS = 10          # the HR panel's line: mean rate of the last 10 beats (60 / mean RR)
COLORS = ('tab:blue', 'tab:red', 'tab:green', 'tab:purple')


@dataclass
class Timeline:
    """Per-beat series of one session; times [s] are beat ends on a common axis."""
    label: str
    t_s: np.ndarray
    heart_rate_bpm: np.ndarray
    rr_s: np.ndarray
    target_bpm: np.ndarray
    met: np.ndarray
    p_sas_syst: np.ndarray
    p_sas_dias: np.ndarray
    co: np.ndarray
    p_pvn_mean: np.ndarray
    steady: list = field(default_factory=list)    # (t0, t1, label) shaded
    ramps: list = field(default_factory=list)     # (t0, t1, label) hatched
    events: list = field(default_factory=list)    # (t, kind, message)

    @classmethod
    def from_columns(cls, label: str, t_s, columns: dict, rows=None, **extra) -> 'Timeline':
        """From BeatMetrics columns (field -> sequence); ``rows`` selects and orders beats."""
        rows = range(len(t_s)) if rows is None else rows
        pick = lambda name: np.asarray([columns[name][i] for i in rows], dtype=float)  # noqa: E731
        return cls(label, np.asarray([t_s[i] for i in rows], dtype=float), pick('heart_rate_bpm'),
                   pick('rr_s'), pick('mean_heart_rate_bpm'), pick('met'), pick('p_sas_syst'),
                   pick('p_sas_dias'), pick('co'), pick('p_pvn_mean'), **extra)


def rolling_rate_bpm(rr_s: np.ndarray, beats: int = ROLLING_BEATS) -> np.ndarray:
    """60 / mean RR over the last ``beats`` beats (fewer at the start)."""
    csum = np.concatenate([[0.0], np.cumsum(rr_s)])
    idx = np.arange(1, len(rr_s) + 1)
    lo = np.maximum(0, idx - beats)
    return 60.0 * (idx - lo) / (csum[idx] - csum[lo])


def plot_timelines(timelines: list[Timeline], path, title: str = '') -> Path:
    """Write the timeline figure to ``path`` (PNG)."""
    if not timelines:
        raise ValueError('no timeline to plot')
    fig = Figure(figsize=(12, 11), constrained_layout=True)
    axes = fig.subplots(5, 1, sharex=True, gridspec_kw={'height_ratios': [2, 1, 2, 1.3, 1.3]})
    ax_hr, ax_met, ax_bp, ax_co, ax_pvn = axes
    several = len(timelines) > 1
    for k, tl in enumerate(timelines):
        color = COLORS[k % len(COLORS)]
        name = f'{tl.label}: ' if several else ''
        ax_hr.plot(tl.t_s, tl.heart_rate_bpm, '.', ms=2.5, color=color, alpha=0.35,
                   label=f'{name}beat HR')
        ax_hr.plot(tl.t_s, rolling_rate_bpm(tl.rr_s), '-', lw=1.6, color=color,
                   label=f'{name}mean of {ROLLING_BEATS} beats')
        ax_hr.plot(tl.t_s, tl.target_bpm, '--', lw=1.0, color=color, alpha=0.8, label=f'{name}target mean')
        ax_met.step(tl.t_s, tl.met, where='post', color=color, label=tl.label if several else None)
        ax_bp.plot(tl.t_s, tl.p_sas_syst, '-', lw=1.0, color=color, label=f'{name}systolic')
        ax_bp.plot(tl.t_s, tl.p_sas_dias, '-', lw=1.0, color=color, alpha=0.55, label=f'{name}diastolic')
        ax_co.plot(tl.t_s, tl.co, '-', lw=1.0, color=color)
        ax_pvn.plot(tl.t_s, tl.p_pvn_mean, '-', lw=1.0, color=color)
    first = timelines[0]
    for ax in axes:
        for t0, t1, _ in first.steady:
            ax.axvspan(t0, t1, color='tab:green', alpha=0.08, lw=0)
        for t0, t1, _ in first.ramps:
            ax.axvspan(t0, t1, facecolor='none', edgecolor='tab:orange', hatch='//', alpha=0.35, lw=0)
        for t, _kind, _msg in first.events:
            ax.axvline(t, color='0.45', lw=0.7, ls=':')
    top = ax_hr.get_ylim()[1]
    for t, kind, _msg in first.events:
        ax_hr.annotate(kind, (t, top), xytext=(2, -2), textcoords='offset points', rotation=90,
                       va='top', ha='left', fontsize=7, color='0.3')
    for t0, t1, text in first.steady:
        ax_met.annotate(text, ((t0 + t1) / 2, 1.0), xycoords=('data', 'axes fraction'), ha='center',
                        va='top', fontsize=7, color='tab:green')
    ax_hr.set_ylabel('HR [bpm]')
    ax_hr.legend(fontsize=7, ncol=3 if several else 3, loc='lower right')
    ax_met.set_ylabel('MET')
    if several:
        ax_met.legend(fontsize=8, loc='upper left')
    ax_bp.set_ylabel('aortic BP [mmHg]')
    ax_bp.legend(fontsize=7, ncol=2, loc='lower right')
    ax_co.set_ylabel('CO [l/min]')
    ax_pvn.set_ylabel('P_pvn [mmHg]')
    ax_pvn.set_xlabel('time [s]')
    fig.suptitle((title + '\n' if title else '') + 'shaded: steady segments (analysed after the '
                 'transient skip); hatched: ramps; dotted lines: events', fontsize=10)
    path = Path(path)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path
