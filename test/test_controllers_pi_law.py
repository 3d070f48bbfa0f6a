"""The PI law of pvn_pi_controller on a toy plant, beat by beat (no patient, no spinning).

Toy plant: the beat-mean P_pvn relaxes (time constant 4 s) towards 12 + 0.05 * (HR - 100) mmHg
at rest and 2 mmHg higher at 8 METs; each beat lasts 60/HR s. This checks the law itself:
regulation to the setpoint, conditional-integration anti-windup, the slew limit, the clamps.
"""
import math
import os

import pytest
import rclpy
from rclpy.parameter import Parameter

from af_hemo_msgs.msg import BeatMetrics
from af_hemo_ros.controllers.pvn_pi import PvnPiController
from af_hemo_ros.model import exercise_heart_rate


@pytest.fixture()
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    yield ctx
    rclpy.shutdown(context=ctx)


def make_controller(context, **params):
    values = {'pvn_limit_mmhg': 15.0, 'margin_mmhg': 0.5, **params}
    return PvnPiController(context=context,
                           parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


def simulate(ctrl, met_of_t, seconds, p0=12.0, resting=100.0, pvn_of=None):
    """Close the loop on the toy plant; returns [(t, hr, p_pvn, command)] per beat."""
    pvn_of = pvn_of or (lambda hr, met: 12.0 + 0.05 * (hr - 100.0) + (2.0 if met > 4 else 0.0))
    t, p, log = 0.0, p0, []
    hr = exercise_heart_rate(resting, met_of_t(0.0))
    while t < seconds:
        met = met_of_t(t)
        rr = 60.0 / hr
        p += (1.0 - math.exp(-rr / 4.0)) * (pvn_of(hr, met) - p)
        ctrl.on_beat(BeatMetrics(rr_s=rr, t_start_s=t, met=met, p_pvn_mean=p,
                                 resting_heart_rate_bpm=resting, heart_rate_bpm=60.0 / rr))
        t += rr
        hr = ctrl.compute_rate_bpm()
        log.append((t, rr, p, hr))
    return log


def test_backs_off_to_hold_the_setpoint_at_8_mets(context):
    ctrl = make_controller(context, max_backoff_bpm=60.0)
    try:
        # uncontrolled at 8 METs: 160 bpm -> P_pvn = 12 + 3 + 2 = 17 mmHg > 15
        log = simulate(ctrl, lambda t: 8.0, 120.0)
        late = [row for row in log if row[0] > 80.0]
        assert all(abs(p - 14.5) < 0.1 for _, _, p, _ in late)      # setpoint = 15 - 0.5
        assert all(abs(hr - 110.0) < 2.0 for _, _, _, hr in late)  # 12 + .05 (hr-100) + 2 = 14.5
        assert max(p for _, _, p, _ in log) < 15.0 + 2.0
    finally:
        ctrl.destroy_node()


def test_never_cuts_more_than_max_backoff(context):
    ctrl = make_controller(context, pvn_limit_mmhg=12.0)   # unreachable at 8 METs on this plant
    try:
        log = simulate(ctrl, lambda t: 8.0, 120.0)
        assert min(hr for *_, hr in log) == pytest.approx(160.0 - 40.0)   # default max_backoff_bpm
        assert ctrl.integral_bpm >= -40.0
    finally:
        ctrl.destroy_node()


def test_follows_the_exercise_rule_with_headroom_and_does_not_wind_up(context):
    ctrl = make_controller(context, pvn_limit_mmhg=20.0)
    try:
        log = simulate(ctrl, lambda t: 1.0, 60.0)   # P_pvn 12 mmHg, far below the limit
        assert all(hr == pytest.approx(100.0) for *_, hr in log)
        assert ctrl.integral_bpm == 0.0            # max_boost_bpm = 0: nothing to integrate into
    finally:
        ctrl.destroy_node()


def test_slew_limit_and_recovery_after_exercise(context):
    ctrl = make_controller(context, max_backoff_bpm=60.0, slew_bpm_per_s=2.0)
    try:
        log = simulate(ctrl, lambda t: 8.0 if t < 100.0 else 1.0, 200.0)
        for (t0, _, _, hr0), (t1, rr1, _, hr1) in zip(log, log[1:]):
            assert abs(hr1 - hr0) <= 2.0 * rr1 + 1e-9         # <= slew * dt per beat
        # back at rest with headroom: returns to the exercise rule (100 bpm), no stuck integral
        assert log[-1][3] == pytest.approx(100.0, abs=0.5)
    finally:
        ctrl.destroy_node()


def test_boost_uses_headroom_within_max_boost(context):
    ctrl = make_controller(context, max_boost_bpm=15.0, ki_bpm_per_mmhg_s=2.0)
    try:
        log = simulate(ctrl, lambda t: 1.0, 120.0)
        assert log[-1][3] == pytest.approx(115.0)   # headroom everywhere: capped at rule + boost
    finally:
        ctrl.destroy_node()


def test_rejects_bad_parameters(context):
    with pytest.raises(rclpy.exceptions.InvalidParameterValueException):
        make_controller(context, pvn_limit_mmhg=-3.0)
    with pytest.raises(ValueError, match='min_bpm'):
        make_controller(context, min_bpm=150.0, max_bpm=100.0)
    ctrl = make_controller(context, kp_bpm_per_mmhg=7)          # integers are accepted
    try:
        assert ctrl.kp_bpm_per_mmhg == 7.0
        assert not ctrl.set_parameters([Parameter('max_bpm', value=40.0)])[0].successful
        assert ctrl.set_parameters([Parameter('ki_bpm_per_mmhg_s', value=2)])[0].successful
        assert ctrl.ki_bpm_per_mmhg_s == 2.0
        assert ctrl.get_parameter('use_sim_time').value is True
    finally:
        ctrl.destroy_node()
