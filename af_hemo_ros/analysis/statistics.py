"""Run-level statistics that sit on top of the model's per-beat summary: warm-up and convergence.

Convergence of a run: split the kept beats into a first and a second half, summarize each the
same way as the whole run, and report for every variable how far the mean moved,

    drift_pct = 100 * (mean_2nd - mean_1st) / |mean_whole|

We print the largest |drift| per run and keep all of them in convergence.csv / results.json.
With constant RR (sinus) it is ~0. In AF it is a few %, and it tracks the drift of the mean RR
between the halves: the 1/f Gaussian part of the RR series wanders slowly, so the two halves
of one realization differ in mean rate. How well a whole 5,000-beat mean is determined is
measured by repeating the AF runs with other seeds (``af-hemo study --replicates K``).
"""
from __future__ import annotations

import math

import numpy as np

from af_hemo_ros.analysis.variables import RESULT_KEYS


def slice_beats(metrics, start: int | None = None, stop: int | None = None):
    """Beats [start, stop) of a per-beat metrics container (structured array or dict of arrays)."""
    if isinstance(metrics, dict):
        return {k: np.asarray(v)[start:stop] for k, v in metrics.items()}
    return metrics[start:stop]


def n_beats(metrics) -> int:
    if isinstance(metrics, dict):
        return len(next(iter(metrics.values())))
    return len(metrics)


def drift_pct(first: dict, second: dict, whole: dict) -> dict[str, float]:
    """Per variable: 100*(mean of 2nd half - mean of 1st half)/|mean of the whole run|."""
    out = {}
    for k in RESULT_KEYS:
        ref = abs(float(whole[k]['mean']))
        d = float(second[k]['mean']) - float(first[k]['mean'])
        out[k] = 100.0 * d / ref if ref > 0 else (0.0 if d == 0 else math.inf)
    return out


def half_split_drift(metrics, summarize) -> dict[str, float]:
    """drift_pct of a run's kept beats, using ``summarize(metrics) -> {var: {mean, sd}}``."""
    n = n_beats(metrics)
    if n < 4:
        raise ValueError(f'need at least 4 beats to split a run in halves, got {n}')
    half = n // 2
    return drift_pct(summarize(slice_beats(metrics, 0, half)),
                     summarize(slice_beats(metrics, half, None)),
                     summarize(metrics))


def worst_drift(drift: dict[str, float]) -> tuple[str, float]:
    """(variable, drift %) with the largest |drift|."""
    key = max(drift, key=lambda k: abs(drift[k]) if math.isfinite(drift[k]) else math.inf)
    return key, drift[key]
