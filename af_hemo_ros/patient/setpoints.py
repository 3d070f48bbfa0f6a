"""What the patient is asked to do: exercise level, resting heart rate, commanded rate.

ROS-free bookkeeping used by the node. All times are SIMULATION times [s].

* MET and resting heart rate move along linear ramps (:class:`LinearRamp`): a change starts
  from the value in effect when it is accepted and reaches its target ``ramp_s`` seconds of
  simulation time later (``ramp_s = 0``: a step). The model samples the ramp once per beat, at
  the beat's start, so the patient changes in per-beat steps that follow the line.
* The mean ventricular rate of a beat comes, in order of precedence, from
  1. a controller's ``heart_rate_command`` while commands keep arriving (each command is valid
     for ``command_timeout_s`` of simulation time after it arrived),
  2. the resting rate itself when ``hold`` is set (SetHeartRate.hold),
  3. the exercise rule ``exercise_heart_rate(resting, met)`` (+20/+40/+60 bpm at 4/6/8 METs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from af_hemo_ros.model.exercise import check_met
from af_hemo_ros.model.simulator import MAX_HEART_RATE_BPM

# Limits on what callers may ask for (validated here so every entry point agrees). The MET
# range is the model's (model/exercise.py MET_RANGE, check_met).
RESTING_HR_RANGE_BPM = (30.0, 190.0)      # +60 bpm at 8 METs stays within the model's 250 bpm
COMMAND_HR_RANGE_BPM = (0.0, MAX_HEART_RATE_BPM)   # (exclusive, inclusive]: the model's HR limit
MAX_RAMP_S = 3600.0


@dataclass(frozen=True)
class LinearRamp:
    """A value moving linearly from ``start`` at ``t_start_s`` to ``target`` over ``duration_s``."""

    start: float
    target: float
    t_start_s: float = 0.0
    duration_s: float = 0.0

    @classmethod
    def constant(cls, value: float) -> 'LinearRamp':
        return cls(value, value)

    def value_at(self, t_s: float) -> float:
        if self.duration_s <= 0.0 or t_s >= self.t_start_s + self.duration_s:
            return self.target
        if t_s <= self.t_start_s:
            return self.start
        fraction = (t_s - self.t_start_s) / self.duration_s
        return self.start + (self.target - self.start) * fraction

    def towards(self, target: float, t_now_s: float, duration_s: float) -> 'LinearRamp':
        """A new ramp from the value in effect at ``t_now_s`` to ``target``."""
        return LinearRamp(self.value_at(t_now_s), target, t_now_s, duration_s)


@dataclass(frozen=True)
class BeatTargets:
    """What one beat is simulated with."""

    met: float
    resting_heart_rate_bpm: float
    mean_heart_rate_bpm: float
    source: str          # 'exercise' | 'hold' | 'command'


def check_finite_in(name: str, value, low: float, high: float, unit: str,
                    low_inclusive: bool = True) -> float:
    """Return ``value`` as float or raise ValueError saying why it is not acceptable."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f'{name} must be finite, got {v!r}')
    below = v < low if low_inclusive else v <= low
    if below or v > high:
        bracket = '[' if low_inclusive else '('
        raise ValueError(f'{name} must be in {bracket}{low:g}, {high:g}] {unit}, got {v:g}'.rstrip())
    return v


def check_ramp(ramp_s) -> float:
    return check_finite_in('ramp_s', ramp_s, 0.0, MAX_RAMP_S, 's')


class Setpoints:
    """Targets for MET and heart rate, ramps, hold flag and the commanded-rate override.

    ``exercise_rule(resting_bpm, met) -> bpm`` is the model's exercise heart-rate rule.
    """

    def __init__(self, met: float, resting_heart_rate_bpm: float,
                 exercise_rule: Callable[[float, float], float], command_timeout_s: float = 5.0):
        self._rule = exercise_rule
        self.met_ramp = LinearRamp.constant(check_met(met))
        self.resting_ramp = LinearRamp.constant(
            check_finite_in('resting_heart_rate_bpm', resting_heart_rate_bpm, *RESTING_HR_RANGE_BPM, 'bpm'))
        self.hold = False
        self.command_timeout_s = float(command_timeout_s)
        self.command_bpm: float | None = None
        self.command_t_s = -math.inf

    # ---- changes ------------------------------------------------------------------------------
    def set_met(self, met, ramp_s, t_now_s: float) -> None:
        met = check_met(met)
        self.met_ramp = self.met_ramp.towards(met, t_now_s, check_ramp(ramp_s))

    def set_resting_heart_rate(self, bpm, ramp_s, t_now_s: float, hold: bool | None = None) -> None:
        bpm = check_finite_in('heart_rate_bpm', bpm, *RESTING_HR_RANGE_BPM, 'bpm')
        self.resting_ramp = self.resting_ramp.towards(bpm, t_now_s, check_ramp(ramp_s))
        if hold is not None:
            self.hold = bool(hold)

    def command(self, bpm, t_now_s: float) -> bool:
        """Accept a commanded mean rate; True if this starts a command period."""
        bpm = check_finite_in('heart_rate_command', bpm, *COMMAND_HR_RANGE_BPM, 'bpm',
                              low_inclusive=False)
        started = self.command_bpm is None
        self.command_bpm = bpm
        self.command_t_s = t_now_s
        return started

    def expire_command(self, t_now_s: float) -> bool:
        """Drop the command if none arrived for ``command_timeout_s``; True if it just expired."""
        if self.command_bpm is not None and t_now_s - self.command_t_s > self.command_timeout_s:
            self.command_bpm = None
            return True
        return False

    # ---- queries ------------------------------------------------------------------------------
    @property
    def command_active(self) -> bool:
        return self.command_bpm is not None

    def at(self, t_s: float) -> BeatTargets:
        """The targets of a beat starting at simulation time ``t_s``."""
        met = self.met_ramp.value_at(t_s)
        resting = self.resting_ramp.value_at(t_s)
        if self.command_bpm is not None:
            return BeatTargets(met, resting, self.command_bpm, 'command')
        if self.hold:
            return BeatTargets(met, resting, resting, 'hold')
        return BeatTargets(met, resting, float(self._rule(resting, met)), 'exercise')

    def final(self) -> BeatTargets:
        """The targets once every ramp has finished (what a caller is told it will get)."""
        return self.at(math.inf)
