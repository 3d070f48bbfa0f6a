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
from af_hemo_ros.controllers.laws import PvnPiLaw


class PvnPiController(RateController):
    """PI on the filtered beat-mean P_pvn around an exercise-rule feed-forward.

    The law itself is :class:`~af_hemo_ros.controllers.laws.PvnPiLaw` (ROS-free, also used by
    ``af-hemo cohort run``); this node declares its gains as parameters and feeds it beats.
    """

    # name: (default, low, high, unit, description)
    GAINS = PvnPiLaw.PARAMETERS

    def __init__(self, node_name: str = 'pvn_pi_controller', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        for name, (default, low, high, unit, text) in self.GAINS.items():
            setattr(self, name, self.declare_float(
                name, default, float_parameter(text, low, high, unit=unit)))
        self.law = PvnPiLaw(min_bpm=self.min_bpm, max_bpm=self.max_bpm,
                            **{name: getattr(self, name) for name in self.GAINS})
        self.add_post_set_parameters_callback(self._store_gains)

    # the law's state, for inspection
    pvn_filtered_mmhg = property(lambda self: self.law.pvn_filtered_mmhg)
    integral_bpm = property(lambda self: self.law.integral_bpm)
    feedforward_bpm = property(lambda self: self.law.feedforward_bpm)
    output_bpm = property(lambda self: self.law.output_bpm)

    def compute_rate_bpm(self) -> float | None:
        return self.law.rate_bpm()

    def on_beat(self, msg: BeatMetrics) -> None:
        self.law.min_bpm, self.law.max_bpm = self.min_bpm, self.max_bpm   # may change at run time
        self.law.on_beat(msg)

    def _store_gains(self, params) -> None:
        for p in params:
            if p.name in self.GAINS:
                setattr(self, p.name, float(p.value))
                setattr(self.law, p.name, float(p.value))


def main(args: list[str] | None = None) -> int:
    return run_controller(PvnPiController, args)


if __name__ == '__main__':
    raise SystemExit(main())
