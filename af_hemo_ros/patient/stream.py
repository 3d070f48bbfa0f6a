"""The patient as a stream: whole beats computed ahead, samples handed out as they come due.

ROS-free. :class:`PatientStream` owns the :class:`~af_hemo_ros.model.Simulator`, the RR
generator and the :class:`~af_hemo_ros.patient.setpoints.Setpoints`. ``advance(t_target_ns)``
computes beats with ``Simulator.step_beat`` until the beat containing ``t_target`` exists and
returns, in time order, every sample with ``t <= t_target`` not returned before, and every beat
that ended at or before ``t_target``. Everything requested between two beats (MET, heart rate,
rhythm, seed, rates, reset) is applied when the next beat is computed, i.e. at the next beat
boundary; requests made between the same two beats take effect together at that boundary.

RR sequence: ``make_rr_generator(rhythm, seed, rr_block_beats)``. ``set_rhythm`` (a new rhythm,
seed or block length — or the same ones again) restarts it from the seed at the next beat, so
from that beat on the RR intervals are exactly ``AFRhythm(seed, block_beats=B,
overlap_beats=min(256, B // 2)).rr_series(...)``: the series ``af-hemo study`` draws for a run of
B beats (analysis/runner.py ``rr_series_for``).

Sample k of a stream at ``sample_rate_hz`` is at ``t = k / sample_rate_hz`` (the model's global
grid), so indices and stamps are exact integers and never drift. A reset (``~/reset``, or the
recovery from a numerical error) restarts the model's own clock at 0; the stream then starts a
new *segment* whose t = 0 is the next point of the sample grid at or after the beat boundary,
so simulation time, sample indices and stamps continue without a gap or a duplicate.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from af_hemo_ros.model import NumericalInstabilityError, Parameters, Simulator, parameters_at_met
from af_hemo_ros.patient.rhythm import (DEFAULT_BLOCK_BEATS, DEFAULT_OVERLAP_BEATS, RHYTHM_KINDS,
                                RhythmGenerator, make_rhythm)
from af_hemo_ros.patient.setpoints import BeatTargets, Setpoints
from af_hemo_ros.timebase import NS_PER_S

# A beat that fails this many times in a row after steady-state resets: go back to the
# start-up targets as well (the targets themselves are then the likely cause).
MAX_CONSECUTIVE_FAILURES = 3


class NonFiniteSamples(ArithmeticError):
    """A beat returned NaN/inf samples without the model raising."""


def check_rates(state_rate_hz: float, sample_rate_hz: float) -> int:
    """Validate the two rates; return the decimation sample_rate/state_rate (an integer)."""
    for name, value in (('state_rate_hz', state_rate_hz), ('sample_rate_hz', sample_rate_hz)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f'{name} must be a positive number, got {value!r}')
    ratio = sample_rate_hz / state_rate_hz
    decimation = round(ratio)
    if decimation < 1 or abs(ratio - decimation) > 1e-9 * ratio:
        raise ValueError(f'sample_rate_hz ({sample_rate_hz:g}) must be an integer multiple of '
                         f'state_rate_hz ({state_rate_hz:g})')
    return decimation


MIN_RR_BLOCK_BEATS = 16              # rhythm.PinkNoiseStream's smallest block
MAX_RR_BLOCK_BEATS = 1 << 20         # one FFT of 2^20 beats (~8 MB): ~8 days at 90 bpm


def check_rr_block_beats(block_beats) -> int:
    if (isinstance(block_beats, bool) or not isinstance(block_beats, (int, np.integer))
            or not MIN_RR_BLOCK_BEATS <= block_beats <= MAX_RR_BLOCK_BEATS):
        raise ValueError(f'rr_block_beats must be an integer in [{MIN_RR_BLOCK_BEATS}, '
                         f'{MAX_RR_BLOCK_BEATS}], got {block_beats!r}')
    return int(block_beats)


def make_rr_generator(kind: str, seed: int, block_beats: int = DEFAULT_BLOCK_BEATS,
                      af_cv: float | None = None) -> RhythmGenerator:
    """The RR generator of a stream. ``block_beats`` is the pink-noise FFT block (AF and sinus;
    paced rhythm has no randomness); the crossfade between blocks is min(256, block/2) beats,
    the rule the study uses for one-block runs, so B = run length reproduces a study run.
    ``af_cv``: the AF RR coefficient of variation (None: the model's 0.24; AF only)."""
    if kind == 'paced':
        return make_rhythm(kind, seed)
    block = check_rr_block_beats(block_beats)
    options = {'cv': af_cv} if kind == 'af' and af_cv is not None else {}
    return make_rhythm(kind, seed, block_beats=block, overlap_beats=min(DEFAULT_OVERLAP_BEATS, block // 2),
                       **options)


def rhythm_atria_active(kind: str) -> bool:
    """Only sinus rhythm has contracting atria; 'af' and 'paced' (regularised AF) are passive."""
    return kind == 'sinus'


@dataclass(frozen=True)
class BeatContext:
    """How one beat was simulated (what the messages of its samples report). Times are stream
    times (since the start of the stream), not the model's segment-local clock."""

    beat_index: int
    t_start_ns: int
    t_end_ns: int
    rr_s: float
    targets: BeatTargets
    rhythm: str
    sample_rate_hz: float
    state_decimation: int

    @property
    def t_start_s(self) -> float:
        return self.t_start_ns / NS_PER_S

    @property
    def t_end_s(self) -> float:
        return self.t_end_ns / NS_PER_S


@dataclass(frozen=True)
class SampleBlock:
    """Consecutive due samples of one beat. Row j is sample ``first_index + j`` of the
    stream's ``sample_rate_hz`` grid, at stream time :meth:`time_ns` (j)."""

    beat: BeatContext
    first_index: int
    samples: np.ndarray          # (n, len(SIGNAL_NAMES)), column order SIGNAL_NAMES
    segment_offset_ns: int       # stream time of the model's t = 0
    local_first_index: int       # index of row 0 on the model's own grid

    def time_ns(self, j: int) -> int:
        return self.segment_offset_ns + round((self.local_first_index + j) * NS_PER_S
                                              / self.beat.sample_rate_hz)


@dataclass(frozen=True)
class CompletedBeat:
    beat: BeatContext
    metrics: object              # af_hemo_ros.model.BeatMetrics


@dataclass(frozen=True)
class Incident:
    """Something the node must report: kind 'numerical_error' or 'warning'."""

    kind: str
    t_s: float
    message: str
    restored_start: bool = False   # numerical_error only: targets were reset to start-up values


@dataclass
class AdvanceResult:
    items: list = field(default_factory=list)        # SampleBlock / CompletedBeat, time order
    incidents: list = field(default_factory=list)
    reached_ns: int = 0                              # every sample up to here has been returned


class PatientStream:
    """Beat-ahead simulation with due-sample draining (see module docstring).

    ``simulator_factory(parameters, atria_active=..., initial_state=None)`` builds the model
    (default :class:`Simulator`). The stream starts from the steady state of its start-up
    targets; ``on_restore_start`` is called when a repeated numerical failure makes the stream
    go back to those targets (the node then resets its setpoints and parameters).
    ``rr_block_beats``: FFT block length of the RR generator (see :func:`make_rr_generator`);
    ``af_cv``: its AF irregularity (None: the model's; cohort patients have their own).
    """

    def __init__(self, base_parameters: Parameters, setpoints: Setpoints, rhythm: str, seed: int,
                 state_rate_hz: float, sample_rate_hz: float,
                 simulator_factory: Callable[..., Simulator] = Simulator,
                 on_restore_start: Callable[[], None] | None = None,
                 rr_block_beats: int = DEFAULT_BLOCK_BEATS, af_cv: float | None = None):
        if rhythm not in RHYTHM_KINDS:
            raise ValueError(f'unknown rhythm {rhythm!r}; choose one of {", ".join(RHYTHM_KINDS)}')
        self.base_parameters = base_parameters
        self.setpoints = setpoints
        self.rhythm = rhythm
        self.seed = int(seed)
        self.rr_block_beats = check_rr_block_beats(rr_block_beats)
        self.af_cv = af_cv
        self.state_rate_hz = float(state_rate_hz)
        self.sample_rate_hz = float(sample_rate_hz)
        self.state_decimation = check_rates(self.state_rate_hz, self.sample_rate_hz)
        self._factory = simulator_factory
        self._on_restore_start = on_restore_start
        self._steady_cache: dict = {}
        self._start_targets = setpoints.at(0.0)
        self.sim = self._steady_simulator(self._start_targets)
        self._applied_met = self._start_targets.met
        self._segment_offset_ns = 0
        self._generator = make_rr_generator(rhythm, self.seed, self.rr_block_beats, self.af_cv)
        self._pending_rhythm = False
        self._pending_reset = False
        self._current = None            # BeatResult of the beat being drained
        self._ctx: BeatContext | None = None
        self._next_row = 0
        self._beat_counter = 0
        self._failures = 0
        self._hold_before: int | None = None
        self.reached_ns = 0

    # ---- requests (applied at the next beat boundary) -----------------------------------------
    def set_rhythm(self, kind: str, seed: int | None = None, rr_block_beats: int | None = None) -> None:
        """Rhythm ``kind`` with the RR sequence restarted from ``seed`` (default: the current
        one) and block length ``rr_block_beats`` (default: the current one) at the next beat."""
        if kind not in RHYTHM_KINDS:
            raise ValueError(f'unknown rhythm {kind!r}; choose one of {", ".join(RHYTHM_KINDS)}')
        block = self.rr_block_beats if rr_block_beats is None else check_rr_block_beats(rr_block_beats)
        self.rhythm = kind
        if seed is not None:
            self.seed = int(seed)
        self.rr_block_beats = block
        self._pending_rhythm = True

    def set_rates(self, state_rate_hz: float, sample_rate_hz: float) -> None:
        self.state_decimation = check_rates(state_rate_hz, sample_rate_hz)
        self.state_rate_hz, self.sample_rate_hz = float(state_rate_hz), float(sample_rate_hz)

    def hold_before_beat(self, beat_index: int | None) -> None:
        """Compute no beat with index >= ``beat_index`` until called again with None: the stream
        stops at that beat's start (time stands still, nothing is lost). For in-process scripts
        that must change targets exactly at a given beat boundary (examples/record_protocol.py);
        the node's pacing then catches up (or drops the backlog if held for over a second)."""
        if beat_index is not None and (isinstance(beat_index, bool) or not isinstance(beat_index, int)
                                       or beat_index < 0):
            raise ValueError(f'beat_index must be a non-negative integer or None, got {beat_index!r}')
        self._hold_before = beat_index

    def request_reset(self) -> None:
        """Circulation back to the steady state of the (then current) targets and the RR
        sequence restarted from the seed, at the next beat boundary."""
        self._pending_reset = True

    @property
    def current_beat(self) -> BeatContext | None:
        return self._ctx

    @property
    def beats_computed(self) -> int:
        """Beats simulated so far; the next beat computed (the first one a request made now
        applies to) gets this beat_index."""
        return self._beat_counter

    @property
    def beats_completed(self) -> int:
        return self._beat_counter - (1 if self._current is not None else 0)

    def boundary_ns(self) -> int:
        """Stream time of the model's next beat start."""
        return self._segment_offset_ns + round(self.sim.t * NS_PER_S)

    # ---- stepping -----------------------------------------------------------------------------
    def advance(self, t_target_ns: int, max_compute_s: float = math.inf) -> AdvanceResult:
        """Return everything due up to ``t_target_ns``; stop computing new beats after
        ``max_compute_s`` of wall time (the rest comes with the next call)."""
        out = AdvanceResult()
        deadline = time.monotonic() + max_compute_s
        failures = 0
        while True:
            if self._current is None:
                if time.monotonic() > deadline:
                    break
                if self._hold_before is not None and self._beat_counter >= self._hold_before:
                    break
                if not self._compute_next_beat(out):
                    failures += 1       # recovered; retry, but never loop on a persistent failure
                    if failures > MAX_CONSECUTIVE_FAILURES:
                        break
                continue
            ctx, res = self._ctx, self._current
            local_target_ns = t_target_ns - self._segment_offset_ns
            k_due = math.floor(local_target_ns * ctx.sample_rate_hz / NS_PER_S)
            n_due = min(len(res.samples), k_due - res.first_sample_index + 1)
            if n_due > self._next_row:
                k_local = res.first_sample_index + self._next_row
                out.items.append(SampleBlock(
                    ctx, self._global_index(k_local, ctx.sample_rate_hz),
                    res.samples[self._next_row:n_due], self._segment_offset_ns, k_local))
                self._next_row = n_due
            if ctx.t_end_ns <= t_target_ns:
                out.items.append(CompletedBeat(ctx, res.metrics))
                self._current = None
                continue
            break
        if self._current is None:   # stopped at a beat boundary
            self.reached_ns = max(self.reached_ns, min(t_target_ns, self.boundary_ns()))
        else:
            self.reached_ns = max(self.reached_ns, t_target_ns)
        out.reached_ns = self.reached_ns
        return out

    def _global_index(self, k_local: int, rate_hz: float) -> int:
        return round(self._segment_offset_ns * rate_hz / NS_PER_S) + k_local

    def _compute_next_beat(self, out: AdvanceResult) -> bool:
        t_start_ns = self.boundary_ns()
        targets = self.setpoints.at(t_start_ns / NS_PER_S)
        if self._pending_rhythm:
            self._generator = make_rr_generator(self.rhythm, self.seed, self.rr_block_beats, self.af_cv)
            self.sim.set_atria_active(rhythm_atria_active(self.rhythm))
            self._pending_rhythm = False
        if self._pending_reset:
            self._pending_reset = False
            self._generator = make_rr_generator(self.rhythm, self.seed, self.rr_block_beats, self.af_cv)
            self._new_segment(self._steady_simulator(targets), t_start_ns, targets.met)
            t_start_ns = self.boundary_ns()
        elif targets.met != self._applied_met:
            self.sim.set_parameters(parameters_at_met(self.base_parameters, targets.met))
            self._applied_met = targets.met
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            rr = self._generator.next_rr(targets.mean_heart_rate_bpm)
        for w in caught:
            out.incidents.append(Incident('warning', t_start_ns / NS_PER_S, str(w.message)))
        rate = self.sample_rate_hz
        try:
            res = self.sim.step_beat(rr_s=rr, sample_rate_hz=rate)
            if not np.all(np.isfinite(res.samples)):
                raise NonFiniteSamples(f'non-finite sample in the beat starting at '
                                       f't = {t_start_ns / NS_PER_S:.3f} s')
        except (NumericalInstabilityError, NonFiniteSamples, ValueError) as exc:
            # ValueError: the model refused the beat (should not happen: rr is within its limits)
            self._recover(out, t_start_ns, targets, exc)
            return False
        self._failures = 0
        self._current = res
        self._next_row = 0
        self._ctx = BeatContext(self._beat_counter, t_start_ns, self.boundary_ns(), rr, targets,
                                self.rhythm, rate, self.state_decimation)
        self._beat_counter += 1
        return True

    # ---- resets -------------------------------------------------------------------------------
    def _steady_simulator(self, targets: BeatTargets) -> Simulator:
        """A simulator in the steady state of ``targets`` (constant RR at the mean rate)."""
        atria = rhythm_atria_active(self.rhythm)
        params = parameters_at_met(self.base_parameters, targets.met)
        rr = 60.0 / targets.mean_heart_rate_bpm
        key = (targets.met, atria, round(rr, 9))
        if key in self._steady_cache:
            return self._factory(params, atria_active=atria, initial_state=self._steady_cache[key])
        sim = self._factory(params, atria_active=atria)
        sim.reset_to_steady_state(rr_s=rr)
        self._steady_cache[key] = sim.state
        return sim

    def _new_segment(self, sim: Simulator, boundary_ns: int, met: float) -> None:
        """Continue with ``sim`` (model clock at 0) from the first grid point >= boundary."""
        k = math.ceil(boundary_ns * self.sample_rate_hz / NS_PER_S - 1e-9)
        self._segment_offset_ns = max(boundary_ns, round(k * NS_PER_S / self.sample_rate_hz))
        self.sim = sim
        self._applied_met = met

    def _recover(self, out: AdvanceResult, t_start_ns: int, targets: BeatTargets, exc) -> None:
        self._failures += 1
        restore = self._failures >= MAX_CONSECUTIVE_FAILURES
        sim, met = None, targets.met
        if not restore:
            try:
                sim = self._steady_simulator(targets)
            except (NumericalInstabilityError, RuntimeError, ValueError):
                restore = True      # no steady state at these targets
        if restore:
            self._failures = 0
            if self._on_restore_start is not None:
                self._on_restore_start()
            sim, met = self._steady_simulator(self._start_targets), self._start_targets.met
        self._new_segment(sim, t_start_ns, met)
        out.incidents.append(Incident(
            'numerical_error', t_start_ns / NS_PER_S,
            f'{exc}; circulation reset to steady state'
            + ('; MET and heart rate back to their start-up values' if restore else ''), restore))
