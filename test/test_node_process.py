"""The installed entry points as a user runs them: ROS arguments, console summary, Ctrl-C."""
import signal
from pathlib import Path

import pytest

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState
from ros_helpers import RosHarness, managed_process


@pytest.fixture(scope='module')
def ros():
    with RosHarness('process_probe') as harness:
        yield harness


def interrupt(proc, timeout_s=15.0):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err


def test_virtual_patient_takes_ros_args_and_stops_cleanly_on_ctrl_c(ros, tmp_path):
    args = ['virtual_patient', '--ros-args', '-p', 'met:=4', '-p', 'real_time_factor:=5.0',
            '-p', 'rhythm:=paced', '-p', 'record:=true', '-p', f'recording_dir:={tmp_path}',
            '-r', '__ns:=/patient1']
    with managed_process(args) as proc:
        beats = ros.subscribe(BeatMetrics, '/patient1/virtual_patient/beat')
        states = ros.subscribe(HemodynamicState, '/patient1/virtual_patient/state')
        ok = ros.spin_until(lambda: len(beats) >= 2 and len(states) >= 10 or proc.poll() is not None, 60)
        assert proc.poll() is None, proc.communicate()[1]
        assert ok, 'no beats from the subprocess'
        # integer `met:=4` was accepted for the float parameter; the namespace remap applied
        assert beats[-1].met == 4.0 and beats[-1].mean_heart_rate_bpm == pytest.approx(90.0)
        code, out, err = interrupt(proc)
    assert code == 0, err
    assert 'Traceback' not in err and 'Traceback' not in out
    # the recording started by `record:=true` was finished on Ctrl-C
    bags = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert len(bags) == 1 and (bags[0] / 'metadata.yaml').is_file()
    from mcap.reader import make_reader
    topics = set()
    for path in bags[0].glob('*.mcap'):
        with open(path, 'rb') as f:
            topics |= {c.topic for _s, c, _m in make_reader(f).iter_messages()}
    assert '/patient1/virtual_patient/state' in topics and '/patient1/virtual_patient/beat' in topics


def test_af_hemo_run_prints_a_live_summary_and_exits_zero(ros):
    config = Path(__file__).resolve().parents[1] / 'config' / 'virtual_patient.yaml'
    with managed_process(['af-hemo', 'run', '--no-dashboards', '--rtf', '10', '--hr', '80', '--seed', '2',
                          '--ros-args', '--params-file', str(config), '-r', '__ns:=/patient2']) as proc:
        beats = ros.subscribe(BeatMetrics, '/patient2/virtual_patient/beat')
        assert ros.spin_until(lambda: len(beats) >= 3 or proc.poll() is not None, 60)
        assert proc.poll() is None, proc.communicate()[1]
        code, out, err = interrupt(proc)
    assert code == 0, err
    assert 'Traceback' not in err
    lines = [line for line in out.splitlines() if line.startswith('t ')]
    assert lines and 'HR' in lines[0] and 'BP' in lines[0] and 'P_pvn' in lines[0]
    assert all(b.resting_heart_rate_bpm == 80.0 for b in beats)      # --hr beats the params file
    assert '/patient2/virtual_patient' in out


def test_bad_command_line_value_is_one_clean_error():
    with managed_process(['virtual_patient', '--met', '20']) as proc:
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert 'Traceback' not in err and 'met' in err
