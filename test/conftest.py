"""Test-wide set-up: every test run talks ROS only to itself.

ROS_DOMAIN_ID is chosen per test run (from the process id, or AF_HEMO_TEST_DOMAIN_ID; always
within 0..101, see af_hemo_ros/ros/domain_id.py) and discovery is limited to this host, before
anything imports rclpy, so parallel runs and other ROS users on the machine do not see each
other. Subprocesses started by tests inherit both variables.
"""
import os

from af_hemo_ros.ros.domain_id import checked_domain_id, domain_id_for  # imports no rclpy

_chosen = os.environ.get('AF_HEMO_TEST_DOMAIN_ID')
os.environ['ROS_DOMAIN_ID'] = str(checked_domain_id(_chosen, 'AF_HEMO_TEST_DOMAIN_ID') if _chosen
                                  else domain_id_for(os.getpid()))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
# Plots in tests never need a screen.
os.environ.setdefault('MPLBACKEND', 'Agg')


def _child_pids():
    """PIDs of live (non-zombie) processes whose parent is this pytest process."""
    me, children = os.getpid(), []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me and fields[0] != 'Z':
            children.append(int(entry))
    return children


import pytest  # noqa: E402


@pytest.fixture(scope='session', autouse=True)
def no_process_left_behind():
    """Fail the run if any test leaves a child process (node, recorder...) running."""
    yield
    import signal
    import time
    leftovers = _child_pids()
    for _ in range(50):  # processes that were just signalled get a moment to exit
        if not leftovers:
            break
        time.sleep(0.1)
        leftovers = _child_pids()
    for pid in leftovers:
        os.kill(pid, signal.SIGKILL)
    assert not leftovers, f'tests left processes running: {leftovers}'
