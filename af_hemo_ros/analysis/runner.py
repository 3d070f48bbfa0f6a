"""Run configurations (one rhythm, MET level, mean heart rate) and run many of them on all cores.

One run = build the parameter set at the MET level, start the simulator from its steady state,
generate the RR series (warm-up + kept beats) with :mod:`af_hemo_ros.patient.rhythm`, integrate with the
model's ``run_beats`` fast path (in chunks, to report progress), drop the warm-up beats and
summarize the rest with the model's ``summarize`` (16 variables, mean and SD), plus the
half-split drift of every mean (convergence).

Sinus runs: constant RR = 60/HR, active atria. AF runs: EMG RR series, passive atria
(``Simulator(..., atria_active=False)``). AF runs with the same ``seed`` share the same
standardized random sequence (pink z_n and exponential e_n, see rhythm.py): only the mapping to
RR follows each run's mean rate (common random numbers), so differences between runs — which
is what the VCI measures — are not blurred by different random draws.

Parallel runs go through the engine (:mod:`af_hemo_ros.analysis.engine`, Dask distributed):
worker processes of an embedded LocalCluster (spawned interpreters, safe for numba) or of an
existing Dask cluster; the model's kernels are compiled with numba ``cache=True`` so the
workers load them from disk.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from af_hemo_ros.model import exercise, simulator
from af_hemo_ros.model.simulator import MAX_HEART_RATE_BPM
from af_hemo_ros.patient.rhythm import AF_CV, DEFAULT_OVERLAP_BEATS, AFRhythm, PacedRhythm
from af_hemo_ros.analysis.engine import Engine, RunFailed, report_progress  # noqa: F401 (RunFailed re-exported)
from af_hemo_ros.analysis.statistics import half_split_drift, slice_beats

DEFAULT_WARMUP_BEATS = 50
PROGRESS_CHUNK_BEATS = 250
STUDY_RTOL = simulator.DEFAULT_RTOL
"""Integrator tolerance of the study commands: the model's default (1e-3). With predictive step
control and the volume tolerance of simulator.DEFAULT_ATOL the study's run means at 1e-3 are
within 0.139 % of a rtol-1e-5 reference (0.302 % before that change; 0.115 % with the old
integrator at 3e-4, the study's tolerance until then) and its VCIs closer than at 3e-4 before
(benchmarks/bench_study_accuracy.py, docs/study.md "Accuracy and speed"), for 1.3x the beats
per CPU-second."""
STEADY_STATE_TOL = 1e-5       # relative change of the model's 5-beat window means (its floor)
STEADY_STATE_MAX_BEATS = 400
RHYTHMS = ('sinus', 'af')


@dataclass(frozen=True)
class RunSpec:
    """One configuration. ``overrides`` scale parameters after the MET adjustment: {name: factor}."""
    name: str
    rhythm: str               # 'sinus' or 'af'
    met: float
    hr_bpm: float
    beats: int
    warmup: int = DEFAULT_WARMUP_BEATS
    seed: int = 1
    overrides: tuple = ()     # ((parameter name, factor), ...)
    rtol: float | None = None  # integrator tolerance; None = STUDY_RTOL
    af_cv: float = AF_CV      # AF irregularity: SD/mean of the RR intervals (cohort patients vary it)
    variant: str | None = None  # structural model variant (model/calibration.py); None = the shipped set

    def check(self) -> None:
        if self.rhythm not in RHYTHMS:
            raise ValueError(f'rhythm must be one of {", ".join(RHYTHMS)}, got {self.rhythm!r}')
        check_met(self.met)
        check_hr(self.hr_bpm)
        check_beats(self.beats)
        if isinstance(self.warmup, bool) or not isinstance(self.warmup, int) or self.warmup < 0:
            raise ValueError(f'warm-up must be a non-negative integer number of beats, got {self.warmup!r}')
        check_seed(self.seed)
        if self.rtol is not None:
            check_rtol(self.rtol)
        if not (isinstance(self.af_cv, (int, float)) and math.isfinite(self.af_cv) and 0.0 < self.af_cv < 1.0):
            raise ValueError(f'af_cv must be in (0, 1), got {self.af_cv!r}')


@dataclass
class RunResult:
    spec: RunSpec
    summary: dict
    drift_pct: dict
    wall_s: float
    beats_simulated: int
    mean_rr_s: float
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {'spec': asdict(self.spec), 'summary': self.summary, 'drift_pct': self.drift_pct,
                'wall_s': self.wall_s, 'beats_simulated': self.beats_simulated,
                'mean_rr_s': self.mean_rr_s, **self.extra}


# --- argument checks shared by the commands (ValueError -> "af-hemo X: error: ...", exit 2) ----

def _number(x, what: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be a number, got {x!r}') from None
    if not math.isfinite(v):
        raise ValueError(f'{what} must be finite, got {x!r}')
    return v


def check_met(met) -> float:
    return exercise.check_met(met, 'MET')


def check_hr(hr) -> float:
    h = _number(hr, 'heart rate')
    if not 0.0 < h <= MAX_HEART_RATE_BPM:
        raise ValueError(f'heart rate must be in (0, {MAX_HEART_RATE_BPM:g}] bpm, got {hr!r}')
    return h


def check_beats(beats, minimum: int = 10) -> int:
    if isinstance(beats, bool) or not isinstance(beats, (int, np.integer)) or beats < minimum:
        raise ValueError(f'beats must be an integer >= {minimum}, got {beats!r}')
    return int(beats)


def check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f'seed must be a non-negative integer, got {seed!r}')
    return int(seed)


check_rtol = simulator.check_rtol


def check_jobs(jobs) -> int:
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise ValueError(f'jobs must be a positive integer, got {jobs!r}')
    return int(jobs)


def add_solver_argument(parser) -> None:
    parser.add_argument('--rtol', type=float, default=None,
                        help=f'relative tolerance of the adaptive integrator (default {STUDY_RTOL:g})')


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


# --- one run -------------------------------------------------------------------------------

def rr_series_for(spec: RunSpec) -> np.ndarray:
    """The RR intervals [s] of a run, warm-up included."""
    n = spec.warmup + spec.beats
    if spec.rhythm == 'sinus':
        return PacedRhythm().rr_series(spec.hr_bpm, n)       # constant RR (the paper's SR check)
    # one FFT block = the whole run, so the Gaussian part is exactly standardized over it
    block = max(n, 16)
    return AFRhythm(seed=spec.seed, cv=spec.af_cv, block_beats=block,
                    overlap_beats=min(DEFAULT_OVERLAP_BEATS, block // 2)).rr_series(spec.hr_bpm, n)


def build_parameters(spec: RunSpec, base=None):
    from af_hemo_ros.model import default_parameters, parameters_at_met
    if base is None and spec.variant is not None:
        from af_hemo_ros.model.calibration import variant_parameters
        base = variant_parameters(spec.variant)
    p = parameters_at_met(default_parameters() if base is None else base, spec.met)
    if spec.overrides:
        p = p.replace(**{name: getattr(p, name) * float(f) for name, f in spec.overrides})
    return p


def run_one(spec: RunSpec, progress=None, base=None, solver: dict | None = None) -> RunResult:
    """Simulate one configuration. ``progress(n_beats_done_since_last_call)`` is optional;
    ``solver``: extra Simulator keywords (method, locate_stops, ...), for benchmarks that compare
    integrator settings on the study's own code path."""
    from af_hemo_ros.model import Simulator
    from af_hemo_ros.model.metrics import summarize

    spec.check()
    t0 = time.perf_counter()
    params = build_parameters(spec, base)
    rr = rr_series_for(spec)
    rtol = STUDY_RTOL if spec.rtol is None else spec.rtol
    sim = Simulator(params, atria_active=(spec.rhythm == 'sinus'), rtol=rtol, **(solver or {}))
    # Start at the periodic solution for constant RR at the run's mean rate, so a short warm-up
    # suffices. Should the steady-state search not settle within STEADY_STATE_MAX_BEATS (it
    # then leaves the initial state), we run that many constant-RR beats ourselves and go on
    # from there (recorded as steady_state_beats = -1).
    try:
        steady_beats = sim.reset_to_steady_state(rr_s=60.0 / spec.hr_bpm, tol=STEADY_STATE_TOL,
                                                 max_beats=STEADY_STATE_MAX_BEATS)
    except RuntimeError:
        sim.run_beats(np.full(STEADY_STATE_MAX_BEATS, 60.0 / spec.hr_bpm))
        steady_beats = -1
    chunks = []
    for start in range(0, rr.size, PROGRESS_CHUNK_BEATS):
        part = rr[start:start + PROGRESS_CHUNK_BEATS]
        chunks.append(sim.run_beats(part))
        if progress is not None:
            progress(part.size)
    metrics = _concatenate(chunks)
    kept = slice_beats(metrics, spec.warmup, None)
    summary = summarize(kept)
    drift = half_split_drift(kept, summarize)
    rr_kept = rr[spec.warmup:]
    half = rr_kept.size // 2
    rr_drift = 100.0 * (rr_kept[half:].mean() - rr_kept[:half].mean()) / rr_kept.mean()
    return RunResult(spec, summary, drift, time.perf_counter() - t0, int(rr.size),
                     float(np.mean(rr_kept)),
                     extra={'rr_drift_pct': float(rr_drift), 'steady_state_beats': int(steady_beats)})


def _concatenate(chunks):
    if isinstance(chunks[0], dict):
        return {k: np.concatenate([np.asarray(c[k]) for c in chunks]) for k in chunks[0]}
    return np.concatenate(chunks)


# --- many runs -----------------------------------------------------------------------------

def spec_from_json(d: dict) -> RunSpec:
    d = dict(d)
    d['overrides'] = tuple((str(n), float(f)) for n, f in d.get('overrides', ()))
    return RunSpec(**d)


def result_from_json(d: dict) -> RunResult:
    known = {'spec', 'summary', 'drift_pct', 'wall_s', 'beats_simulated', 'mean_rr_s'}
    return RunResult(spec_from_json(d['spec']), d['summary'], d['drift_pct'], d['wall_s'],
                     d['beats_simulated'], d['mean_rr_s'], extra={k: v for k, v in d.items() if k not in known})


def _run_spec(spec: RunSpec) -> RunResult:
    """One engine task: a run, reporting its beats as they are done."""
    return run_one(spec, progress=report_progress)


def run_weight(spec: RunSpec) -> float:
    """Simulated time of a run [beats / bpm ~ minutes]: the engine starts the longest first."""
    return (spec.warmup + spec.beats) / spec.hr_bpm


def run_many(specs: list[RunSpec], jobs: int, progress_bar=None,
             scheduler: str | None = None) -> list[RunResult]:
    """Run all specs on the engine (analysis/engine.py), longest first; results in spec order.

    ``jobs`` = 1 (or a single spec) runs in this process; otherwise an embedded Dask
    LocalCluster of ``jobs`` worker processes, or the existing cluster at ``scheduler``.
    ``progress_bar.update(n_beats)`` is called as beats complete. Each run is a pure function
    of its spec, so the results do not depend on where or in which order the runs happened.
    """
    for s in specs:
        s.check()
    if scheduler is None and len(specs) <= 1:
        jobs = 1
    with Engine(jobs=min(jobs, max(len(specs), 1)), scheduler=scheduler) as engine:
        results = engine.map(_run_spec, specs, weights=[run_weight(s) for s in specs],
                             progress=progress_bar.update if progress_bar is not None else None,
                             name=lambda s: s.name)
    if progress_bar is not None:     # progress events may trail the last result: all is done now
        progress_bar.update(progress_bar.total - progress_bar.done)
    return results
