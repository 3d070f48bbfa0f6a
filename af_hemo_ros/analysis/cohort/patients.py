"""A virtual cohort: patients as reproducible parameter sets, and its YAML file.

Cohort file (written by ``af-hemo cohort make``, read by ``af-hemo cohort run``)::

    cohort:
      n_patients: 4            # = len(patients)
      seed: 1                  # the seed they were drawn with
      draws: 5                 # candidates drawn in total (n_patients kept + rejected)
      rejected: {MAP_mmhg: 1}  # why candidates were redrawn
      population: {...}        # the distributions used (population.yaml schema)
      base_parameters: {...}   # the full resting parameter set the scales apply to
    patients:
      - id: p0000
        rr_seed: 1234567       # seed of the patient's AF RR series
        factors: {resting_hr_bpm: 78.1, af_cv: 0.25, E_lv_max_scale: 1.04, ...}
        steady_state_1met: {MAP_mmhg: 92.3, CO_l_min: 5.1}

A patient's model parameters are ``base_parameters`` with each scale factor applied to its
parameters, so the file alone fixes every patient (a later change of the shipped default set
does not change an existing cohort; a parameter the model gains later takes its default). Loading checks everything and raises ValueError with the
reason: unknown keys, a count that does not match, a factor outside its range, ...
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from af_hemo_ros.analysis.cohort.population import Population, parse_population

TOP_KEYS = {'cohort', 'patients'}
COHORT_KEYS = {'n_patients', 'seed', 'draws', 'rejected', 'population', 'base_parameters'}
PATIENT_KEYS = {'id', 'rr_seed', 'factors', 'steady_state_1met'}
MAX_PATIENTS = 100_000


@dataclass(frozen=True)
class Patient:
    id: str
    rr_seed: int
    factors: dict
    steady_state_1met: dict = field(default_factory=dict)

    @property
    def resting_hr_bpm(self) -> float:
        return float(self.factors['resting_hr_bpm'])

    @property
    def af_cv(self) -> float:
        return float(self.factors['af_cv'])

    def to_dict(self) -> dict:
        return {'id': self.id, 'rr_seed': self.rr_seed, 'factors': dict(self.factors),
                'steady_state_1met': dict(self.steady_state_1met)}


def patient_parameter_dict(base: dict, population: Population, factors: dict) -> dict:
    """The patient's resting parameters (a plain dict, to ship to workers)."""
    p = dict(base)
    for name, f in population.factors.items():
        for target in f.parameters:
            p[target] = float(base[target]) * float(factors[name])
    return p


@dataclass
class Cohort:
    seed: int
    population: Population
    base_parameters: dict
    patients: list
    draws: int
    rejected: dict
    source: Path | None = None

    def parameter_dict(self, patient: Patient) -> dict:
        return patient_parameter_dict(self.base_parameters, self.population, patient.factors)

    def to_dict(self) -> dict:
        return {'cohort': {'n_patients': len(self.patients), 'seed': self.seed, 'draws': self.draws,
                           'rejected': dict(self.rejected), 'population': self.population.to_dict(),
                           'base_parameters': dict(self.base_parameters)},
                'patients': [p.to_dict() for p in self.patients]}

    def digest(self) -> str:
        """SHA-256 of the content (what a resumed run must match)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()


def save_cohort(cohort: Cohort, path: Path) -> None:
    header = (f'Virtual AF cohort: {len(cohort.patients)} patients drawn with seed {cohort.seed} '
              f'({cohort.draws} candidates drawn). Written by af-hemo cohort make; see docs/cohorts.md.\n')
    text = ''.join(f'# {line}\n' for line in header.splitlines())
    text += yaml.safe_dump(cohort.to_dict(), sort_keys=False, width=100)
    Path(path).write_text(text)


def _no_unknown(where: str, data: dict, allowed: set) -> None:
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {", ".join(unknown)} (allowed: {", ".join(sorted(allowed))})')


def _count(where: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f'{where} must be an integer in [{low}, {high}], got {value!r}')
    return value


def parse_cohort(data, source: Path | None = None) -> Cohort:
    if not isinstance(data, dict):
        raise ValueError('a cohort file must be a mapping with keys cohort and patients')
    _no_unknown('cohort file', data, TOP_KEYS)
    head = data.get('cohort')
    if not isinstance(head, dict):
        raise ValueError('cohort: missing or not a mapping')
    _no_unknown('cohort', head, COHORT_KEYS)
    for key in COHORT_KEYS:
        if key not in head:
            raise ValueError(f'cohort: missing {key}')
    n = head['n_patients']
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f'cohort: n_patients must be a positive integer, got {n!r}')
    _count('cohort: n_patients', n, 1, MAX_PATIENTS)
    seed = _count('cohort: seed', head['seed'], 0, 2 ** 63 - 1)
    draws = _count('cohort: draws', head['draws'], n, 2 ** 63 - 1)
    rejected = head['rejected'] or {}
    if not isinstance(rejected, dict):
        raise ValueError('cohort: rejected must be a mapping of reason: count')
    population = parse_population(head['population'])
    from af_hemo_ros.model import Parameters
    base = head['base_parameters']
    try:
        Parameters.from_dict(base)
    except ValueError as exc:
        raise ValueError(f'cohort: base_parameters: {exc}') from None
    # A parameter the model gained after the file was written is absent here: it keeps its
    # dataclass default (new model options default to the behaviour they extend).
    patients_raw = data.get('patients')
    if not isinstance(patients_raw, list):
        raise ValueError('patients must be a list')
    if len(patients_raw) != n:
        raise ValueError(f'cohort: n_patients is {n} but the file lists {len(patients_raw)} patients')
    patients, ids = [], set()
    for k, raw in enumerate(patients_raw):
        where = f'patient {k + 1}'
        if not isinstance(raw, dict):
            raise ValueError(f'{where} must be a mapping')
        _no_unknown(where, raw, PATIENT_KEYS)
        pid = raw.get('id')
        if not isinstance(pid, str) or not pid or '/' in pid or pid in ids:
            raise ValueError(f'{where}: id must be a unique plain string, got {pid!r}')
        ids.add(pid)
        rr_seed = _count(f'{where}: rr_seed', raw.get('rr_seed'), 0, 2 ** 63 - 1)
        factors = raw.get('factors')
        if not isinstance(factors, dict):
            raise ValueError(f'{where}: factors must be a mapping')
        population.check_patient_values(factors, f'{where} ({pid})')
        steady = raw.get('steady_state_1met') or {}
        if not isinstance(steady, dict) or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in steady.values()):
            raise ValueError(f'{where}: steady_state_1met must map names to numbers')
        p = Patient(pid, rr_seed, {k2: float(v) for k2, v in factors.items()}, dict(steady))
        try:
            Parameters.from_dict(patient_parameter_dict(base, population, p.factors))
        except ValueError as exc:
            raise ValueError(f'{where} ({pid}): {exc}') from None
        patients.append(p)
    return Cohort(seed, population, dict(base), patients, draws, dict(rejected), source)


def load_cohort(path) -> Cohort:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f'cohort file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f'{path}: not valid YAML: {exc}'.replace('\n', ' ')) from None
    try:
        return parse_cohort(data, source=path)
    except ValueError as exc:
        raise ValueError(f'{path}: {exc}') from None
