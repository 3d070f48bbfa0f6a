"""Variation comparative index (VCI), its direction and the reading of it (study.md).

The paper (Methods, "Performance comparison") defines the VCI as "the absolute variation between
the exercise and the resting values in SHR simulations divided by the absolute variation in HHR
simulations":

    VCI_ex = |q_ex - q_rest|_SHR / |q_ex - q_rest|_HHR,   ex in {4, 6, 8} METs

q is a run's mean, rest = 1 MET of the same resting-HR series. A VCI is never negative.
VCI > 1: q changes more with the slower resting HR; VCI < 1: more with the higher one.
Relevant: VCI >= 1.15 or VCI <= 0.85.

The direction of each change is reported separately (Fig 3's marker fill): ``up`` (rises in SHR
and HHR), ``down`` (falls in both), ``up/down`` (rises in SHR, falls in HHR), ``down/up`` (falls
in SHR, rises in HHR); a series whose change is numerically zero is ``flat`` (e.g. ``up/flat``).

"Numerically zero": |Δq| <= ZERO_CHANGE_REL · max(|q_rest|, |q_ex|). That is far below what a run
mean resolves (the integrator tolerance moves run means by ~1e-4..1e-3), so a larger change is
one the model made. When the HHR change is numerically zero the VCI is undefined (NaN in Python,
``null`` in JSON, ``n/a`` in tables) -- never ±inf or a huge number -- and never relevant.
"""
from __future__ import annotations

import math

from af_hemo_ros.analysis.variables import BY_KEY, EXERCISE_GRADES, RESULT_KEYS, REST

RELEVANT_HIGH = 1.15
RELEVANT_LOW = 0.85
ZERO_CHANGE_REL = 1e-6
"""A change from rest below this fraction of the variable's magnitude counts as no change."""

UP, DOWN, FLAT = 'up', 'down', 'flat'
# combined direction codes (SHR first, HHR second when they differ)
RISE_BOTH = UP
FALL_BOTH = DOWN
RISE_SHR_FALL_HHR = 'up/down'
FALL_SHR_RISE_HHR = 'down/up'
DIRECTIONS = (RISE_BOTH, FALL_BOTH, RISE_SHR_FALL_HHR, FALL_SHR_RISE_HHR)
"""The four directions the paper's Fig 3 distinguishes (plus combinations with ``flat``)."""


def _means(series: dict, var: str, grade: str) -> tuple[float, float]:
    return float(series[REST][var]['mean']), float(series[grade][var]['mean'])


def change(series: dict, var: str, grade: str) -> float:
    """q_grade - q_rest of one series ({MET key: {var: {mean, sd}}})."""
    rest, ex = _means(series, var, grade)
    return ex - rest


def is_zero_change(delta: float, scale: float) -> bool:
    """|delta| numerically zero relative to `scale` (the magnitude of the variable)."""
    return abs(delta) <= ZERO_CHANGE_REL * abs(scale)


def series_direction(delta: float, scale: float) -> str:
    """'up', 'down' or 'flat' for one series' change from rest."""
    if not math.isfinite(delta):
        return FLAT
    if is_zero_change(delta, scale):
        return FLAT
    return UP if delta > 0 else DOWN


def combine_directions(d_shr: str, d_hhr: str) -> str:
    """'up' / 'down' when both series agree, else 'shr/hhr' (e.g. 'up/down', 'flat/up')."""
    return d_shr if d_shr == d_hhr else f'{d_shr}/{d_hhr}'


def vci_value(d_shr: float, d_hhr: float, scale_hhr: float = 0.0) -> float:
    """|d_shr| / |d_hhr|; NaN when either is not finite or the HHR change is numerically zero
    (|d_hhr| <= ZERO_CHANGE_REL * scale_hhr, or exactly 0 when no scale is given)."""
    if not (math.isfinite(d_shr) and math.isfinite(d_hhr)):
        return math.nan
    if d_hhr == 0.0 or is_zero_change(d_hhr, scale_hhr):
        return math.nan
    return abs(d_shr) / abs(d_hhr)


def _check(af: dict) -> None:
    for name in ('SHR', 'HHR'):
        if name not in af:
            raise ValueError(f'AF results need an {name} series')
        for met in (REST,) + EXERCISE_GRADES:
            if met not in af[name]:
                raise ValueError(f'AF results lack the {name} {met}-MET run')


def _cell(af: dict, var: str, grade: str) -> tuple[float, str]:
    shr_rest, shr_ex = _means(af['SHR'], var, grade)
    hhr_rest, hhr_ex = _means(af['HHR'], var, grade)
    d_shr, d_hhr = shr_ex - shr_rest, hhr_ex - hhr_rest
    scale_shr = max(abs(shr_rest), abs(shr_ex))
    scale_hhr = max(abs(hhr_rest), abs(hhr_ex))
    value = vci_value(d_shr, d_hhr, scale_hhr)
    direction = combine_directions(series_direction(d_shr, scale_shr), series_direction(d_hhr, scale_hhr))
    return value, direction


def compute_vci(af: dict) -> dict[str, dict[str, float]]:
    """VCI of every variable at 4, 6 and 8 METs from ``{"SHR": {met: summary}, "HHR": {...}}``."""
    _check(af)
    return {var: {g: _cell(af, var, g)[0] for g in EXERCISE_GRADES} for var in RESULT_KEYS}


def directions(af: dict) -> dict[str, dict[str, str]]:
    """Direction code ('up', 'down', 'up/down', 'down/up', with 'flat' parts) of every cell."""
    _check(af)
    return {var: {g: _cell(af, var, g)[1] for g in EXERCISE_GRADES} for var in RESULT_KEYS}


def direction(d_shr: float, d_hhr: float, scale_shr: float = 0.0, scale_hhr: float = 0.0) -> str:
    """Combined direction code of an SHR and an HHR change from rest."""
    return combine_directions(series_direction(d_shr, scale_shr), series_direction(d_hhr, scale_hhr))


def amplification(af: dict, var: str, grade: str) -> float:
    """How much the VCI of `var` at `grade` amplifies relative errors of the run means, to first
    order: |dVCI| / VCI <= e * amplification when every run mean is off by at most e (relative).
    It is the sum over SHR and HHR of (|q_rest| + |q_ex|) / |q_ex - q_rest|: large (ill
    conditioned) where a series hardly changes from rest; inf when it does not change at all."""
    total = 0.0
    for name in ('SHR', 'HHR'):
        q0, q1 = _means(af[name], var, grade)
        total += (abs(q0) + abs(q1)) / abs(q1 - q0) if q1 != q0 else math.inf
    return total


def is_relevant(value) -> bool:
    """VCI >= 1.15 or <= 0.85 (None / NaN: False)."""
    return value is not None and math.isfinite(value) and (value >= RELEVANT_HIGH or value <= RELEVANT_LOW)


def is_opposite(direction_code: str) -> bool:
    """The two series move in opposite directions ('up/down' or 'down/up')."""
    return direction_code in (RISE_SHR_FALL_HHR, FALL_SHR_RISE_HHR)


def headline(vci: dict[str, dict[str, float]], dirs: dict[str, dict[str, str]] | None = None) -> list[str]:
    """The reading of the VCI table: which variables change more with a slower / higher resting HR.

    A variable is listed for a grade when its VCI there is relevant, with its direction; the
    variables whose SHR and HHR changes have opposite signs are also listed on a line of their
    own, because "changes more" then compares a rise with a fall.
    """
    finite = lambda v, g: vci[v][g] is not None and math.isfinite(vci[v][g])

    def label(keys, g):
        if not keys:
            return 'none'
        tag = (lambda k: f', {dirs[k][g]}') if dirs else (lambda k: '')
        return ', '.join(f'{BY_KEY[k].label} ({vci[k][g]:.2f}{tag(k)})' for k in keys)

    lines = []
    for g in EXERCISE_GRADES:
        more_shr = [v for v in RESULT_KEYS if finite(v, g) and vci[v][g] >= RELEVANT_HIGH]
        more_hhr = [v for v in RESULT_KEYS if finite(v, g) and vci[v][g] <= RELEVANT_LOW]
        lines.append(f'{g} METs: changes more with the slower resting HR (VCI >= {RELEVANT_HIGH}): '
                     f'{label(more_shr, g)}')
        lines.append(f'{g} METs: changes more with the higher resting HR (VCI <= {RELEVANT_LOW}): '
                     f'{label(more_hhr, g)}')
        if dirs:
            opposite = [v for v in RESULT_KEYS if is_opposite(dirs[v][g])]
            if opposite:
                lines.append(f'{g} METs: moves in opposite directions in SHR and HHR: {label(opposite, g)}')
    # variables relevant at every grade, the most robust reading
    always_shr = [v for v in RESULT_KEYS if all(finite(v, g) and vci[v][g] >= RELEVANT_HIGH
                                                for g in EXERCISE_GRADES)]
    always_hhr = [v for v in RESULT_KEYS if all(finite(v, g) and vci[v][g] <= RELEVANT_LOW
                                                for g in EXERCISE_GRADES)]
    names = lambda keys: ', '.join(BY_KEY[k].label for k in keys) or 'none'
    lines.append(f'At all three grades: more with the slower resting HR: {names(always_shr)}; '
                 f'more with the higher resting HR: {names(always_hhr)}')
    return lines
