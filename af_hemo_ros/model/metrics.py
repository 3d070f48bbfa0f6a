"""Per-beat metrics (BeatMetrics) and the 16-variable run summary (study.md "Output variables").

How each per-beat value is computed (beat n = [t_n, t_n + RR_n), ventricular onset at t_n):

* end-diastole (ED) = the last mitral-valve closure before the beat's first aortic opening
  (theta_mi returning to theta_min; for orifice valves Q_mi falling to 0), located inside the
  integration step by interpolation. It normally lies just after t_n; if the mitral valve
  closed before t_n (e.g. in a long diastole) that earlier closure is used.
  P_laed, P_lved, V_laed, V_lved are the LA/LV pressures and volumes at that instant.
* end-systole (ES) = the first aortic-valve closure after its opening in the beat; V_lves = V_lv.
* SV = V_lved - V_lves [ml]; EF = 100·SV/V_lved [%]; CO = SV·HR/1000 [l/min], HR = 60/RR_n.
* P_sas, P_pas, P_pvn mean = time mean over the beat; *_sd = within-beat SD of the signal;
  systolic / diastolic = max / min of p_sas (p_pas) over the beat.
* TTI/min = HR · ∫_beat p_lv dt [mmHg·s/min] (whole beat, model.md §10).
* SW/min = HR · (−∮ p_lv dV_lv) · 1.33322e-4 J/(mmHg·ml) [J/min] (PV-loop area over the beat).
If no aortic opening is seen in a beat (no ejection) ED falls back to the last mitral closure (or
V_lv max), ES to V_lv min; the raw row's ``ed_fallback``/``es_fallback`` columns show it.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

METRIC_NAMES = ('beat_index', 't_start_s', 'rr_s', 'heart_rate_bpm', 'p_laed', 'p_lved', 'v_laed',
                'v_lved', 'v_lves', 'p_sas_mean', 'p_sas_syst', 'p_sas_dias', 'p_pas_mean',
                'p_pas_syst', 'p_pas_dias', 'p_pvn_mean', 'sv', 'ef', 'co', 'tti_min', 'sw_min',
                'p_sas_sd', 'p_pas_sd', 'p_pvn_sd')
METRIC_UNITS = {
    'beat_index': '', 't_start_s': 's', 'rr_s': 's', 'heart_rate_bpm': 'bpm', 'p_laed': 'mmHg',
    'p_lved': 'mmHg', 'v_laed': 'ml', 'v_lved': 'ml', 'v_lves': 'ml', 'p_sas_mean': 'mmHg',
    'p_sas_syst': 'mmHg', 'p_sas_dias': 'mmHg', 'p_pas_mean': 'mmHg', 'p_pas_syst': 'mmHg',
    'p_pas_dias': 'mmHg', 'p_pvn_mean': 'mmHg', 'sv': 'ml', 'ef': '%', 'co': 'l/min',
    'tti_min': 'mmHg s/min', 'sw_min': 'J/min', 'p_sas_sd': 'mmHg', 'p_pas_sd': 'mmHg',
    'p_pvn_sd': 'mmHg'}

# The compiled kernel's raw per-beat row, generated here (beat_accumulator takes its column
# numbers from it): every metric but beat_index in METRIC_NAMES order, then the integrator's
# diagnostics (accepted and rejected steps; 1.0 if ED / ES had to use the fallback below).
ROW_DIAGNOSTICS = ('n_steps', 'n_rejected', 'ed_fallback', 'es_fallback')
ROW_FIELDS = METRIC_NAMES[1:] + ROW_DIAGNOSTICS
ROW_COLUMN = {name: i for i, name in enumerate(ROW_FIELDS)}
N_METRIC_ROW = len(ROW_FIELDS)
_METRIC_COLUMNS = tuple((name, ROW_COLUMN[name]) for name in METRIC_NAMES[1:])
METRICS_DTYPE = np.dtype([('beat_index', np.int64)] + [(n, np.float64) for n in METRIC_NAMES[1:]])

# the 16 result variables of Table 2 / Table 4 -> (per-beat field, kind)
RESULT_KEYS = ('P_laed', 'P_lved', 'V_laed', 'V_lved', 'P_sas', 'P_sas_dias', 'P_sas_syst', 'P_pas',
               'P_pas_dias', 'P_pas_syst', 'P_pvn', 'SV', 'EF', 'CO', 'TTI_min', 'SW_min')
RESULT_FIELD = {
    'P_laed': 'p_laed', 'P_lved': 'p_lved', 'V_laed': 'v_laed', 'V_lved': 'v_lved',
    'P_sas': 'p_sas_mean', 'P_sas_dias': 'p_sas_dias', 'P_sas_syst': 'p_sas_syst',
    'P_pas': 'p_pas_mean', 'P_pas_dias': 'p_pas_dias', 'P_pas_syst': 'p_pas_syst',
    'P_pvn': 'p_pvn_mean', 'SV': 'sv', 'EF': 'ef', 'CO': 'co', 'TTI_min': 'tti_min', 'SW_min': 'sw_min'}
SIGNAL_SD_FIELD = {'P_sas': 'p_sas_sd', 'P_pas': 'p_pas_sd', 'P_pvn': 'p_pvn_sd'}
RESULT_UNITS = {k: METRIC_UNITS[v] for k, v in RESULT_FIELD.items()}


@dataclass(frozen=True)
class BeatMetrics:
    """Metrics of one beat; field names and units as af_hemo_msgs/BeatMetrics (see METRIC_UNITS)."""
    beat_index: int
    t_start_s: float
    rr_s: float
    heart_rate_bpm: float
    p_laed: float
    p_lved: float
    v_laed: float
    v_lved: float
    v_lves: float
    p_sas_mean: float
    p_sas_syst: float
    p_sas_dias: float
    p_pas_mean: float
    p_pas_syst: float
    p_pas_dias: float
    p_pvn_mean: float
    sv: float
    ef: float
    co: float
    tti_min: float
    sw_min: float
    p_sas_sd: float
    p_pas_sd: float
    p_pvn_sd: float

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def metrics_array(rows: np.ndarray, first_beat_index: int) -> np.ndarray:
    """Kernel raw rows (n, N_METRIC_ROW) -> structured array with METRIC_NAMES fields."""
    out = np.empty(rows.shape[0], dtype=METRICS_DTYPE)
    out['beat_index'] = np.arange(first_beat_index, first_beat_index + rows.shape[0])
    for name, col in _METRIC_COLUMNS:
        out[name] = rows[:, col]
    return out


def beat_metrics_from_row(row: np.ndarray, beat_index: int) -> BeatMetrics:
    return BeatMetrics(beat_index=int(beat_index), **{n: float(row[c]) for n, c in _METRIC_COLUMNS})


def _columns(records) -> dict:
    """Accept a structured array, a dict of arrays, or a sequence of BeatMetrics / dicts."""
    if isinstance(records, np.ndarray) and records.dtype.names:
        return {n: np.asarray(records[n], dtype=float) for n in records.dtype.names}
    if isinstance(records, dict):
        return {n: np.asarray(v, dtype=float) for n, v in records.items()}
    recs = list(records)
    if not recs:
        return {}
    if isinstance(recs[0], BeatMetrics):
        recs = [r.to_dict() for r in recs]
    return {n: np.asarray([r[n] for r in recs], dtype=float) for n in recs[0]}


def summarize(metrics_records) -> dict:
    """The 16 result variables as {key: {"mean": .., "sd": ..}} from a run of beats.

    P_sas, P_pas, P_pvn: time mean and SD of the continuous signal over the whole run, rebuilt
    from the beats (mean = sum(rr·m)/sum(rr), var = sum(rr·(sd² + m²))/sum(rr) - mean²).
    Every other variable: mean and (population) SD across beats.
    """
    cols = _columns(metrics_records)
    if not cols or len(next(iter(cols.values()))) == 0:
        raise ValueError('summarize needs at least one beat')
    missing = [f for f in list(RESULT_FIELD.values()) + list(SIGNAL_SD_FIELD.values()) + ['rr_s']
               if f not in cols]
    if missing:
        raise ValueError(f'metrics records lack field(s): {", ".join(missing)}')
    rr = cols['rr_s']
    out = {}
    for key in RESULT_KEYS:
        x = cols[RESULT_FIELD[key]]
        if key in SIGNAL_SD_FIELD:
            sd = cols[SIGNAL_SD_FIELD[key]]
            mean = float(np.sum(rr * x) / np.sum(rr))
            var = float(np.sum(rr * (sd * sd + x * x)) / np.sum(rr)) - mean * mean
            out[key] = {'mean': mean, 'sd': float(np.sqrt(max(var, 0.0)))}
        else:
            out[key] = {'mean': float(np.mean(x)), 'sd': float(np.std(x))}
    return out
