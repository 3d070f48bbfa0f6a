"""Closed-loop heart-rate control against the virtual patient.

- ``base``       the control interface: RateController (observe ~/beat, ~/events, ~/state;
                 act on ~/heart_rate_command), run_controller (console-script body)
- ``fixed_rate`` constant target rate
- ``shr_rule``   the paper's SHR rule: 70 bpm + 20/40/60 bpm at 4/6/8 METs
- ``pvn_pi``     PI controller holding pulmonary venous pressure under a limit
- ``scenario``   ``af-hemo scenario FILE.yaml``: protocol runner, controlled vs uncontrolled
- ``scorecard``  the score card (pure numpy)

See docs/controllers.md. Importing this package does not import rclpy.
"""
