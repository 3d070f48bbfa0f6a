"""The node says when it cannot keep up with the requested real_time_factor, and when it can again."""
import time

import pytest
from rclpy.parameter import Parameter

from af_hemo_msgs.msg import PatientEvent
from af_hemo_ros.model import Simulator
from af_hemo_ros.patient.keep_up import KeepUpMonitor
from af_hemo_ros.ros.node import VirtualPatientNode
from ros_helpers import RosHarness

NS = 1_000_000_000


def test_monitor_reports_each_change_once():
    m = KeepUpMonitor(window_wall_s=1.0, threshold=0.9)
    assert m.update(0, 0, 10.0) is None                       # window starts
    assert m.update(NS // 2, 5 * NS, 10.0) is None            # window not over
    assert m.update(NS, 10 * NS, 10.0) is None                # 10x: keeping up, nothing to say
    change = m.update(2 * NS, 14 * NS, 10.0)                  # 4x
    assert change.state == 'behind' and change.achieved == pytest.approx(4.0)
    assert m.update(3 * NS, 18 * NS, 10.0) is None            # still behind: said already
    assert m.update(4 * NS, 28 * NS, 10.0).state == 'recovered'
    assert m.update(5 * NS, 30 * NS, 2.0) is None             # new factor: new window
    assert m.update(6 * NS, 32 * NS, 2.0) is None
    assert m.update(7 * NS, 34 * NS, 2.0) is None
    assert m.update(8 * NS, 35 * NS, 2.0).state == 'behind'   # 1x of 2x
    assert m.update(9 * NS, 40 * NS, 50.0) is None            # a new request is judged afresh:
    assert m.update(10 * NS, 60 * NS, 50.0).state == 'behind'  # its own "behind", 20x of 50x
    with pytest.raises(ValueError):
        KeepUpMonitor(threshold=0)


class SlowSimulator(Simulator):
    """Takes 0.5 s of wall time per beat while ``slow``: under ~2x, whatever the machine."""

    slow = True

    def step_beat(self, rr_s, sample_rate_hz=None):
        if SlowSimulator.slow:
            time.sleep(0.5)
        return super().step_beat(rr_s, sample_rate_hz)


def test_the_node_reports_a_factor_it_cannot_reach(capfd):
    SlowSimulator.slow = True
    with RosHarness('keep_up_probe') as ros:
        node = ros.add(VirtualPatientNode(
            context=ros.context, namespace='/keep_up', simulator_factory=SlowSimulator,
            parameter_overrides=[Parameter('real_time_factor', value=5.0),
                                 Parameter('console', value=True)]))
        events = ros.subscribe(PatientEvent, '/keep_up/virtual_patient/events')
        kept = lambda state: [e for e in events if e.kind == 'real_time_factor' and state in e.message]  # noqa: E731
        assert ros.spin_until(lambda: kept('cannot keep up'), 30)
        event = kept('cannot keep up')[0]
        assert event.old_value == '5' and 0 < event.value < 4.5
        assert 'cannot keep up with real_time_factor 5' in capfd.readouterr().out   # console line
        SlowSimulator.slow = False          # the same factor becomes reachable
        assert ros.spin_until(lambda: kept('keeping up'), 60)
        assert len(kept('cannot keep up')) == 1                                   # said once
