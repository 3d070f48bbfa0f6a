"""Model parameters as data: a frozen dataclass with units, YAML load/save, validation.

Every field is one physical constant of the Korakianitis & Shi (K&S) model
(/work/shared/spec/model.md §2). Defaults are the K&S values with A2017's 1-MET changes
(C_sas, C_sat, R_sar, R_scp, R_pcp); the *shipped* default (:func:`default_parameters`) is
the calibrated resting set in ``config/resting_calibrated.yaml`` (its one home).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import yaml

VALVE_MODELS = ('dynamic', 'orifice')
TIMING_RR_SOURCES = ('beat', 'running_mean')
EXERCISE_VOLUME_RULES = ('initial_state', 'none', 'slope')
_STRING_FIELDS = {'valve_model': VALVE_MODELS, 'timing_rr': TIMING_RR_SOURCES,
                  'exercise_volume_rule': EXERCISE_VOLUME_RULES}
DEFAULT_PARAMETER_FILE = 'resting_calibrated.yaml'


def quantity(default: float, unit: str):
    """A numeric Parameters field with its unit as data (``Parameters.units()`` reads it)."""
    return field(default=default, metadata={'unit': unit})


@dataclass(frozen=True)
class Parameters:
    """Resting (or exercise-adjusted) parameter set of the K&S closed-loop model.

    Units: pressure mmHg, volume ml, time s, R mmHg·s/ml, C ml/mmHg, L mmHg·s²/ml, E mmHg/ml.
    """

    # --- chambers: p = p0 + E(t)(V - V0) ---------------------------------------------------
    E_lv_max: float = quantity(2.5, 'mmHg/ml')
    """LV end-systolic (maximum) elastance."""
    E_lv_min: float = quantity(0.1, 'mmHg/ml')
    """LV diastolic (minimum) elastance."""
    V0_lv: float = quantity(5.0, 'ml')
    """LV unstressed volume."""
    E_rv_max: float = quantity(1.15, 'mmHg/ml')
    """RV maximum elastance."""
    E_rv_min: float = quantity(0.1, 'mmHg/ml')
    """RV minimum elastance."""
    V0_rv: float = quantity(10.0, 'ml')
    """RV unstressed volume."""
    E_la_max: float = quantity(0.25, 'mmHg/ml')
    """LA maximum elastance (sinus rhythm only)."""
    E_la_min: float = quantity(0.15, 'mmHg/ml')
    """LA minimum (passive) elastance."""
    V0_la: float = quantity(4.0, 'ml')
    """LA unstressed volume."""
    E_ra_max: float = quantity(0.25, 'mmHg/ml')
    """RA maximum elastance (sinus rhythm only)."""
    E_ra_min: float = quantity(0.15, 'mmHg/ml')
    """RA minimum (passive) elastance."""
    V0_ra: float = quantity(4.0, 'ml')
    """RA unstressed volume."""
    p0: float = quantity(1.0, 'mmHg')
    """Chamber pressure offset p0."""

    # --- activation timing (docs/model.md "Calibration on all of Table 2") -----------------
    T_vcp_1s: float = quantity(0.30, 's')
    """Ventricular contraction duration at RR = 1 s; T_vcp = T_vcp_1s·(RR/1 s)^timing_exponent."""
    T_vrp_1s: float = quantity(0.15, 's')
    """Ventricular relaxation duration at RR = 1 s; T_vrp = T_vrp_1s·(RR/1 s)^timing_exponent."""
    T_pwb_1s: float = quantity(0.92, 's')
    """Atrial P-wave onset at RR = 1 s; onset = RR - (1 s - T_pwb_1s)·(RR/1 s)^atrial_timing_exponent."""
    T_pww_1s: float = quantity(0.09, 's')
    """Atrial P-wave duration at RR = 1 s; T_pww = T_pww_1s·(RR/1 s)^atrial_width_exponent."""
    timing_exponent: float = quantity(0.5, '')
    """Exponent k (dimensionless) of the ventricular timing law T = T_1s·(RR/1 s)^k (0.5:
    sqrt/Bazett-like, model.md §1.1 [D]; 1: proportional to RR)."""
    atrial_timing_exponent: float = quantity(0.5, '')
    """Exponent k_a of the P-wave lead before the ventricular onset, (RR/1 s)^k_a (0: fixed in
    seconds)."""
    atrial_width_exponent: float = quantity(0.5, '')
    """Exponent k_w of the P-wave width, (RR/1 s)^k_w (0: fixed in seconds)."""
    timing_rr: str = 'beat'
    """RR that sets the activation durations: 'beat' (the current beat's RR) or 'running_mean'
    (an exponential running mean over timing_rr_beats beats, the current one included)."""
    timing_rr_beats: float = quantity(20.0, 'beats')
    """Length N of the running mean (weight 1/N per beat) when timing_rr = 'running_mean'."""

    # --- valves --------------------------------------------------------------------------
    valve_model: str = 'dynamic'
    """'dynamic' (K&S leaflet-angle ODE) or 'orifice' (diode, no backflow)."""
    CQ_mi: float = quantity(400.0, 'ml s^-1 mmHg^-1/2')
    """Mitral flow coefficient."""
    CQ_ao: float = quantity(350.0, 'ml s^-1 mmHg^-1/2')
    """Aortic flow coefficient."""
    CQ_ti: float = quantity(400.0, 'ml s^-1 mmHg^-1/2')
    """Tricuspid flow coefficient."""
    CQ_po: float = quantity(350.0, 'ml s^-1 mmHg^-1/2')
    """Pulmonary flow coefficient."""
    K_p: float = quantity(5500.0, 'rad s^-2 mmHg^-1')
    """Pressure-force coefficient of the leaflet ODE (aortic, tricuspid, pulmonary valves)."""
    K_f: float = quantity(50.0, 's^-1')
    """Friction coefficient (aortic, tricuspid, pulmonary valves)."""
    K_p_mi: float = quantity(5500.0, 'rad s^-2 mmHg^-1')
    """Mitral pressure-force coefficient (K&S: = K_p); sets, with K_f_mi, how fast it closes."""
    K_f_mi: float = quantity(50.0, 's^-1')
    """Mitral friction coefficient (K&S: = K_f)."""
    K_b: float = quantity(2.0, 'rad s^-2 per ml/s')
    """Blood-motion (drag) coefficient."""
    K_v_mi: float = quantity(3.5, 'rad s^-2 per ml/s')
    """Mitral vortex coefficient."""
    K_v_ao: float = quantity(7.0, 'rad s^-2 per ml/s')
    """Aortic vortex coefficient."""
    K_v_ti: float = quantity(3.5, 'rad s^-2 per ml/s')
    """Tricuspid vortex coefficient."""
    K_v_po: float = quantity(3.5, 'rad s^-2 per ml/s')
    """Pulmonary vortex coefficient."""
    theta_max_mi_deg: float = quantity(75.0, 'deg')
    """Mitral maximum opening angle."""
    theta_max_ao_deg: float = quantity(75.0, 'deg')
    """Aortic maximum opening angle (lower it to model stenosis)."""
    theta_max_ti_deg: float = quantity(75.0, 'deg')
    """Tricuspid maximum opening angle."""
    theta_max_po_deg: float = quantity(75.0, 'deg')
    """Pulmonary maximum opening angle."""
    theta_min_deg: float = quantity(5.0, 'deg')
    """Closed-leaflet angle of every valve."""
    theta_max_healthy_deg: float = quantity(75.0, 'deg')
    """Healthy maximum angle used in the area-ratio denominator."""

    # --- systemic circulation --------------------------------------------------------------
    R_sas: float = quantity(0.003, 'mmHg s/ml')
    """Aortic-sinus resistance."""
    C_sas: float = quantity(0.064, 'ml/mmHg')
    """Aortic-sinus compliance (A2017 1 MET; K&S 0.08)."""
    L_sas: float = quantity(6.2e-5, 'mmHg s^2/ml')
    """Aortic-sinus inertance."""
    R_sat: float = quantity(0.05, 'mmHg s/ml')
    """Systemic artery resistance."""
    C_sat: float = quantity(1.28, 'ml/mmHg')
    """Systemic artery compliance (A2017 1 MET; K&S 1.6)."""
    L_sat: float = quantity(0.0017, 'mmHg s^2/ml')
    """Systemic artery inertance."""
    R_sar: float = quantity(0.44, 'mmHg s/ml')
    """Systemic arteriole resistance (A2017 1 MET; K&S 0.5)."""
    R_scp: float = quantity(0.4576, 'mmHg s/ml')
    """Systemic capillary resistance (A2017 1 MET; K&S 0.52)."""
    R_svn: float = quantity(0.075, 'mmHg s/ml')
    """Systemic vein resistance."""
    C_svn: float = quantity(20.5, 'ml/mmHg')
    """Systemic vein compliance."""

    # --- pulmonary circulation ---------------------------------------------------------------
    R_pas: float = quantity(0.002, 'mmHg s/ml')
    """Pulmonary artery-sinus resistance."""
    C_pas: float = quantity(0.18, 'ml/mmHg')
    """Pulmonary artery-sinus compliance."""
    L_pas: float = quantity(5.2e-5, 'mmHg s^2/ml')
    """Pulmonary artery-sinus inertance."""
    R_pat: float = quantity(0.01, 'mmHg s/ml')
    """Pulmonary artery resistance."""
    C_pat: float = quantity(3.8, 'ml/mmHg')
    """Pulmonary artery compliance."""
    L_pat: float = quantity(0.0017, 'mmHg s^2/ml')
    """Pulmonary artery inertance."""
    R_par: float = quantity(0.05, 'mmHg s/ml')
    """Pulmonary arteriole resistance."""
    R_pcp: float = quantity(0.0385, 'mmHg s/ml')
    """Pulmonary capillary resistance (A2017 1 MET; K&S 0.25)."""
    R_pvn: float = quantity(0.006, 'mmHg s/ml')
    """Pulmonary vein resistance."""
    C_pvn: float = quantity(20.5, 'ml/mmHg')
    """Pulmonary vein compliance."""

    # --- circulating volume -----------------------------------------------------------------
    stressed_volume_ml: float = quantity(1293.8, 'ml')
    """Total circulating (stressed) volume sum(V_chambers) + sum(C·p); conserved. The
    K&S initial state gives 1293.8 ml with the 1-MET compliances."""
    exercise_volume_rule: str = 'initial_state'
    """How exercise changes the circulating volume (exercise.parameters_at_met): 'initial_state'
    (the Table 1 compliances at the K&S initial pressures, model.md §2.1 [D]), 'none', or
    'slope' (exercise_volume_ml_per_met per MET above 1)."""
    exercise_volume_ml_per_met: float = quantity(0.0, 'ml/MET')
    """Circulating-volume change per MET above 1 when exercise_volume_rule = 'slope'."""

    def __post_init__(self):
        validate(self)

    # ------------------------------------------------------------------------------------------
    def replace(self, **changes) -> 'Parameters':
        """A copy with some fields changed (validated)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def units(cls) -> dict[str, str]:
        """Unit of every numeric field (as declared with ``quantity``; '' = dimensionless)."""
        return {f.name: f.metadata['unit'] for f in fields(cls) if 'unit' in f.metadata}

    @classmethod
    def from_dict(cls, data: dict) -> 'Parameters':
        if not isinstance(data, dict):
            raise ValueError('parameter data must be a mapping of name: value')
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        values = {}
        for name, value in data.items():
            if name in _STRING_FIELDS:
                values[name] = str(value)
                continue
            try:
                values[name] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f'parameter {name} must be a number, got {value!r}') from None
        return cls(**values)


# Quantities that must be strictly positive (a negative compliance, resistance ... is unphysical).
_POSITIVE = (
    'E_lv_max E_lv_min E_rv_max E_rv_min E_la_max E_la_min E_ra_max E_ra_min '
    'T_vcp_1s T_vrp_1s T_pww_1s CQ_mi CQ_ao CQ_ti CQ_po K_p K_f K_p_mi K_f_mi '
    'theta_max_mi_deg theta_max_ao_deg theta_max_ti_deg theta_max_po_deg theta_max_healthy_deg '
    'R_sas C_sas L_sas R_sat C_sat L_sat R_sar R_scp R_svn C_svn '
    'R_pas C_pas L_pas R_pat C_pat L_pat R_par R_pcp R_pvn C_pvn stressed_volume_ml').split()
_NON_NEGATIVE = 'V0_lv V0_rv V0_la V0_ra K_b K_v_mi K_v_ao K_v_ti K_v_po theta_min_deg'.split()


def validate(p: Parameters) -> None:
    """Raise ValueError naming the first parameter that is out of its physical range."""
    for name, allowed in _STRING_FIELDS.items():
        if getattr(p, name) not in allowed:
            raise ValueError(f'{name} must be one of {allowed}, got {getattr(p, name)!r}')
    for f in fields(p):
        if f.name in _STRING_FIELDS:
            continue
        v = getattr(p, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f'parameter {f.name} must be a number, got {v!r}')
        if not math.isfinite(v):
            raise ValueError(f'parameter {f.name} must be finite, got {v!r}')
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            raise ValueError(f'parameter {name} must be > 0, got {getattr(p, name)!r}')
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise ValueError(f'parameter {name} must be >= 0, got {getattr(p, name)!r}')
    for ch in ('lv', 'rv', 'la', 'ra'):
        if getattr(p, f'E_{ch}_max') < getattr(p, f'E_{ch}_min'):
            raise ValueError(f'parameter E_{ch}_max must be >= E_{ch}_min')
    for v in ('mi', 'ao', 'ti', 'po'):
        tmax = getattr(p, f'theta_max_{v}_deg')
        if not p.theta_min_deg < tmax <= 90.0:
            raise ValueError(f'parameter theta_max_{v}_deg must be in (theta_min_deg, 90], got {tmax!r}')
    if not p.theta_min_deg < p.theta_max_healthy_deg <= 90.0:
        raise ValueError('parameter theta_max_healthy_deg must be in (theta_min_deg, 90]')
    if not 0.0 < p.T_pwb_1s < 1.0:
        raise ValueError(f'parameter T_pwb_1s must be in (0, 1) s, got {p.T_pwb_1s!r}')
    for name in ('timing_exponent', 'atrial_timing_exponent', 'atrial_width_exponent'):
        if not 0.0 <= getattr(p, name) <= 1.0:
            raise ValueError(f'parameter {name} must be in [0, 1], got {getattr(p, name)!r}')
    if not 1.0 <= p.timing_rr_beats <= 10000.0:
        raise ValueError(f'parameter timing_rr_beats must be in [1, 10000], got {p.timing_rr_beats!r}')
    if p.T_vcp_1s + p.T_vrp_1s >= 1.0:
        raise ValueError('parameters T_vcp_1s + T_vrp_1s must be < 1 s')


def load_parameter_file(path) -> tuple[Parameters, dict]:
    """(Parameters, provenance mapping) of a parameter YAML ({} when it has no provenance)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'parameter file not found: {path}')
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    provenance = {}
    if isinstance(data, dict) and 'parameters' in data:
        provenance = data.get('provenance') or {}
        data = data['parameters']
    return Parameters.from_dict(data), provenance


def load_parameters(path) -> Parameters:
    """Load a parameter YAML (a mapping name: value, or {parameters: ..., provenance: ...};
    missing names keep the K&S/1-MET default)."""
    return load_parameter_file(path)[0]


def save_parameters(p: Parameters, path, header: str | None = None, provenance: dict | None = None) -> None:
    """Write every field to YAML (with an optional comment header and provenance mapping)."""
    doc = {'parameters': p.to_dict()}
    if provenance:
        doc['provenance'] = provenance
    text = yaml.safe_dump(doc, sort_keys=False)
    if header:
        text = ''.join(f'# {line}\n' for line in header.splitlines()) + text
    Path(path).write_text(text)


def default_parameter_path() -> Path:
    """config/resting_calibrated.yaml, the one home of the shipped calibrated set.

    Found next to the package in a source tree or editable install (<repo>/config/), or in the
    data directory of an installed package (<prefix>/share/af_hemo_ros/config/, where setup.py
    puts config/*.yaml for pip and colcon installs)."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config' / DEFAULT_PARAMETER_FILE]
    candidates += [parent / 'share' / 'af_hemo_ros' / 'config' / DEFAULT_PARAMETER_FILE for parent in here.parents]
    import sys
    candidates.append(Path(sys.prefix) / 'share' / 'af_hemo_ros' / 'config' / DEFAULT_PARAMETER_FILE)
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(f'{DEFAULT_PARAMETER_FILE} not found (looked in: {", ".join(map(str, candidates[:2]))} ...)')


def default_parameters() -> Parameters:
    """The shipped calibrated resting (1 MET) parameter set (config/resting_calibrated.yaml)."""
    return load_parameters(default_parameter_path())


def ks_parameters() -> Parameters:
    """The original K&S J Biomech 2006 set (before A2017's 1-MET changes), K&S initial volume."""
    return Parameters(C_sas=0.08, C_sat=1.6, R_sar=0.5, R_scp=0.52, R_pcp=0.25,
                      stressed_volume_ml=1327.4)
