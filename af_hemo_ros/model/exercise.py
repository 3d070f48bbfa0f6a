"""Exercise: Table 1 of A2017 at any MET in [1, 8], and the exercise heart-rate rule.

Rules (docs/model.md "Exercise"):

* Each of the eight Table 1 parameters is interpolated piecewise-linearly in MET between the
  tabulated levels 1, 4, 6, 8 and applied to the base set as a *ratio* to its 1-MET value:
  p(MET) = p_base · T(MET) / T(1). For the shipped base (whose Table 1 parameters equal the
  1-MET column) this is exactly Table 1; for a modified base (e.g. a sensitivity run with
  C_sas +5 %) the relative change is kept.
* MET outside [1, 8] raises ValueError: Table 1 gives no data beyond 8 METs (the physical
  range 1..12 is not extrapolated).
* The circulating volume follows the base set's ``exercise_volume_rule``: 'initial_state'
  (model.md §2.1 [D] "start every MET level from the same K&S initial state":
  stressed_volume_ml changes by sum_i ΔC_i · p_i(K&S initial state), i.e. by
  (ΔC_sas + ΔC_sat)·100 mmHg, -12.8 ml at 4 METs ... -38.4 ml at 8 METs; C_svn multiplies
  p_svn,0 = 0 and does not change it), 'none' (unchanged), or 'slope'
  (exercise_volume_ml_per_met · (MET - 1)).
* Heart rate: resting + 20/40/60 bpm at 4/6/8 METs, linear in between (and from 1 to 4).
"""
from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources

import numpy as np
import yaml

from .circulation import KS_INITIAL
from .parameters import Parameters
from .simulator import MAX_HEART_RATE_BPM

# The one home of the MET range (Table 1 spans 1..8 METs); every entry point (node parameter,
# ~/set_exercise, scenario files, study CLI) validates with check_met.
MET_RANGE = (1.0, 8.0)
MET_MIN, MET_MAX = MET_RANGE
# K&S initial pressure of each Table 1 compliance [mmHg]: a compliance change at the same initial
# state changes the circulating volume by ΔC·p0.
_INITIAL_PRESSURE = {'C_sas': KS_INITIAL['p_sas'], 'C_sat': KS_INITIAL['p_sat'], 'C_svn': KS_INITIAL['p_svn']}


@lru_cache(maxsize=1)
def table1() -> dict:
    """{'met': array, 'parameters': {name: array}, 'heart_rate_increase_bpm': array} from YAML."""
    ref = resources.files('af_hemo_ros.model') / 'data' / 'exercise_table1.yaml'
    data = yaml.safe_load(ref.read_text())
    return {'met': np.asarray(data['met'], dtype=float),
            'parameters': {k: np.asarray(v, dtype=float) for k, v in data['parameters'].items()},
            'heart_rate_increase_bpm': np.asarray(data['heart_rate_increase_bpm'], dtype=float)}


def check_met(met, name: str = 'met') -> float:
    """``met`` as float, or ValueError (naming ``name``) unless it is a finite number in MET_RANGE."""
    if isinstance(met, bool):
        raise ValueError(f'{name} must be a number, got {met!r}')
    try:
        m = float(met)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {met!r}') from None
    if not math.isfinite(m) or not MET_MIN <= m <= MET_MAX:
        raise ValueError(f'{name} must be in [{MET_MIN:g}, {MET_MAX:g}] (the range of the paper\'s '
                         f'Table 1), got {met!r}')
    return m


def table1_value(name: str, met: float) -> float:
    """Piecewise-linear Table 1 value of parameter `name` at `met`."""
    tab = table1()
    return float(np.interp(check_met(met), tab['met'], tab['parameters'][name]))


def parameters_at_met(base: Parameters, met: float) -> Parameters:
    """The base (resting, 1 MET) set adjusted to exercise level `met` in [1, 8]."""
    m = check_met(met)
    if not isinstance(base, Parameters):
        raise ValueError('base must be a Parameters instance')
    tab = table1()
    changes = {}
    dvol = 0.0
    for name, column in tab['parameters'].items():
        ratio = float(np.interp(m, tab['met'], column)) / float(column[0])
        changes[name] = getattr(base, name) * ratio
        if name in _INITIAL_PRESSURE:
            dvol += (changes[name] - getattr(base, name)) * _INITIAL_PRESSURE[name]
    if base.exercise_volume_rule == 'none':
        dvol = 0.0
    elif base.exercise_volume_rule == 'slope':
        dvol = base.exercise_volume_ml_per_met * (m - MET_MIN)
    changes['stressed_volume_ml'] = base.stressed_volume_ml + dvol
    return base.replace(**changes)


def exercise_heart_rate(resting_bpm: float, met: float) -> float:
    """Resting rate + 20/40/60 bpm at 4/6/8 METs, piecewise linear in MET [bpm]."""
    try:
        hr0 = float(resting_bpm)
    except (TypeError, ValueError):
        raise ValueError(f'resting_bpm must be a number, got {resting_bpm!r}') from None
    if not math.isfinite(hr0) or not 0.0 < hr0 <= MAX_HEART_RATE_BPM:
        raise ValueError(f'resting_bpm must be in (0, {MAX_HEART_RATE_BPM:g}] bpm, got {resting_bpm!r}')
    tab = table1()
    hr = hr0 + float(np.interp(check_met(met), tab['met'], tab['heart_rate_increase_bpm']))
    if hr > MAX_HEART_RATE_BPM:
        raise ValueError(f'exercise heart rate {hr:g} bpm exceeds {MAX_HEART_RATE_BPM:g} bpm '
                         f'(resting_bpm={hr0:g}, met={met:g})')
    return hr
