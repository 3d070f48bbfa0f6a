"""RR-interval generators: sinus, paced and atrial fibrillation (AF).

All generators share one interface (:class:`RhythmGenerator`):

* ``next_rr(mean_hr_bpm) -> float``: the next beat's RR interval [s] at the given mean heart
  rate; the live node calls this once per beat, with whatever rate exercise or a controller
  commands at that moment.
* ``rr_series(mean_hr_bpm, n=None) -> ndarray``: the next ``n`` RR intervals at once; the mean
  rate is a scalar or one value per beat.

Both draw from the same underlying random stream, so for a given seed the sequence of RR
intervals does not depend on how it is requested (one by one, in chunks or all at once).

AF model (model.md §3.2, Hennig et al. 2006 as used by Scarsoglio 2014 / Anselmino 2017)::

    RR_n  = tau_n + nu_n
    tau_n = mu_G(HR_n) + sigma_G(HR_n) * z_n     z_n: standardized pink (1/f) Gaussian series
    nu_n  = e_n / gamma(HR_n)                    e_n: i.i.d. standard exponential
    mu = 60/HR,  sigma = cv*mu (cv = 0.24),  gamma = -9.2*mu + 14.6  [Hz]
    mu_G = mu - 1/gamma,  sigma_G = sqrt(sigma^2 - 1/gamma^2)     (moment matching)

The underlying state is the standardized sequence (z_n, e_n), which continues across rate
changes; only the beat's own mapping (mu_G, sigma_G, gamma) follows the mean heart rate. So a
changing rate never restarts the 1/f correlation.

Pink noise: FFT spectral shaping (Timmer & König 1995) in blocks of ``block_beats`` beats.
Consecutive blocks are joined by an equal-power crossfade over ``overlap_beats`` beats (see
:class:`PinkNoiseStream`), so the stream is endless, has unit variance everywhere and no step at a
join. The study sets the block to the run length, so a study run is one uninterrupted FFT
realization, exactly standardized; the joins only matter for long live sessions (the default
block of 8192 beats lasts ~1.5 h at 90 bpm).

Rates where the moment-matched Gaussian part vanishes (sigma^2 <= 1/gamma^2, i.e. outside about
49.4..160.8 bpm; with the floor below, outside 49.5..160.5 bpm) get a documented fallback by default: sigma_G is kept at a floor of
``SIGMA_G_FLOOR_FRACTION * sigma`` and the exponential rate is raised to keep mean and SD exact
(gamma_eff = 1/sqrt(sigma^2 - sigma_G^2)); a RuntimeWarning is issued once per generator. With
``out_of_range='raise'`` such rates raise ValueError instead. All eight rates of the paper's
study (70..160 bpm) are inside the feasible range and unaffected.

The Gaussian tail can produce physiologically absurd beats (RR of 0.06 s at 70 bpm about once
in 10^5 beats), which the model rejects (HR > 250 bpm). AF beats are therefore clamped at
``rr_min_s`` (default 0.24 s = 250 bpm; ``rr_min_s=None`` gives the raw EMG): at the study's
rates this touches at most ~0.2 % of beats (130-140 bpm) and moves the mean RR by < 0.01 %.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = [
    'AF_CV', 'AF_GAMMA_SLOPE_HZ_PER_S', 'AF_GAMMA_INTERCEPT_HZ', 'SIGMA_G_FLOOR_FRACTION',
    'MAX_HR_BPM', 'AF_RR_MIN_S', 'AFRRParameters', 'af_rr_parameters', 'af_feasible_hr_range_bpm',
    'PinkNoiseStream', 'RhythmGenerator', 'SinusRhythm', 'PacedRhythm', 'AFRhythm',
    'make_rhythm', 'RHYTHM_KINDS', 'emg_skewness',
]

AF_CV = 0.24                      # sigma/mu of AF RR intervals (A2017)
AF_GAMMA_SLOPE_HZ_PER_S = -9.2    # gamma = slope * mu[s] + intercept  [Hz]
AF_GAMMA_INTERCEPT_HZ = 14.6
SIGMA_G_FLOOR_FRACTION = 0.05     # fallback: Gaussian SD never below 5 % of the total SD
MAX_HR_BPM = 250.0                # same upper limit the model accepts
AF_RR_MIN_S = 60.0 / MAX_HR_BPM   # default AF floor: no beat shorter than the model's 250 bpm limit
DEFAULT_BLOCK_BEATS = 8192
DEFAULT_OVERLAP_BEATS = 256


def _check_hr(mean_hr_bpm) -> np.ndarray:
    hr = np.asarray(mean_hr_bpm, dtype=float)
    if hr.size and not np.all(np.isfinite(hr)):
        raise ValueError(f'mean heart rate must be finite, got {mean_hr_bpm!r}')
    if hr.size and (np.any(hr <= 0.0) or np.any(hr > MAX_HR_BPM)):
        bad = hr[(hr <= 0.0) | (hr > MAX_HR_BPM)].flat[0]
        raise ValueError(f'mean heart rate must be in (0, {MAX_HR_BPM:g}] bpm, got {bad:g}')
    return hr


# --------------------------------------------------------------------------------------------
# AF RR distribution parameters
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class AFRRParameters:
    """EMG parameters at one or many mean heart rates (arrays broadcast like the input).

    mu_s, sigma_s: mean and SD of RR [s]; gamma_hz: exponential rate actually used [1/s];
    mu_g_s, sigma_g_s: the Gaussian part [s]; fallback: True where the moment-matched Gaussian
    part was infeasible and the floor of the module docstring was applied.
    """
    mu_s: np.ndarray
    sigma_s: np.ndarray
    gamma_hz: np.ndarray
    mu_g_s: np.ndarray
    sigma_g_s: np.ndarray
    fallback: np.ndarray


def af_rr_parameters(mean_hr_bpm, cv: float = AF_CV, out_of_range: str = 'fallback') -> AFRRParameters:
    """The EMG parameters (model.md §3.2) for mean heart rate(s) in bpm.

    ``out_of_range='raise'`` raises ValueError where sigma^2 <= 1/gamma^2 (or gamma <= 0);
    ``'fallback'`` applies the sigma_G floor and raises gamma to keep mean and SD exact.
    """
    if out_of_range not in ('fallback', 'raise'):
        raise ValueError(f"out_of_range must be 'fallback' or 'raise', got {out_of_range!r}")
    if not (math.isfinite(cv) and cv > 0.0):
        raise ValueError(f'cv must be a positive number, got {cv!r}')
    hr = _check_hr(mean_hr_bpm)
    mu = 60.0 / hr
    sigma = cv * mu
    gamma_law = AF_GAMMA_SLOPE_HZ_PER_S * mu + AF_GAMMA_INTERCEPT_HZ
    with np.errstate(divide='ignore', invalid='ignore'):
        var_g = sigma ** 2 - np.where(gamma_law > 0.0, 1.0 / gamma_law ** 2, np.inf)
        sigma_g_law = np.sqrt(np.maximum(var_g, 0.0))
    floor = SIGMA_G_FLOOR_FRACTION * sigma
    fallback = ~(sigma_g_law >= floor)
    if out_of_range == 'raise' and np.any(fallback):
        lo, hi = af_feasible_hr_range_bpm(cv)
        bad = hr[fallback].flat[0]
        raise ValueError(
            f'AF RR model infeasible at {bad:g} bpm: sigma^2 <= 1/gamma^2 '
            f'(feasible for about {lo:.1f}..{hi:.1f} bpm at cv = {cv:g})')
    sigma_g = np.where(fallback, floor, sigma_g_law)
    gamma = np.where(fallback, 1.0 / np.sqrt(sigma ** 2 - floor ** 2), gamma_law)
    mu_g = mu - 1.0 / gamma
    return AFRRParameters(mu, sigma, gamma, mu_g, sigma_g, fallback)


def af_feasible_hr_range_bpm(cv: float = AF_CV) -> tuple[float, float]:
    """Heart-rate range [bpm] where the moment-matched Gaussian SD keeps at least the floor.

    Solves (cv*mu)^2 * (1 - f^2) = 1/gamma(mu)^2 for mu, f = SIGMA_G_FLOOR_FRACTION, i.e.
    cv*sqrt(1-f^2)*mu*(a*mu + b) = 1 with a, b the gamma law; two roots in mu.
    """
    a, b = AF_GAMMA_SLOPE_HZ_PER_S, AF_GAMMA_INTERCEPT_HZ
    c = cv * math.sqrt(1.0 - SIGMA_G_FLOOR_FRACTION ** 2)
    # c*a*mu^2 + c*b*mu - 1 = 0
    disc = (c * b) ** 2 + 4.0 * c * a
    if disc <= 0:
        return (math.nan, math.nan)
    r1 = (-c * b + math.sqrt(disc)) / (2 * c * a)
    r2 = (-c * b - math.sqrt(disc)) / (2 * c * a)
    mu_lo, mu_hi = sorted((r1, r2))
    return (60.0 / mu_hi, 60.0 / mu_lo)


def emg_skewness(sigma_g: float, gamma: float) -> float:
    """Skewness of an exponentially modified Gaussian: 2 s^3 (1 + s^2)^-1.5, s = 1/(sigma_G*gamma)."""
    s = 1.0 / (sigma_g * gamma)
    return 2.0 * s ** 3 / (1.0 + s ** 2) ** 1.5


# --------------------------------------------------------------------------------------------
# Endless standardized pink noise
# --------------------------------------------------------------------------------------------

def _pink_block(rng: np.random.Generator, n: int, n_standardize: int | None = None) -> np.ndarray:
    """One FFT-shaped 1/f Gaussian block of length n, standardized to mean 0 and SD 1.

    Complex Gaussian coefficients at f_k = k/n, k = 1..n/2, scaled by f_k^-1/2 (PSD ~ 1/f),
    zero DC, Hermitian symmetry implied by irfft. The Nyquist coefficient is made real.
    The mean and SD used to standardize are those of the first ``n_standardize`` samples
    (default all), so the emitted part of a block is exactly standardized.
    """
    k = np.arange(1, n // 2 + 1)
    scale = (k / n) ** -0.5
    coef = np.zeros(n // 2 + 1, dtype=complex)
    coef[1:] = scale * (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size))
    if n % 2 == 0:
        coef[-1] = coef[-1].real * math.sqrt(2.0)
    x = np.fft.irfft(coef, n)
    head = x[:n if n_standardize is None else n_standardize]
    return (x - head.mean()) / head.std()


class _BufferedStream:
    """An endless sequence served from refillable blocks, so the output depends only on the
    seed, not on how many samples each call takes. Subclasses set ``_buffer`` in ``_refill``."""

    _buffer = np.empty(0)
    _pos = 0

    def _refill(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def take(self, n: int) -> np.ndarray:
        """The next n samples."""
        parts = []
        while n > 0:
            if self._pos >= self._buffer.size:
                self._refill()
                self._pos = 0
            chunk = self._buffer[self._pos:self._pos + n]
            self._pos += chunk.size
            n -= chunk.size
            parts.append(chunk)
        return np.concatenate(parts) if parts else np.empty(0)


class PinkNoiseStream(_BufferedStream):
    """Endless standardized 1/f Gaussian sequence z_0, z_1, ... from one seed.

    It is made of FFT blocks of ``block_beats + overlap_beats`` samples. Block k contributes
    ``block_beats`` output samples; its first ``overlap_beats`` samples are crossfaded with the
    last ``overlap_beats`` samples of block k-1 using weights cos(phi), sin(phi), phi rising from 0
    to pi/2. The blocks are independent, so cos^2 + sin^2 = 1 keeps the variance at 1 through the
    join and there is no step; the 1/f correlation is that of one block (down to f = 1/block)
    and fades out across a join rather than being cut. We chose this over a single long
    pre-generated block because a live session has no known length.

    Each block's emitted samples are standardized over the block, so a run that fits in the
    first block (the study sets ``block_beats`` to the run length) has a Gaussian part with
    exactly mean 0 and SD 1. Over a shorter window the mean of 1/f noise wanders (that is what
    1/f means): e.g. over 3000 of 8192 beats it can sit 0.3-0.4 SD away from 0.
    The output depends only on the seed, not on how many samples are taken per call.
    """

    def __init__(self, rng: np.random.Generator, block_beats: int = DEFAULT_BLOCK_BEATS,
                 overlap_beats: int = DEFAULT_OVERLAP_BEATS):
        if int(block_beats) != block_beats or block_beats < 16:
            raise ValueError(f'block_beats must be an integer >= 16, got {block_beats!r}')
        if int(overlap_beats) != overlap_beats or not 0 <= overlap_beats <= block_beats // 2:
            raise ValueError(f'overlap_beats must be an integer in [0, block_beats/2], got {overlap_beats!r}')
        self._rng = rng
        self.block_beats = int(block_beats)
        self.overlap_beats = int(overlap_beats)
        phi = 0.5 * math.pi * (np.arange(self.overlap_beats) + 0.5) / max(self.overlap_beats, 1)
        self._w_old, self._w_new = np.cos(phi), np.sin(phi)
        self._tail: np.ndarray | None = None
        self._buffer = np.empty(0)
        self._pos = 0

    def _refill(self) -> None:
        raw = _pink_block(self._rng, self.block_beats + self.overlap_beats, self.block_beats)
        out = raw[:self.block_beats].copy()
        if self._tail is not None and self.overlap_beats:
            o = self.overlap_beats
            out[:o] = self._w_old * self._tail + self._w_new * raw[:o]
        self._tail = raw[self.block_beats:]
        self._buffer = out


class _ExponentialStream(_BufferedStream):
    """Endless i.i.d. standard exponential deviates, buffered so call patterns do not matter."""

    def __init__(self, rng: np.random.Generator, block: int = DEFAULT_BLOCK_BEATS):
        self._rng, self._block = rng, block
        self._buffer, self._pos = np.empty(0), 0

    def _refill(self) -> None:
        self._buffer = self._rng.standard_exponential(self._block)


# --------------------------------------------------------------------------------------------
# Generators
# --------------------------------------------------------------------------------------------

class RhythmGenerator:
    """Common interface: ``next_rr(mean_hr_bpm)`` and ``rr_series(mean_hr_bpm, n)``, in seconds.

    Subclasses implement ``_draw(hr_bpm_array) -> rr_s_array`` for consecutive beats.
    """

    kind = 'base'
    #: True when the atria contract (sinus); False for AF (passive atria) — a hint for users.
    atria_active = True

    def __init__(self, seed: int | None = None):
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f'seed must be a non-negative integer or None, got {seed!r}')
        self.seed = None if seed is None else int(seed)
        self.beats_generated = 0
        self.reset()

    def reset(self) -> None:
        """Restart the random stream from the seed (same sequence again)."""
        self.beats_generated = 0

    def next_rr(self, mean_hr_bpm: float) -> float:
        """The next RR interval [s] at this mean heart rate [bpm]."""
        hr = _check_hr(mean_hr_bpm)
        if hr.ndim != 0:
            raise ValueError('next_rr takes one heart rate; use rr_series for arrays')
        return float(self._emit(hr.reshape(1))[0])

    def rr_series(self, mean_hr_bpm, n: int | None = None) -> np.ndarray:
        """The next n RR intervals [s]; ``mean_hr_bpm`` is a scalar or one rate per beat."""
        hr = _check_hr(mean_hr_bpm)
        if hr.ndim == 0:
            if n is None:
                raise ValueError('n is required when mean_hr_bpm is a scalar')
            hr = np.full(self._check_n(n), float(hr))
        else:
            hr = hr.ravel()
            if n is not None and self._check_n(n) != hr.size:
                raise ValueError(f'n = {n} does not match {hr.size} heart rates')
        return self._emit(hr)

    @staticmethod
    def _check_n(n) -> int:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f'n must be a non-negative integer, got {n!r}')
        return int(n)

    def _emit(self, hr: np.ndarray) -> np.ndarray:
        rr = self._draw(hr)
        self.beats_generated += hr.size
        return rr

    def _draw(self, hr: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class PacedRhythm(RhythmGenerator):
    """Regular rhythm at exactly the commanded rate: RR = 60/HR (no randomness)."""

    kind = 'paced'

    def _draw(self, hr):
        return 60.0 / hr


class SinusRhythm(RhythmGenerator):
    """Sinus rhythm: RR = 60/HR, optionally with small pink variability RR = mu*(1 + cv*z_n).

    ``cv = 0`` (default) gives the constant RR of the paper's SR check. A small cv (e.g. 0.07,
    the NSR value in Hunter et al.) adds 1/f heart-rate variability; RR is kept >= 0.5*mu.
    """

    kind = 'sinus'

    def __init__(self, seed: int | None = None, cv: float = 0.0,
                 block_beats: int = DEFAULT_BLOCK_BEATS, overlap_beats: int = DEFAULT_OVERLAP_BEATS):
        if not (math.isfinite(cv) and 0.0 <= cv <= 0.2):
            raise ValueError(f'sinus cv must be in [0, 0.2], got {cv!r}')
        self.cv = float(cv)
        self._block, self._overlap = block_beats, overlap_beats
        super().__init__(seed)

    def reset(self) -> None:
        super().reset()
        self._pink = PinkNoiseStream(np.random.default_rng(self.seed), self._block, self._overlap)

    def _draw(self, hr):
        mu = 60.0 / hr
        if self.cv == 0.0:
            return mu
        return mu * np.maximum(1.0 + self.cv * self._pink.take(hr.size), 0.5)


class AFRhythm(RhythmGenerator):
    """Atrial fibrillation: EMG RR intervals, pink Gaussian part + exponential part (see module doc)."""

    kind = 'af'
    atria_active = False

    def __init__(self, seed: int | None = None, cv: float = AF_CV, out_of_range: str = 'fallback',
                 rr_min_s: float | None = AF_RR_MIN_S,
                 block_beats: int = DEFAULT_BLOCK_BEATS, overlap_beats: int = DEFAULT_OVERLAP_BEATS):
        af_rr_parameters(70.0, cv, out_of_range)     # validates cv and out_of_range
        if rr_min_s is not None and not (math.isfinite(rr_min_s) and 0.0 < rr_min_s < 1.0):
            raise ValueError(f'rr_min_s must be in (0, 1) s or None, got {rr_min_s!r}')
        self.cv, self.out_of_range = float(cv), out_of_range
        self.rr_min_s = None if rr_min_s is None else float(rr_min_s)
        self._block, self._overlap = block_beats, overlap_beats
        super().__init__(seed)

    def reset(self) -> None:
        super().reset()
        pink_seq, exp_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._pink = PinkNoiseStream(np.random.default_rng(pink_seq), self._block, self._overlap)
        self._exp = _ExponentialStream(np.random.default_rng(exp_seq), self._block)
        self._warned = False

    def parameters(self, mean_hr_bpm) -> AFRRParameters:
        """The EMG parameters this generator uses at the given mean rate(s)."""
        return af_rr_parameters(mean_hr_bpm, self.cv, self.out_of_range)

    def _draw(self, hr):
        p = self.parameters(hr)          # raises before consuming randomness if 'raise'
        if not self._warned and np.any(p.fallback):
            lo, hi = af_feasible_hr_range_bpm(self.cv)
            bad = hr[p.fallback].flat[0]
            warnings.warn(
                f'AF RR model: {bad:g} bpm is outside the moment-matched range '
                f'{lo:.1f}..{hi:.1f} bpm; keeping mean and SD, sigma_G floored at '
                f'{SIGMA_G_FLOOR_FRACTION:g}*sigma and gamma raised to {p.gamma_hz[p.fallback].flat[0]:.2f} Hz',
                RuntimeWarning, stacklevel=3)
            self._warned = True
        z = self._pink.take(hr.size)
        e = self._exp.take(hr.size)
        rr = p.mu_g_s + p.sigma_g_s * z + e / p.gamma_hz
        if self.rr_min_s is not None:
            # The Gaussian tail can give absurd beats (down to ~0.06 s at 70 bpm, 1 in 10^5);
            # clamp them at the floor (~0.2 % of beats at 130 bpm, none at 160 bpm).
            rr = np.maximum(rr, self.rr_min_s)
        return rr


RHYTHM_KINDS = {'sinus': SinusRhythm, 'paced': PacedRhythm, 'af': AFRhythm}


def make_rhythm(kind: str, seed: int | None = None, **options) -> RhythmGenerator:
    """Factory: ``make_rhythm('af', seed=1)``; kind in 'sinus', 'paced', 'af'."""
    try:
        cls = RHYTHM_KINDS[kind]
    except KeyError:
        raise ValueError(f'unknown rhythm {kind!r}; choose one of {", ".join(RHYTHM_KINDS)}') from None
    return cls(seed=seed, **options)
