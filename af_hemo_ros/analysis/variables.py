"""The 16 output variables of the study: result keys, display labels, units, SD kind.

The keys, their units and which SD they carry are the model's (model/metrics.py RESULT_KEYS,
RESULT_UNITS, SIGNAL_SD_FIELD: their one home); this module adds only how the paper writes
them. "signal" SD = SD of the continuous signal over the run (the mean pressures); "beat" SD =
SD across beats (everything else).
"""
from __future__ import annotations

from dataclasses import dataclass

from af_hemo_ros.model.exercise import exercise_heart_rate
from af_hemo_ros.model.metrics import RESULT_KEYS, RESULT_UNITS, SIGNAL_SD_FIELD


@dataclass(frozen=True)
class Variable:
    key: str
    label: str      # as the paper writes it
    unit: str
    sd_kind: str    # 'signal' or 'beat'
    decimals: int   # for tables


# how the paper writes each result key; decimals in the tables (default 2)
_LABELS = {'P_laed': 'P_la,ed', 'P_lved': 'P_lv,ed', 'V_laed': 'V_la,ed', 'V_lved': 'V_lv,ed',
           'P_sas': 'P_sas (mean)', 'P_sas_dias': 'P_sas,dias', 'P_sas_syst': 'P_sas,syst',
           'P_pas': 'P_pas (mean)', 'P_pas_dias': 'P_pas,dias', 'P_pas_syst': 'P_pas,syst',
           'P_pvn': 'P_pvn (mean)', 'SV': 'SV', 'EF': 'EF', 'CO': 'CO', 'TTI_min': 'TTI/min',
           'SW_min': 'SW/min'}
_DECIMALS = {'TTI_min': 0}

VARIABLES: tuple[Variable, ...] = tuple(
    Variable(k, _LABELS[k], RESULT_UNITS[k], 'signal' if k in SIGNAL_SD_FIELD else 'beat',
             _DECIMALS.get(k, 2)) for k in RESULT_KEYS)
BY_KEY: dict[str, Variable] = {v.key: v for v in VARIABLES}

MET_LEVELS: tuple[str, ...] = ('1', '4', '6', '8')
"""The paper's exercise levels, as result-dict keys (strings, as in results.json)."""
REST = '1'
EXERCISE_GRADES: tuple[str, ...] = ('4', '6', '8')

RESTING_HR_BPM = {'SR': 70.0, 'SHR': 70.0, 'HHR': 100.0}
"""Resting (1 MET) heart rate of each series; exercise adds +20/+40/+60 bpm at 4/6/8 METs."""


def series_hr_bpm(series: str, met: str) -> float:
    """Heart rate of the paper's protocol for a series ('SR', 'SHR', 'HHR') at a MET key: the
    model's exercise rule (model/exercise.py, Table 1) from the series' resting rate."""
    return exercise_heart_rate(RESTING_HR_BPM[series], float(met))


def check_summary(summary: dict, where: str = 'summary') -> None:
    """ValueError unless ``summary`` maps every result key to {"mean": float, "sd": float}."""
    missing = [k for k in RESULT_KEYS if k not in summary]
    if missing:
        raise ValueError(f'{where}: missing variables {", ".join(missing)}')
    for k in RESULT_KEYS:
        entry = summary[k]
        if not isinstance(entry, dict) or 'mean' not in entry or 'sd' not in entry:
            raise ValueError(f'{where}: {k} must be {{"mean": .., "sd": ..}}, got {entry!r}')
