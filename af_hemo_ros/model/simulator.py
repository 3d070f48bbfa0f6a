"""Simulator: the beat-by-beat stepping API (docs/architecture.md, "Model API").

The RR of every beat is supplied by the caller (rhythm generators, controllers...). Each beat
is integrated by the compiled kernel in integrator.py; nothing here loops over time steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import integrator as K
from .circulation import N_SIGNAL, N_STATE, compliances, initial_state, pack_parameters, I_PSVN
from .metrics import METRICS_DTYPE, N_METRIC_ROW, BeatMetrics, beat_metrics_from_row, metrics_array
from .parameters import Parameters, default_parameters
from .rosenbrock import RODAS3, RODAS4

MAX_HEART_RATE_BPM = 250.0
MAX_RR_S = 60.0                 # slower than 1 bpm is not a heart beat
MAX_SAMPLE_RATE_HZ = 100_000.0

METHODS = {'rodas4': K.METHOD_RODAS, 'rodas3': K.METHOD_RODAS, 'ode23s': K.METHOD_ODE23S,
           'rk4': K.METHOD_RK4}
_COEFFICIENTS = {'rodas4': RODAS4, 'rodas3': RODAS3}


def _coefficient_tuple(method: str):
    c = _COEFFICIENTS.get(method, RODAS3)
    return (np.ascontiguousarray(c['a']), np.ascontiguousarray(c['c']), c['m'].copy(), c['e'].copy(),
            c['alpha'].copy(), c['gamma'].copy(), np.array([c['gamma_diag'], c['elo']]))
# the default integrator at rtol 1e-3: per-beat metrics within 2.5e-3 of a 1e-5 s RK4 reference
# (benchmarks/bench_model.py measures it, and the real-time factor)
DEFAULT_RTOL = 1e-3
# tolerances the entry points accept (`af-hemo study --rtol`, the node's rtol parameter): tighter
# than 1e-8 only costs time, looser than DEFAULT_RTOL loses the accuracy quoted above
RTOL_RANGE = (1e-8, DEFAULT_RTOL)
DEFAULT_RK4_DT_S = 5e-5
# absolute tolerances at DEFAULT_RTOL (scaled with rtol): volumes ml, pressures mmHg, inductor
# flows ml/s, leaflet angles rad, angular velocities rad/s. The leaflet's and the volumes' are
# tight because the end-diastolic values are read at mitral closure, on the steep LV pressure
# rise (bench_model, with predictive step control: volumes 0.05 ml -> 0.005 ml halved the p_lved
# error at +3 % steps; a leaflet 0.005 rad off moved p_lved by 4e-3, 0.0005 rad by 2.8e-3). A
# looser inductor-flow tolerance (1.5 ml/s) saved ~12 % of the steps but moved the study's
# P_pas,dias run means by up to 0.25 % (benchmarks/bench_study_accuracy.py), so it stays 0.5
DEFAULT_ATOL = (0.005, 0.05, 0.5, 0.0005, 0.5)
# the block tolerances before that change (issue 15's first integrator, integrator_issue_15_first)
ISSUE_15_FIRST_ATOL = (0.05, 0.05, 0.5, 0.0005, 0.5)


def integrator_before_issue_15(rtol: float) -> dict:
    """Simulator keywords that reproduce the integrator before issue 15 at ``rtol`` (RODAS4,
    leaflet stops only clamped after the step, step growth after a rejection, the leaflet
    tolerances then), for benchmarks that measure old against new in one run."""
    scale = rtol / DEFAULT_RTOL
    return dict(method='rodas4', locate_stops=False, hold_after_reject=False, predictive=False,
                atol=tuple(a * scale for a in (0.05, 0.05, 0.5, 0.005, 5.0)))


def integrator_issue_15_first(rtol: float) -> dict:
    """Simulator keywords of issue 15's first integrator at ``rtol`` (RODAS3, leaflet stops
    located, no predictive step control, ISSUE_15_FIRST_ATOL), for benchmarks."""
    scale = rtol / DEFAULT_RTOL
    return dict(predictive=False, atol=tuple(a * scale for a in ISSUE_15_FIRST_ATOL))


# integrator tolerance for finding steady states: the beat-to-beat jitter of the adaptive steps
# (~rtol/10 on a metric) stays below STEADY_STATE_TOL_FLOOR, the smallest tolerance honoured
STEADY_STATE_RTOL = 1e-5
STEADY_STATE_TOL_FLOOR = 1e-5


def check_rtol(rtol) -> float:
    """``rtol`` as float, or ValueError unless it is a finite number in RTOL_RANGE."""
    if isinstance(rtol, bool):
        raise ValueError(f'rtol must be a number, got {rtol!r}')
    try:
        r = float(rtol)
    except (TypeError, ValueError):
        raise ValueError(f'rtol must be a number, got {rtol!r}') from None
    if not (math.isfinite(r) and RTOL_RANGE[0] <= r <= RTOL_RANGE[1]):
        raise ValueError(f'rtol must be in [{RTOL_RANGE[0]:g}, {RTOL_RANGE[1]:g}], got {rtol!r}')
    return r


class NumericalInstabilityError(RuntimeError):
    """The integration produced a non-finite state (or the step size collapsed)."""

    def __init__(self, message: str, beat_index: int, t: float):
        super().__init__(message)
        self.beat_index = beat_index
        self.t = t


@dataclass(frozen=True)
class BeatResult:
    """One simulated beat."""
    metrics: BeatMetrics
    t: np.ndarray                 # sample times [s] on the global grid k / sample_rate_hz
    samples: np.ndarray           # (n_samples, len(SIGNAL_NAMES)), column order SIGNAL_NAMES
    first_sample_index: int       # global index k of the first sample


def check_rr(rr_s) -> float:
    try:
        rr = float(rr_s)
    except (TypeError, ValueError):
        raise ValueError(f'rr_s must be a number, got {rr_s!r}') from None
    if not math.isfinite(rr) or rr <= 0.0:
        raise ValueError(f'rr_s must be a finite positive duration [s], got {rr_s!r} (heart rate <= 0)')
    if 60.0 / rr > MAX_HEART_RATE_BPM:
        raise ValueError(f'rr_s={rr:g} s is a heart rate of {60.0 / rr:.1f} bpm, above '
                         f'{MAX_HEART_RATE_BPM:g} bpm')
    if rr > MAX_RR_S:
        raise ValueError(f'rr_s={rr:g} s is longer than {MAX_RR_S:g} s')
    return rr


class Simulator:
    """The K&S patient advanced one beat at a time.

    Parameters
    ----------
    parameters: the parameter set (default: the calibrated resting set).
    atria_active: True = sinus rhythm (P-wave atrial contraction), False = AF (passive atria).
    initial_state: optional 22-vector (circulation.STATE_NAMES order); default: K&S initial state
        scaled to parameters.stressed_volume_ml.
    method: 'rodas3' (default), 'rodas4', 'ode23s' (adaptive Rosenbrock methods) or 'rk4'
        (fixed step dt_s, a reference; explicit, stable only for dt_s <~ 1.7e-4 s).
    rtol: relative tolerance of the adaptive methods; atol: absolute tolerances by state block
        (volumes ml, pressures mmHg, inductor flows ml/s, angles rad, angular velocities rad/s),
        default DEFAULT_ATOL scaled by rtol/DEFAULT_RTOL; norm: 'max' or 'rms' error norm;
        h_max_s: largest adaptive step [s]; locate_stops: redo a step in which a leaflet reaches
        its stop up to that instant (default) instead of only clamping after it;
        hold_after_reject: no step growth right after a rejected step (default); predictive:
        Gustafsson's predictive step-size control (default) or the standard controller only.
        The settings before issue 15: integrator_before_issue_15(rtol); issue 15's first
        integrator: integrator_issue_15_first(rtol).
    """

    def __init__(self, parameters: Parameters | None = None, atria_active: bool = True,
                 initial_state: np.ndarray | None = None, method: str = 'rodas3',
                 rtol: float = DEFAULT_RTOL, dt_s: float = DEFAULT_RK4_DT_S, h_max_s: float = 5e-3,
                 atol=None, norm: str = 'max', locate_stops: bool = True, hold_after_reject: bool = True,
                 predictive: bool = True):
        if method not in METHODS:
            raise ValueError(f'method must be one of {sorted(METHODS)}, got {method!r}')
        for name, v in (('rtol', rtol), ('dt_s', dt_s), ('h_max_s', h_max_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a positive number, got {v!r}')
        self._params = default_parameters() if parameters is None else parameters
        if not isinstance(self._params, Parameters):
            raise ValueError('parameters must be a Parameters instance')
        self._atria_active = bool(atria_active)
        self._custom_initial = None
        if initial_state is not None:
            y0 = np.array(initial_state, dtype=float)
            if y0.shape != (N_STATE,) or not np.all(np.isfinite(y0)):
                raise ValueError(f'initial_state must be {N_STATE} finite numbers')
            self._custom_initial = y0
        self._opts = np.zeros(K.N_OPTS)
        self._opts[K.O_METHOD] = METHODS[method]
        self._opts[K.O_H_FIXED] = dt_s
        self._opts[K.O_RTOL] = rtol
        for key, value in zip((K.O_ATOL_V, K.O_ATOL_P, K.O_ATOL_Q, K.O_ATOL_TH, K.O_ATOL_OM),
                              atol if atol is not None else DEFAULT_ATOL):
            self._opts[key] = value * (rtol / DEFAULT_RTOL if atol is None else 1.0)
        self._opts[K.O_NORM] = 1.0 if norm == 'rms' else 0.0
        self._coef = _coefficient_tuple(method)
        self._opts[K.O_ELO] = 3.0 if method == 'ode23s' else float(self._coef[6][1])
        self._opts[K.O_H_MAX] = dt_s if method == 'rk4' else h_max_s
        self._opts[K.O_H_INIT] = 1e-4
        self._opts[K.O_LOCATE_STOPS] = float(locate_stops)
        self._opts[K.O_HOLD_AFTER_REJECT] = float(hold_after_reject)
        self._opts[K.O_PREDICTIVE] = float(predictive)
        self._pending: Parameters | None = None
        self._prm = pack_parameters(self._params)
        self._timing = self._timing_vector(self._params)
        self.reset()

    # ---------------------------------------------------------------- properties
    @property
    def t(self) -> float:
        """Simulation time [s] (start of the next beat)."""
        return self._t

    @property
    def beat_index(self) -> int:
        """Index of the next beat to be simulated (0 = first)."""
        return self._beat_index

    @property
    def state(self) -> np.ndarray:
        """Copy of the 22-state vector (circulation.STATE_NAMES order)."""
        return self._y.copy()

    @property
    def parameters(self) -> Parameters:
        """Parameter set of the next beat."""
        return self._pending if self._pending is not None else self._params

    @property
    def atria_active(self) -> bool:
        return self._atria_active

    def circulating_volume_ml(self) -> float:
        return float(compliances(self._params) @ self._y)

    # ---------------------------------------------------------------- control
    def set_parameters(self, parameters: Parameters) -> None:
        """Use `parameters` from the next step_beat on.

        At the switch each compliance keeps its volume (p -> p·C_old/C_new) and the systemic
        veins take up the difference to the new set's stressed_volume_ml, so the circulating
        volume always equals the parameter set's (the steady state does not depend on the path).
        """
        if not isinstance(parameters, Parameters):
            raise ValueError('parameters must be a Parameters instance')
        self._pending = parameters

    def set_atria_active(self, active: bool) -> None:
        """True: sinus rhythm atrial contraction from the next beat; False: passive atria (AF)."""
        self._atria_active = bool(active)

    def reset(self) -> None:
        """Back to the initial state at t = 0, beat 0 (pending parameters are applied)."""
        self._apply_pending(convert_state=False)
        self._y = (self._custom_initial.copy() if self._custom_initial is not None
                   else initial_state(self._params))
        self._t = 0.0
        self._beat_index = 0
        self._pw_prev = np.array([-1e9, 0.0])
        self._carry = np.zeros(K.N_CARRY)
        self._rr_mean = math.nan          # running-mean RR of the timing law (timing_rr)

    def reset_to_steady_state(self, rr_s: float | None = None, tol: float = 1e-4,
                              max_beats: int = 3000) -> int:
        """Put the patient in its periodic steady state at constant RR (default 60/70 s).

        From the initial state, constant-RR beats are integrated with a tight tolerance
        (STEADY_STATE_RTOL, independent of this simulator's own) until run_to_steady_state sees
        the window-mean beat metrics change by less than `tol` (relative; values below
        STEADY_STATE_TOL_FLOOR = 1e-5 are raised to it, the resolution of that integration);
        that state becomes the current one, with t = 0 and beat_index = 0. Returns the number
        of beats it took; RuntimeError if max_beats pass."""
        rr = check_rr(60.0 / 70.0 if rr_s is None else rr_s)
        tol = max(float(tol), STEADY_STATE_TOL_FLOOR)
        self._apply_pending(convert_state=False)
        probe = Simulator(self._params, atria_active=self._atria_active,
                          initial_state=self._custom_initial, rtol=STEADY_STATE_RTOL)
        n = run_to_steady_state(probe, rr, tol=tol, max_beats=max_beats)
        self.reset()
        self._y = probe._y.copy()
        self._carry = probe._carry.copy()
        self._pw_prev = probe._pw_prev.copy()
        self._rr_mean = probe._rr_mean
        if self._pw_prev[1] > 0.0:      # keep the P-wave that straddles into the next beat
            self._pw_prev[0] -= probe._t
        return n

    # ---------------------------------------------------------------- stepping
    def step_beat(self, rr_s: float, sample_rate_hz: float | None = None) -> BeatResult:
        """Advance exactly one beat of duration rr_s [s]; samples on the global grid if asked."""
        rr = check_rr(rr_s)
        if sample_rate_hz is None:
            times = np.empty(0)
            k0 = 0
        else:
            fs = float(sample_rate_hz)
            if not math.isfinite(fs) or not 0.0 < fs <= MAX_SAMPLE_RATE_HZ:
                raise ValueError(f'sample_rate_hz must be in (0, {MAX_SAMPLE_RATE_HZ:g}], got {sample_rate_hz!r}')
            t_end = self._t + rr
            k0 = math.ceil(self._t * fs)
            k1 = math.ceil(t_end * fs)
            times = np.arange(k0, k1, dtype=np.float64) / fs
        samples = np.empty((times.shape[0], N_SIGNAL))
        rows = self._run(np.array([rr]), times, samples)
        m = beat_metrics_from_row(rows[0], self._beat_index - 1)
        return BeatResult(metrics=m, t=times, samples=samples, first_sample_index=int(k0))

    def run_beats(self, rr_array) -> np.ndarray:
        """Fast path: advance len(rr_array) beats without samples.

        Returns a structured array with one record per beat and fields METRIC_NAMES.
        """
        rr = np.array(rr_array, dtype=np.float64).ravel()
        if rr.size == 0:
            return np.empty(0, dtype=METRICS_DTYPE)
        bad = ~np.isfinite(rr) | (rr <= 0.0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f'rr_array[{i}]={rr[i]!r}: RR must be a finite positive duration [s]')
        hr = 60.0 / rr
        if (hr > MAX_HEART_RATE_BPM).any() or (rr > MAX_RR_S).any():
            i = int(np.flatnonzero((hr > MAX_HEART_RATE_BPM) | (rr > MAX_RR_S))[0])
            check_rr(rr[i])
        first = self._beat_index
        rows = self._run(rr, np.empty(0), np.empty((0, N_SIGNAL)))
        return metrics_array(rows, first)

    # ---------------------------------------------------------------- internals
    @staticmethod
    def _timing_vector(p: Parameters) -> np.ndarray:
        # order: heart.TIMING_* indices
        return np.array([p.T_vcp_1s, p.T_vrp_1s, p.T_pwb_1s, p.T_pww_1s, p.timing_exponent,
                         p.atrial_timing_exponent, p.atrial_width_exponent])

    def _timing_rr(self, rr: np.ndarray) -> np.ndarray:
        """The RR that sets each beat's activation durations (Parameters.timing_rr): the beat's own,
        or the exponential running mean m_n = m_(n-1) + (rr_n - m_(n-1))/N, current beat included
        (m starts at the first beat's RR after a reset). Updates the running-mean state."""
        p = self._params
        if p.timing_rr == 'beat':
            return rr
        a = 1.0 / p.timing_rr_beats
        m = rr[0] if not math.isfinite(self._rr_mean) else self._rr_mean
        out = np.empty_like(rr)
        for i, r in enumerate(rr):          # a few thousand beats at most per call: cheap
            m += a * (float(r) - m)
            out[i] = m
        return out

    def _apply_pending(self, convert_state: bool) -> None:
        if self._pending is None:
            return
        new = self._pending
        if convert_state:
            c_old = compliances(self._params)
            c_new = compliances(new)
            y = self._y.copy()
            y[4:10] *= c_old[4:10] / c_new[4:10]
            deficit = new.stressed_volume_ml - float(c_new @ y)
            y[I_PSVN] += deficit / new.C_svn
            self._y = y
        self._params = new
        self._prm = pack_parameters(new)
        self._timing = self._timing_vector(new)
        self._pending = None

    def _run(self, rr: np.ndarray, times: np.ndarray, samples: np.ndarray) -> np.ndarray:
        self._apply_pending(convert_state=True)
        rows = np.zeros((rr.shape[0], N_METRIC_ROW))
        y = self._y.copy()
        pw = self._pw_prev.copy()
        carry = self._carry.copy()
        rr_mean_before = self._rr_mean
        rr_t = self._timing_rr(rr)
        status, n_done, t_out = K.run_beats_kernel(y, self._t, rr, rr_t, self._prm, self._timing,
                                                   self._atria_active, pw, carry, times, samples,
                                                   rows, self._opts, self._coef)
        # commit the completed beats (kernel restored y/carry to the failed beat's start)
        t_done = self._t
        for r in rr[:n_done]:
            t_done = t_done + float(r)      # same summation order as the kernel
        self._y = y
        self._carry = carry
        if n_done:
            self._pw_prev = pw
        self._t = t_done
        self._beat_index += n_done
        if self._params.timing_rr != 'beat':
            self._rr_mean = float(rr_t[n_done - 1]) if n_done else rr_mean_before
        if status != K.STATUS_OK:
            reason = 'non-finite state' if status == K.STATUS_NONFINITE else 'step size underflow'
            raise NumericalInstabilityError(
                f'{reason} in beat {self._beat_index} at t={t_out:.6f} s', self._beat_index, t_out)
        return rows


_STEADY_FIELDS = ('v_lved', 'v_lves', 'p_lved', 'p_laed', 'p_sas_mean', 'p_pas_mean', 'p_pvn_mean',
                  'p_sas_syst', 'p_sas_dias')


def run_to_steady_state(sim: Simulator, rr_s: float, tol: float | None = None,
                        max_beats: int = 3000, window: int = 5) -> int:
    """Run constant-RR beats until the beat metrics stop changing: the mean of the last `window`
    beats and of the `window` before differ by less than tol (relative) in every one of
    v_lved, v_lves, p_lved, p_laed, p_sas_mean, p_pas_mean, p_pvn_mean, p_sas_syst, p_sas_dias.
    Default tol: max(1e-4, rtol/3) of the simulator (the adaptive steps jitter each beat's
    metrics by about rtol/10). Returns the number of beats run; RuntimeError if not reached."""
    rr = check_rr(rr_s)
    if tol is None:
        tol = max(1e-4, sim._opts[K.O_RTOL] / 3.0)
    hist = []
    change = float('inf')
    for n in range(1, max_beats + 1):
        m = sim.run_beats([rr])
        hist.append([float(m[f][0]) for f in _STEADY_FIELDS])
        if n >= 2 * window:
            a = np.mean(hist[-window:], axis=0)
            b = np.mean(hist[-2 * window:-window], axis=0)
            change = float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)))
            if change < tol:
                return n
    raise RuntimeError(f'no steady state within {max_beats} beats at RR={rr:g} s (last change {change:.2e})')
