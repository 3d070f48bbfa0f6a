"""The 16 output variables of the study: result keys, display labels, units, SD kind.

The keys are the result keys of docs/architecture.md. "signal" SD = SD of the continuous
signal over the run (the mean pressures); "beat" SD = SD across beats (everything else).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Variable:
    key: str
    label: str      # as the paper writes it
    unit: str
    sd_kind: str    # 'signal' or 'beat'
    decimals: int   # for tables


VARIABLES: tuple[Variable, ...] = (
    Variable('P_laed', 'P_la,ed', 'mmHg', 'beat', 2),
    Variable('P_lved', 'P_lv,ed', 'mmHg', 'beat', 2),
    Variable('V_laed', 'V_la,ed', 'ml', 'beat', 2),
    Variable('V_lved', 'V_lv,ed', 'ml', 'beat', 2),
    Variable('P_sas', 'P_sas (mean)', 'mmHg', 'signal', 2),
    Variable('P_sas_dias', 'P_sas,dias', 'mmHg', 'beat', 2),
    Variable('P_sas_syst', 'P_sas,syst', 'mmHg', 'beat', 2),
    Variable('P_pas', 'P_pas (mean)', 'mmHg', 'signal', 2),
    Variable('P_pas_dias', 'P_pas,dias', 'mmHg', 'beat', 2),
    Variable('P_pas_syst', 'P_pas,syst', 'mmHg', 'beat', 2),
    Variable('P_pvn', 'P_pvn (mean)', 'mmHg', 'signal', 2),
    Variable('SV', 'SV', 'ml', 'beat', 2),
    Variable('EF', 'EF', '%', 'beat', 2),
    Variable('CO', 'CO', 'l/min', 'beat', 2),
    Variable('TTI_min', 'TTI/min', 'mmHg s/min', 'beat', 0),
    Variable('SW_min', 'SW/min', 'J/min', 'beat', 2),
)

RESULT_KEYS: tuple[str, ...] = tuple(v.key for v in VARIABLES)
BY_KEY: dict[str, Variable] = {v.key: v for v in VARIABLES}

MET_LEVELS: tuple[str, ...] = ('1', '4', '6', '8')
"""The paper's exercise levels, as result-dict keys (strings, as in results.json)."""
REST = '1'
EXERCISE_GRADES: tuple[str, ...] = ('4', '6', '8')

RESTING_HR_BPM = {'SR': 70.0, 'SHR': 70.0, 'HHR': 100.0}
"""Resting (1 MET) heart rate of each series; exercise adds +20/+40/+60 bpm at 4/6/8 METs."""
EXERCISE_HR_INCREMENT_BPM = {'1': 0.0, '4': 20.0, '6': 40.0, '8': 60.0}


def series_hr_bpm(series: str, met: str) -> float:
    """Heart rate of the paper's protocol for a series ('SR', 'SHR', 'HHR') at a MET key."""
    return RESTING_HR_BPM[series] + EXERCISE_HR_INCREMENT_BPM[met]


def check_summary(summary: dict, where: str = 'summary') -> None:
    """ValueError unless ``summary`` maps every result key to {"mean": float, "sd": float}."""
    missing = [k for k in RESULT_KEYS if k not in summary]
    if missing:
        raise ValueError(f'{where}: missing variables {", ".join(missing)}')
    for k in RESULT_KEYS:
        entry = summary[k]
        if not isinstance(entry, dict) or 'mean' not in entry or 'sd' not in entry:
            raise ValueError(f'{where}: {k} must be {{"mean": .., "sd": ..}}, got {entry!r}')
