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
    with pytest.raises(ValueError):
        KeepUpMonitor(threshold=0)


class SlowSimulator(Simulator):
    """Takes 40 ms of wall time per beat: at most ~20x, whatever the machine."""

    def step_beat(self, rr_s, sample_rate_hz=None):
        time.sleep(0.04)
        return super().step_beat(rr_s, sample_rate_hz)


def test_the_node_reports_a_factor_it_cannot_reach(capfd):
    with RosHarness('keep_up_probe') as ros:
        node = ros.add(VirtualPatientNode(
            context=ros.context, namespace='/keep_up', simulator_factory=SlowSimulator,
            parameter_overrides=[Parameter('real_time_factor', value=100.0),
                                 Parameter('console', value=True)]))
        events = ros.subscribe(PatientEvent, '/keep_up/virtual_patient/events')
        kept = lambda state: [e for e in events if e.kind == 'real_time_factor' and state in e.message]  # noqa: E731
        assert ros.spin_until(lambda: kept('cannot keep up'), 30)
        event = kept('cannot keep up')[0]
        assert event.old_value == '100' and 0 < event.value < 50
        assert 'cannot keep up with real_time_factor 100' in capfd.readouterr().out   # console line
        assert all(r.successful for r in ros.set_parameters('/keep_up/virtual_patient', real_time_factor=1.0))
        assert ros.spin_until(lambda: kept('keeping up'), 30)
