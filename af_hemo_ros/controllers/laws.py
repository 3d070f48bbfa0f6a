"""The control laws of the built-in rate controllers, without ROS: one home for each law.

A law sees the patient's beats (any object with the BeatMetrics fields it reads: ``rr_s``,
``met``, ``p_pvn_mean``, ``resting_heart_rate_bpm``) and says which mean ventricular rate to
command. The ROS nodes (fixed_rate.py, shr_rule.py, pvn_pi.py) hold a law and feed it the
``<patient>/beat`` messages; ``af-hemo cohort run --protocol SCENARIO.yaml`` feeds the same law
the beats of a ROS-free PatientStream (cohort_scenario.py). Clamping to [min_bpm, max_bpm] is
the caller's job (RateController.publish_rate; the cohort loop), as is the command period.
"""
from __future__ import annotations

import math

from af_hemo_ros.model import exercise_heart_rate

# The AF RR generator needs a mean rate inside ~49.4..160.8 bpm (rhythm.py); the defaults
# keep commands inside it. Paced patients accept a wider range: widen min/max_bpm for them.
DEFAULT_MIN_BPM = 50.0
DEFAULT_MAX_BPM = 160.0
RATE_LIMITS_BPM = (20.0, 250.0)          # allowed range of min_bpm / max_bpm
DEFAULT_COMMAND_PERIOD_S = 0.5
COMMAND_PERIOD_RANGE_S = (0.02, 10.0)


def clamp(x: float, low: float, high: float) -> float:
    return min(max(x, low), high)


class RateLaw:
    """Base: PARAMETERS = {name: (default, low, high, unit, description)}."""

    PARAMETERS: dict[str, tuple] = {}

    def __init__(self, min_bpm: float = DEFAULT_MIN_BPM, max_bpm: float = DEFAULT_MAX_BPM, **values):
        unknown = sorted(set(values) - set(self.PARAMETERS))
        if unknown:
            raise ValueError(f'unknown parameter(s) {", ".join(unknown)}')
        for name, (default, low, high, unit, _text) in self.PARAMETERS.items():
            setattr(self, name, check_value(name, values.get(name, default), low, high, unit))
        self.min_bpm = check_value('min_bpm', min_bpm, *RATE_LIMITS_BPM, 'bpm')
        self.max_bpm = check_value('max_bpm', max_bpm, *RATE_LIMITS_BPM, 'bpm')
        if self.min_bpm > self.max_bpm:
            raise ValueError(f'min_bpm ({self.min_bpm}) must not exceed max_bpm ({self.max_bpm})')
        self.met: float | None = None

    def on_beat(self, beat) -> None:
        self.met = beat.met

    def rate_bpm(self) -> float | None:
        """The rate to command now [bpm]; None = send nothing."""
        raise NotImplementedError


def check_value(name: str, value, low: float, high: float, unit: str = '') -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    if not low <= value <= high:
        raise ValueError(f'{name} must be in [{low:g}, {high:g}] {unit}, got {value:g}'.rstrip())
    return float(value)


class FixedRateLaw(RateLaw):
    """One constant rate, whatever the patient does."""

    PARAMETERS = {'target_bpm': (90.0, 20.0, 250.0, 'bpm', 'the constant mean ventricular rate commanded')}

    def rate_bpm(self) -> float:
        return self.target_bpm


class ShrRuleLaw(RateLaw):
    """The paper's SHR rule: resting_bpm + 20/40/60 bpm at 4/6/8 METs at the latest beat's MET."""

    PARAMETERS = {'resting_bpm': (70.0, 30.0, 190.0, 'bpm', 'resting (1 MET) rate of the rule')}

    def rate_bpm(self) -> float | None:
        if self.met is None:          # no beat seen yet: the MET is unknown, send nothing
            return None
        return exercise_heart_rate(resting_bpm=self.resting_bpm, met=self.met)


class PvnPiLaw(RateLaw):
    """PI on the filtered beat-mean P_pvn around an exercise-rule feed-forward (pvn_pi.py)."""

    PARAMETERS = {
        'pvn_limit_mmhg': (15.0, 5.0, 40.0, 'mmHg', 'pulmonary venous pressure limit'),
        'margin_mmhg': (0.5, 0.0, 10.0, 'mmHg', 'setpoint = pvn_limit_mmhg - margin_mmhg'),
        'kp_bpm_per_mmhg': (10.0, 0.0, 100.0, 'bpm/mmHg', 'proportional gain'),
        'ki_bpm_per_mmhg_s': (4.0, 0.0, 100.0, 'bpm/(mmHg s)', 'integral gain'),
        'filter_tau_s': (3.0, 0.0, 60.0, 's', 'time constant of the P_pvn low-pass filter'),
        'resting_bpm': (0.0, 0.0, 200.0, 'bpm',
                        'resting rate of the feed-forward rule; 0 = the patient\'s own'),
        'max_backoff_bpm': (40.0, 0.0, 150.0, 'bpm', 'largest cut below the exercise rule'),
        'max_boost_bpm': (0.0, 0.0, 100.0, 'bpm', 'largest rise above the exercise rule'),
        'slew_bpm_per_s': (5.0, 0.1, 100.0, 'bpm/s', 'rate limit of the command'),
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.pvn_filtered_mmhg: float | None = None
        self.integral_bpm = 0.0
        self.feedforward_bpm: float | None = None
        self.output_bpm: float | None = None

    def rate_bpm(self) -> float | None:
        return self.output_bpm

    def on_beat(self, beat) -> None:
        super().on_beat(beat)
        dt = beat.rr_s
        if self.pvn_filtered_mmhg is None:
            self.pvn_filtered_mmhg = beat.p_pvn_mean
        else:
            self.pvn_filtered_mmhg += dt / (self.filter_tau_s + dt) * (
                beat.p_pvn_mean - self.pvn_filtered_mmhg)
        error = (self.pvn_limit_mmhg - self.margin_mmhg) - self.pvn_filtered_mmhg
        resting = self.resting_bpm if self.resting_bpm > 0 else beat.resting_heart_rate_bpm
        ff = exercise_heart_rate(resting_bpm=resting, met=beat.met)
        self.feedforward_bpm = ff

        u_raw = ff + self.kp_bpm_per_mmhg * error + self.integral_bpm
        low = max(self.min_bpm, ff - self.max_backoff_bpm)
        high = min(self.max_bpm, ff + self.max_boost_bpm)
        u_sat = clamp(u_raw, low, high)
        previous = ff if self.output_bpm is None else self.output_bpm
        step = self.slew_bpm_per_s * dt
        u = previous + clamp(u_sat - previous, -step, step)

        held_above = u < u_raw and error > 0   # output held below what PI asks, PI wants more
        held_below = u > u_raw and error < 0   # output held above what PI asks, PI wants less
        if not (held_above or held_below):
            self.integral_bpm = clamp(self.integral_bpm + self.ki_bpm_per_mmhg_s * error * dt,
                                      -self.max_backoff_bpm, self.max_boost_bpm)
        self.output_bpm = u


# scenario 'type' -> law class (the ROS-free counterparts of scenario.CONTROLLERS)
LAWS = {'fixed_rate': FixedRateLaw, 'shr_rule': ShrRuleLaw, 'pvn_pi': PvnPiLaw}
