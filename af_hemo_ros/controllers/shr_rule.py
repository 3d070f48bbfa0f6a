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
from af_hemo_ros.model import exercise_heart_rate


class ShrRuleController(RateController):
    """Commands exercise_heart_rate(resting_bpm, met) for the MET of the latest beat."""

    def __init__(self, node_name: str = 'shr_rule_controller', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.resting_bpm = self.declare_float(
            'resting_bpm', 70.0,
            float_parameter('resting (1 MET) rate of the rule', 30.0, 190.0, unit='bpm'))
        self.add_post_set_parameters_callback(self._on_resting_change)

    def compute_rate_bpm(self) -> float | None:
        if self.met is None:  # no beat seen yet: the MET is unknown, send nothing
            return None
        return exercise_heart_rate(resting_bpm=self.resting_bpm, met=self.met)

    def _on_resting_change(self, params) -> None:
        for p in params:
            if p.name == 'resting_bpm':
                self.resting_bpm = float(p.value)


def main(args: list[str] | None = None) -> int:
    return run_controller(ShrRuleController, args)


if __name__ == '__main__':
    raise SystemExit(main())
