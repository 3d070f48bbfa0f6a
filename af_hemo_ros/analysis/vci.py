"""Variation comparative index (VCI) and the reading of it (study.md).

    VCI_ex = (q_ex - q_rest)_SHR / (q_ex - q_rest)_HHR,   ex in {4, 6, 8} METs

q is a run's mean, rest = 1 MET of the same resting-HR series. VCI > 1: q changes more with the
slower resting HR; VCI < 1: more with the higher one. Relevant: VCI >= 1.15 or VCI <= 0.85.
A negative VCI (the two series move in opposite directions) is <= 0.85 and so counts as
relevant, as the formula says. If the HHR change is exactly 0 the VCI is undefined (NaN,
``null`` in JSON) and never relevant.
"""
from __future__ import annotations

import math

from af_hemo_ros.analysis.variables import BY_KEY, EXERCISE_GRADES, RESULT_KEYS, REST

RELEVANT_HIGH = 1.15
RELEVANT_LOW = 0.85

# direction of change from rest, per series
RISE_BOTH = 'rise_both'
FALL_BOTH = 'fall_both'
RISE_SHR_FALL_HHR = 'rise_shr_fall_hhr'
FALL_SHR_RISE_HHR = 'fall_shr_rise_hhr'
NO_CHANGE = 'no_change'


def change(series: dict, var: str, grade: str) -> float:
    """q_grade - q_rest of one series ({MET key: {var: {mean, sd}}})."""
    return float(series[grade][var]['mean']) - float(series[REST][var]['mean'])


def vci_value(d_shr: float, d_hhr: float) -> float:
    """The VCI of two changes from rest; NaN when the HHR change is 0 or not finite."""
    if not (math.isfinite(d_shr) and math.isfinite(d_hhr)) or d_hhr == 0.0:
        return math.nan
    return d_shr / d_hhr


def compute_vci(af: dict) -> dict[str, dict[str, float]]:
    """VCI of every variable at 4, 6 and 8 METs from ``{"SHR": {met: summary}, "HHR": {...}}``."""
    for name in ('SHR', 'HHR'):
        if name not in af:
            raise ValueError(f'AF results need an {name} series')
        for met in (REST,) + EXERCISE_GRADES:
            if met not in af[name]:
                raise ValueError(f'AF {name} results lack the {met}-MET run')
    return {var: {g: vci_value(change(af['SHR'], var, g), change(af['HHR'], var, g))
                  for g in EXERCISE_GRADES}
            for var in RESULT_KEYS}


def is_relevant(value: float) -> bool:
    """VCI >= 1.15 or <= 0.85 (NaN: False)."""
    return math.isfinite(value) and (value >= RELEVANT_HIGH or value <= RELEVANT_LOW)


def direction(d_shr: float, d_hhr: float) -> str:
    """How the variable moves from rest in SHR and HHR (the Fig 3 marker code)."""
    if d_shr == 0.0 or d_hhr == 0.0:
        return NO_CHANGE
    if d_shr > 0 and d_hhr > 0:
        return RISE_BOTH
    if d_shr < 0 and d_hhr < 0:
        return FALL_BOTH
    return RISE_SHR_FALL_HHR if d_shr > 0 else FALL_SHR_RISE_HHR


def directions(af: dict) -> dict[str, dict[str, str]]:
    """Direction code of every variable at every grade."""
    return {var: {g: direction(change(af['SHR'], var, g), change(af['HHR'], var, g))
                  for g in EXERCISE_GRADES}
            for var in RESULT_KEYS}


def headline(vci: dict[str, dict[str, float]]) -> list[str]:
    """The reading of the VCI table: which variables change more with a slower / higher resting HR.

    A variable is listed for a grade when its VCI there is relevant; negative VCIs (opposite
    directions) are listed separately because "changes more" does not apply to them.
    """
    lines = []
    for g in EXERCISE_GRADES:
        more_shr = [v for v in RESULT_KEYS if math.isfinite(vci[v][g]) and vci[v][g] >= RELEVANT_HIGH]
        more_hhr = [v for v in RESULT_KEYS if math.isfinite(vci[v][g]) and 0.0 <= vci[v][g] <= RELEVANT_LOW]
        opposite = [v for v in RESULT_KEYS if math.isfinite(vci[v][g]) and vci[v][g] < 0.0]
        label = lambda keys: ', '.join(f'{BY_KEY[k].label} ({vci[k][g]:.2f})' for k in keys) or 'none'
        lines.append(f'{g} METs: changes more with the slower resting HR (VCI >= {RELEVANT_HIGH}): '
                     f'{label(more_shr)}')
        lines.append(f'{g} METs: changes more with the higher resting HR (VCI <= {RELEVANT_LOW}): '
                     f'{label(more_hhr)}')
        if opposite:
            lines.append(f'{g} METs: moves in opposite directions in SHR and HHR (VCI < 0): {label(opposite)}')
    # variables relevant at every grade, the most robust reading
    always_shr = [v for v in RESULT_KEYS if all(math.isfinite(vci[v][g]) and vci[v][g] >= RELEVANT_HIGH
                                                for g in EXERCISE_GRADES)]
    always_hhr = [v for v in RESULT_KEYS if all(math.isfinite(vci[v][g]) and 0.0 <= vci[v][g] <= RELEVANT_LOW
                                                for g in EXERCISE_GRADES)]
    names = lambda keys: ', '.join(BY_KEY[k].label for k in keys) or 'none'
    lines.append(f'At all three grades: more with the slower resting HR: {names(always_shr)}; '
                 f'more with the higher resting HR: {names(always_hhr)}')
    return lines
