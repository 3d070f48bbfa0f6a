"""SHR-rule controller: the paper's slower-resting-rate strategy as a feedback rule.

Commanded rate = resting_bpm + the exercise increment at the patient's current MET
(+20/+40/+60 bpm at 4/6/8 METs, linear in between, 0 at 1 MET; Anselmino et al. 2017), with
resting_bpm = 70 by default. The MET is read from every ``<patient>/beat`` (field ``met``, the
exercise level in effect during that beat, ramps included), so the command follows the
patient's exercise as it happens. Run against an HHR patient (resting 100 bpm), it turns it
into the paper's SHR patient: 70/90/110/130 bpm instead of 100/120/140/160 bpm.
"""
from __future__ import annotations

from af_hemo_ros.controllers.base import RateController, float_parameter, run_controller
from af_hemo_ros.controllers.laws import ShrRuleLaw


class ShrRuleController(RateController):
    """Commands exercise_heart_rate(resting_bpm, met) for the MET of the latest beat
    (the law: :class:`~af_hemo_ros.controllers.laws.ShrRuleLaw`)."""

    def __init__(self, node_name: str = 'shr_rule_controller', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        default, low, high, unit, text = ShrRuleLaw.PARAMETERS['resting_bpm']
        self.resting_bpm = self.declare_float(
            'resting_bpm', default, float_parameter(text, low, high, unit=unit))
        self.law = ShrRuleLaw(resting_bpm=self.resting_bpm)
        self.add_post_set_parameters_callback(self._on_resting_change)

    def compute_rate_bpm(self) -> float | None:
        self.law.met = self.met
        return self.law.rate_bpm()

    def _on_resting_change(self, params) -> None:
        for p in params:
            if p.name == 'resting_bpm':
                self.resting_bpm = self.law.resting_bpm = float(p.value)


def main(args: list[str] | None = None) -> int:
    return run_controller(ShrRuleController, args)


if __name__ == '__main__':
    raise SystemExit(main())
