"""The population a virtual cohort is drawn from: distributions as data, checked, and drawn.

The shipped population is ``data/population.yaml`` (one home for its numbers, docs/cohorts.md).
:func:`parse_population` validates a mapping of that schema and raises ValueError naming the
first problem (unknown key, a range that is empty or has no probability, a parameter the model
does not have, ...). :func:`draw_patient` draws one candidate reproducibly from
``(seed, patient index, attempt)``: the draws of a patient depend on nothing else, so a cohort
is the same whatever order or machine the screening runs in.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

POPULATION_FILE = 'population.yaml'
KINDS = ('patient', 'scale')
PATIENT_FACTORS = ('resting_hr_bpm', 'af_cv')        # the kind: patient factors, all required
DISTRIBUTIONS = {'normal': ('mean', 'sd'), 'lognormal': ('median', 'sigma'), 'uniform': ()}
FACTOR_KEYS = {'kind', 'parameters', 'distribution', 'range', 'unit', 'source',
               'mean', 'sd', 'median', 'sigma'}
TOP_KEYS = {'version', 'factors', 'screen', 'paper_pair_half_gap_bpm'}
SCREEN_KEYS = {'MAP_mmhg', 'CO_l_min', 'max_draws'}
MIN_RANGE_PROBABILITY = 1e-3      # a range the distribution almost never hits is an error
MAX_TRIES_PER_FACTOR = 10_000     # rejection sampling of a truncated distribution
# Limits the rest of the package imposes (the RR generator and the setpoints).
RESTING_HR_LIMITS_BPM = (30.0, 190.0)
AF_CV_LIMITS = (0.05, 0.6)


@dataclass(frozen=True)
class Factor:
    name: str
    kind: str
    distribution: str
    low: float
    high: float
    mean: float = math.nan       # normal: mean; lognormal: median
    spread: float = math.nan     # normal: sd; lognormal: sigma (of the log)
    parameters: tuple = ()
    unit: str = ''
    source: str = ''

    def probability_in_range(self) -> float:
        if self.distribution == 'uniform':
            return 1.0
        if self.distribution == 'normal':
            z = ((self.low - self.mean) / self.spread, (self.high - self.mean) / self.spread)
        else:
            z = (math.log(self.low / self.mean) / self.spread, math.log(self.high / self.mean) / self.spread)
        phi = lambda x: 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))
        return phi(z[1]) - phi(z[0])

    def draw(self, rng: np.random.Generator) -> float:
        """One value inside [low, high] (rejection: the truncated distribution)."""
        for _ in range(MAX_TRIES_PER_FACTOR):
            if self.distribution == 'uniform':
                x = rng.uniform(self.low, self.high)
            elif self.distribution == 'normal':
                x = rng.normal(self.mean, self.spread)
            else:
                x = self.mean * math.exp(rng.normal(0.0, self.spread))
            if self.low <= x <= self.high:
                return float(x)
        raise ValueError(f'factor {self.name}: no draw inside its range')   # excluded by parse

    def to_dict(self) -> dict:
        d = {'kind': self.kind}
        if self.parameters:
            d['parameters'] = list(self.parameters)
        d['distribution'] = self.distribution
        if self.distribution == 'normal':
            d.update(mean=self.mean, sd=self.spread)
        elif self.distribution == 'lognormal':
            d.update(median=self.mean, sigma=self.spread)
        d['range'] = [self.low, self.high]
        if self.unit:
            d['unit'] = self.unit
        if self.source:
            d['source'] = self.source
        return d


@dataclass(frozen=True)
class Population:
    factors: dict              # name -> Factor, in file order
    map_range_mmhg: tuple
    co_range_l_min: tuple
    max_draws: int
    pair_half_gap_bpm: float

    def to_dict(self) -> dict:
        return {'version': 1, 'factors': {n: f.to_dict() for n, f in self.factors.items()},
                'screen': {'MAP_mmhg': list(self.map_range_mmhg), 'CO_l_min': list(self.co_range_l_min),
                           'max_draws': self.max_draws},
                'paper_pair_half_gap_bpm': self.pair_half_gap_bpm}

    def check_patient_values(self, values: dict, where: str) -> None:
        """Every factor present, finite and inside its range; nothing else."""
        unknown = sorted(set(values) - set(self.factors))
        if unknown:
            raise ValueError(f'{where}: unknown factor(s) {", ".join(unknown)}')
        for name, f in self.factors.items():
            if name not in values:
                raise ValueError(f'{where}: missing factor {name}')
            v = _number(f'{where}: {name}', values[name])
            if not f.low <= v <= f.high:
                raise ValueError(f'{where}: {name} = {v:g} is outside its range [{f.low:g}, {f.high:g}]')


def _number(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{where} must be a finite number, got {value!r}')
    return float(value)


def _mapping(where: str, value) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f'{where} must be a mapping, got {type(value).__name__}')
    return value


def _no_unknown(where: str, data: dict, allowed: set) -> None:
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ValueError(f'{where}: unknown key(s) {", ".join(unknown)} (allowed: {", ".join(sorted(allowed))})')


def _range(where: str, value) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f'{where} must be a [low, high] pair, got {value!r}')
    low, high = (_number(where, v) for v in value)
    if not low < high:
        raise ValueError(f'{where} = [{low:g}, {high:g}] is impossible: low must be < high')
    return low, high


def _parse_factor(name: str, d) -> Factor:
    where = f'factor {name}'
    d = _mapping(where, d)
    _no_unknown(where, d, FACTOR_KEYS)
    kind = d.get('kind')
    if kind not in KINDS:
        raise ValueError(f'{where}: kind must be one of {", ".join(KINDS)}, got {kind!r}')
    dist = d.get('distribution')
    if dist not in DISTRIBUTIONS:
        raise ValueError(f'{where}: distribution must be one of {", ".join(DISTRIBUTIONS)}, got {dist!r}')
    for key in ('mean', 'sd', 'median', 'sigma'):
        if key in d and key not in DISTRIBUTIONS[dist]:
            raise ValueError(f'{where}: {key} does not belong to a {dist} distribution')
    for key in DISTRIBUTIONS[dist]:
        if key not in d:
            raise ValueError(f'{where}: a {dist} distribution needs {key}')
    if 'range' not in d:
        raise ValueError(f'{where}: missing range [low, high]')
    low, high = _range(f'{where}: range', d['range'])
    mean = spread = math.nan
    if dist == 'normal':
        mean, spread = _number(f'{where}: mean', d['mean']), _number(f'{where}: sd', d['sd'])
    elif dist == 'lognormal':
        mean, spread = _number(f'{where}: median', d['median']), _number(f'{where}: sigma', d['sigma'])
        if mean <= 0 or low <= 0:
            raise ValueError(f'{where}: a lognormal needs median > 0 and range > 0')
    if dist != 'uniform' and spread <= 0:
        raise ValueError(f'{where}: the spread ({"sd" if dist == "normal" else "sigma"}) must be > 0')
    if kind == 'scale':
        params = d.get('parameters')
        if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
            raise ValueError(f'{where}: a scale needs parameters: [name, ...]')
        from dataclasses import fields
        from af_hemo_ros.model import Parameters
        known = {f.name for f in fields(Parameters) if not isinstance(f.default, str)}   # numbers
        unknown = [p for p in params if p not in known]
        if unknown:
            raise ValueError(f'{where}: unknown model parameter(s) {", ".join(unknown)}')
        if low <= 0:
            raise ValueError(f'{where}: a scale range must be > 0, got [{low:g}, {high:g}]')
    else:
        if 'parameters' in d:
            raise ValueError(f'{where}: parameters only belong to kind: scale')
        if name not in PATIENT_FACTORS:
            raise ValueError(f'{where}: kind: patient factors are {", ".join(PATIENT_FACTORS)}')
        limits = RESTING_HR_LIMITS_BPM if name == 'resting_hr_bpm' else AF_CV_LIMITS
        if low < limits[0] or high > limits[1]:
            raise ValueError(f'{where}: range [{low:g}, {high:g}] must lie within '
                             f'[{limits[0]:g}, {limits[1]:g}]')
    f = Factor(name, kind, dist, low, high, mean, spread, tuple(d.get('parameters', ())),
               str(d.get('unit', '')), str(d.get('source', '')).strip())
    p = f.probability_in_range()
    if p < MIN_RANGE_PROBABILITY:
        raise ValueError(f'{where}: range [{low:g}, {high:g}] is impossible for its {dist} '
                         f'distribution (probability {p:.1e} inside it)')
    return f


def parse_population(data) -> Population:
    data = _mapping('population', data)
    _no_unknown('population', data, TOP_KEYS)
    if data.get('version', 1) != 1:
        raise ValueError(f'population version must be 1, got {data.get("version")!r}')
    factors_raw = _mapping('factors', data.get('factors'))
    factors = {str(n): _parse_factor(str(n), d) for n, d in factors_raw.items()}
    missing = [n for n in PATIENT_FACTORS if n not in factors]
    if missing:
        raise ValueError(f'factors: missing {", ".join(missing)}')
    targets: dict = {}
    for f in factors.values():
        for p in f.parameters:
            if p in targets:
                raise ValueError(f'model parameter {p} is scaled by both {targets[p]} and {f.name}')
            targets[p] = f.name
    screen = _mapping('screen', data.get('screen'))
    _no_unknown('screen', screen, SCREEN_KEYS)
    for key in ('MAP_mmhg', 'CO_l_min', 'max_draws'):
        if key not in screen:
            raise ValueError(f'screen: missing {key}')
    map_range = _range('screen: MAP_mmhg', screen['MAP_mmhg'])
    co_range = _range('screen: CO_l_min', screen['CO_l_min'])
    max_draws = screen['max_draws']
    if isinstance(max_draws, bool) or not isinstance(max_draws, int) or not 1 <= max_draws <= 10_000:
        raise ValueError(f'screen: max_draws must be an integer in [1, 10000], got {max_draws!r}')
    gap = _number('paper_pair_half_gap_bpm', data.get('paper_pair_half_gap_bpm', 15.0))
    if not 0.0 < gap <= 50.0:
        raise ValueError(f'paper_pair_half_gap_bpm must be in (0, 50] bpm, got {gap:g}')
    return Population(factors, map_range, co_range, max_draws, gap)


def load_population(path: str | Path | None = None) -> Population:
    """The shipped population (path None) or a YAML file of the same schema."""
    if path is None:
        text = (resources.files('af_hemo_ros.analysis.cohort') / 'data' / POPULATION_FILE).read_text()
        where = POPULATION_FILE
    else:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f'population file not found: {path}')
        text, where = path.read_text(), str(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'{where}: not valid YAML: {exc}'.replace('\n', ' ')) from None
    try:
        return parse_population(data)
    except ValueError as exc:
        raise ValueError(f'{where}: {exc}') from None


def draw_patient(population: Population, seed: int, index: int, attempt: int) -> tuple[dict, int]:
    """(factor values, RR seed) of candidate ``attempt`` for patient ``index``."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), int(attempt)]))
    values = {name: f.draw(rng) for name, f in population.factors.items()}
    rr_seed = int(rng.integers(0, 2 ** 31 - 1))
    return values, rr_seed
