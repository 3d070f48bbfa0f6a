"""Fixed-rate controller: commands one constant mean ventricular rate, whatever the patient does.

The simplest closed loop (rate control to a fixed target, or a fixed-rate pacemaker with
``rhythm: paced``). Parameter ``target_bpm`` may be changed at run time
(``ros2 param set /fixed_rate_controller target_bpm 85``).
"""
from __future__ import annotations

from af_hemo_ros.controllers.base import RateController, float_parameter, run_controller
from af_hemo_ros.controllers.laws import FixedRateLaw


class FixedRateController(RateController):
    """Publishes ``target_bpm`` on <patient>/heart_rate_command every command_period_s
    (the law: :class:`~af_hemo_ros.controllers.laws.FixedRateLaw`)."""

    def __init__(self, node_name: str = 'fixed_rate_controller', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        default, low, high, unit, text = FixedRateLaw.PARAMETERS['target_bpm']
        self.target_bpm = self.declare_float(
            'target_bpm', default, float_parameter(text, low, high, unit=unit))
        self.law = FixedRateLaw(target_bpm=self.target_bpm)
        self.add_post_set_parameters_callback(self._on_target_change)

    def compute_rate_bpm(self) -> float:
        return self.law.rate_bpm()

    def _on_target_change(self, params) -> None:
        for p in params:
            if p.name == 'target_bpm':
                self.target_bpm = self.law.target_bpm = float(p.value)


def main(args: list[str] | None = None) -> int:
    return run_controller(FixedRateController, args)


if __name__ == '__main__':
    raise SystemExit(main())
