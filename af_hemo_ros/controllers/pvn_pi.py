"""P_pvn-limiting PI controller: hold pulmonary venous pressure under a limit, keep CO up.

In the model a faster ventricular rate raises cardiac output and pulmonary venous pressure
(P_pvn, the pressure behind the left heart: dyspnoea, pulmonary congestion). This controller
starts from the exercise rule's rate (feed-forward: resting rate + 20/40/60 bpm at 4/6/8 METs)
and trims it with a PI term on the beat-averaged P_pvn, so the rate is backed off just enough
to keep P_pvn at ``pvn_limit_mmhg - margin_mmhg``, and never more (CO stays as high as the
limit allows).

Control law, evaluated once per beat k with dt = rr_k (simulation seconds):

    p_f    += dt / (filter_tau_s + dt) * (p_pvn_mean_k - p_f)     first-order filter of P_pvn
    e       = (pvn_limit_mmhg - margin_mmhg) - p_f                 > 0: headroom, < 0: too high
    ff      = exercise_heart_rate(resting_bpm, met_k)              feed-forward [bpm]
    u_raw   = ff + kp * e + I
    u_sat   = clamp(u_raw, max(min_bpm, ff - max_backoff_bpm), min(max_bpm, ff + max_boost_bpm))
    u       = u_prev + clamp(u_sat - u_prev, -slew * dt, +slew * dt)   rate limit [bpm/s]
    I      += ki * e * dt    only if u == u_raw or the error would move u_raw back towards u
    I       = clamp(I, -max_backoff_bpm, +max_boost_bpm)

Anti-windup is conditional integration: while the output is held by the clamp or by the slew
limit, the integral is not allowed to grow further in the direction that is being cut. With
the default max_boost_bpm = 0 the controller never goes above the exercise rule (at rest it
simply follows it); set max_boost_bpm > 0 to let it use P_pvn headroom for more rate and CO.
The command is re-sent every command_period_s; between beats it holds.
"""
from __future__ import annotations

from af_hemo_msgs.msg import BeatMetrics
from af_hemo_ros.controllers.base import RateController, float_parameter, run_controller
from af_hemo_ros.model import exercise_heart_rate


def clamp(x: float, low: float, high: float) -> float:
    return min(max(x, low), high)


class PvnPiController(RateController):
    """PI on the filtered beat-mean P_pvn around an exercise-rule feed-forward."""

    # name: (default, low, high, unit, description)
    GAINS = {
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

    def __init__(self, node_name: str = 'pvn_pi_controller', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        for name, (default, low, high, unit, text) in self.GAINS.items():
            setattr(self, name, self.declare_float(
                name, default, float_parameter(text, low, high, unit=unit)))
        self.add_post_set_parameters_callback(self._store_gains)
        self.pvn_filtered_mmhg: float | None = None
        self.integral_bpm = 0.0
        self.feedforward_bpm: float | None = None
        self.output_bpm: float | None = None

    def compute_rate_bpm(self) -> float | None:
        return self.output_bpm

    def on_beat(self, msg: BeatMetrics) -> None:
        dt = msg.rr_s
        if self.pvn_filtered_mmhg is None:
            self.pvn_filtered_mmhg = msg.p_pvn_mean
        else:
            self.pvn_filtered_mmhg += dt / (self.filter_tau_s + dt) * (
                msg.p_pvn_mean - self.pvn_filtered_mmhg)
        error = (self.pvn_limit_mmhg - self.margin_mmhg) - self.pvn_filtered_mmhg
        resting = self.resting_bpm if self.resting_bpm > 0 else msg.resting_heart_rate_bpm
        ff = exercise_heart_rate(resting_bpm=resting, met=msg.met)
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

    def _store_gains(self, params) -> None:
        for p in params:
            if p.name in self.GAINS:
                setattr(self, p.name, float(p.value))


def main(args: list[str] | None = None) -> int:
    return run_controller(PvnPiController, args)


if __name__ == '__main__':
    raise SystemExit(main())
