"""The af-hemo verbs that talk to a running patient: set, reset, record start/stop, echo, info, list.

Patients run in-process (their own rclpy Context, spun in a background thread); each verb runs
through ``af_hemo_ros.cli.main`` exactly as from the shell (its own Context and discovery), and
a few as real subprocesses. Every wait is on a condition with a timeout.
"""
import os
import re
import threading
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

import rclpy
from af_hemo_ros import cli
from af_hemo_ros.ros.client import PatientClient
from af_hemo_ros.ros.node import VirtualPatientNode
from ros_helpers import managed_process

BED = ('--patient', '/bed/virtual_patient')    # the full name: no discovery window to wait


class SpunPatients:
    """Patients in one Context, spun by a background thread until close()."""

    def __init__(self):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._lock = threading.Lock()
        self._thread.start()

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def add(self, namespace=None, **params):
        params.setdefault('real_time_factor', 5.0)
        node = VirtualPatientNode(context=self.context, namespace=namespace,
                                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def close(self):
        self._stop = True
        self._thread.join(timeout=10)
        for node in self.nodes:
            self.executor.remove_node(node)
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def wait_for(predicate, timeout_s=15.0):
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)   # polling a condition another thread makes true
    return True


@pytest.fixture(scope='module')
def bed(tmp_path_factory):
    """One patient, /bed/virtual_patient, recording into a temporary directory."""
    spun = SpunPatients()
    node = spun.add('/bed', recording_dir=str(tmp_path_factory.mktemp('recordings')))
    yield node
    spun.close()


def af_hemo(capsys, *argv):
    """(exit status, stdout, stderr) of ``af-hemo ARGV``."""
    status = cli.main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_list_and_info_show_the_running_patient(bed, capsys):
    status, out, _ = af_hemo(capsys, 'list')
    assert status == 0
    assert out.startswith('/bed/virtual_patient  rhythm af  seed 0  real_time_factor 5')
    status, out, _ = af_hemo(capsys, 'info')
    assert status == 0
    assert 'patient:     /bed/virtual_patient' in out
    assert 'rates:       ~/state 100 Hz, ~/waveforms 500 Hz in 0.05 s chunks' in out
    assert 'e_lv_max' in out or 'parameters (' in out
    status, out, _ = af_hemo(capsys, 'info', '--yaml', '--patient', '/bed')
    assert status == 0 and out == bed.info.parameters_yaml.rstrip('\n') + '\n'


def test_set_met_with_ramp_and_a_refusal(bed, capsys):
    status, out, _ = af_hemo(capsys, 'set', 'met', '4', '--ramp', '30', *BED)
    assert status == 0, out
    assert 'over 30 s' in out and '-> 4' in out
    assert bed.get_parameter('met').value == 4.0
    status, out, err = af_hemo(capsys, 'set', 'met', '-3', *BED)
    assert status == 2 and out == ''
    assert err.count('\n') == 1 and 'refused' in err and 'met' in err.lower()
    assert bed.get_parameter('met').value == 4.0       # unchanged


def test_set_hr_hold_rhythm_param_and_reset(bed, capsys):
    status, out, _ = af_hemo(capsys, 'set', 'hr', '100', '--hold', '--patient', '/bed/virtual_patient')
    assert status == 0 and 'held whatever the MET' in out
    assert bed.get_parameter('resting_heart_rate_bpm').value == 100.0
    status, out, _ = af_hemo(capsys, 'set', 'rhythm', 'sinus', *BED)
    assert status == 0 and "rhythm = 'sinus'" in out
    assert bed.get_parameter('rhythm').value == 'sinus'
    status, _, err = af_hemo(capsys, 'set', 'rhythm', 'flutter', *BED)
    assert status == 2 and 'refused' in err and 'flutter' in err and err.count('\n') == 1
    status, out, _ = af_hemo(capsys, 'set', 'param', 'seed', '3', *BED)
    assert status == 0 and bed.get_parameter('seed').value == 3
    status, out, _ = af_hemo(capsys, 'reset', *BED)
    assert status == 0 and 'reset at the next beat' in out
    assert bed.get_parameter('met').value == 1.0
    assert bed.get_parameter('resting_heart_rate_bpm').value == 70.0
    af_hemo(capsys, 'set', 'rhythm', 'af', *BED)


def test_record_start_and_stop_in_the_node(bed, capsys):
    status, out, _ = af_hemo(capsys, 'record', 'start', 'walk1')
    assert status == 0 and 'recording to' in out
    path = bed.recording_path
    assert path.endswith('walk1') and os.path.isdir(path)
    status, _, err = af_hemo(capsys, 'record', 'start', 'walk2', *BED)
    assert status == 2 and 'already recording' in err
    status, out, _ = af_hemo(capsys, 'record', 'stop', *BED)
    assert status == 0 and 'recording finished' in out
    assert os.path.isfile(os.path.join(path, 'metadata.yaml'))
    status, _, err = af_hemo(capsys, 'record', 'stop', *BED)
    assert status == 2 and 'not recording' in err
    status, _, err = af_hemo(capsys, 'record', 'start', '../escape', *BED)
    assert status == 2 and 'invalid recording name' in err


def test_echo_beat_once_and_csv(bed, capsys):
    status, out, _ = af_hemo(capsys, 'echo', 'beat', '--once')
    assert status == 0
    lines = out.splitlines()
    assert len(lines) == 1 and ' HR ' in lines[0] and 'BP ' in lines[0]
    status, out, _ = af_hemo(capsys, 'echo', 'beat', '--csv', '--count', '2', *BED)
    rows = out.splitlines()
    assert status == 0 and len(rows) == 3
    header = rows[0].split(',')
    assert header[:2] == ['header.stamp.sec', 'header.stamp.nanosec'] and 'heart_rate_bpm' in header
    first, second = (dict(zip(header, r.split(','))) for r in rows[1:])
    assert int(second['beat_index']) == int(first['beat_index']) + 1
    status, out, _ = af_hemo(capsys, 'echo', 'state', '--yaml', '--once', *BED)
    assert status == 0 and out.rstrip().endswith('---') and '\np_lv: ' in out


def test_echo_events_waits_for_a_change(bed, capsys):
    with managed_process(['af-hemo', 'echo', 'events', '--once']) as proc:
        # the echo is subscribed once the node's events publisher sees a second subscriber
        publisher = bed._pub_events
        base = publisher.get_subscription_count()
        assert wait_for(lambda: publisher.get_subscription_count() > base, 20)
        assert af_hemo(capsys, 'set', 'met', '2', *BED)[0] == 0
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert '[met] MET' in out and out.count('\n') == 1
    af_hemo(capsys, 'set', 'met', '1', *BED)


def test_unknown_patient_is_one_line_and_exit_2(bed, capsys):
    status, out, err = af_hemo(capsys, 'set', 'met', '3', '--patient', '/nobody', '--timeout', '1')
    assert status == 2 and out == ''
    assert err.startswith('af-hemo set: error: no patient /nobody') and err.count('\n') == 1
    status, _, err = af_hemo(capsys, 'info', '--timeout', '-1')
    assert status == 2 and '--timeout must be positive' in err


def test_two_patients_need_patient_and_it_picks_one(capsys):
    spun = SpunPatients()
    try:
        a = spun.add('/ward1')
        b = spun.add('/ward2')
        # a brand-new participant can be discovered later than an old one: wait until the
        # new patients are visible on the domain (as they would be had they run for a while)
        with PatientClient('probe') as probe:
            assert probe.spin_until(lambda: {'/ward1/virtual_patient', '/ward2/virtual_patient'}
                                    <= set(probe.patients()), 20)
        status, out, err = af_hemo(capsys, 'reset')
        # /bed (the module fixture) may be running too: either way more than one patient
        assert status == 2 and 'pick one with --patient' in err and '/ward1/virtual_patient' in err
        status, out, _ = af_hemo(capsys, 'set', 'met', '3', '--patient', 'ward2')
        assert status == 0 and out.startswith('/ward2/virtual_patient:')
        assert b.get_parameter('met').value == 3.0 and a.get_parameter('met').value == 1.0
    finally:
        spun.close()


def test_no_patient_at_all_from_the_console_script(tmp_path):
    # discovery off: this process can see no other participant, whoever runs on the domain
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}
    with managed_process(['af-hemo', 'list', '--timeout', '1'], env=env) as proc:
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and out == ''
    assert err.strip().startswith('af-hemo list: error: no patient on ROS_DOMAIN_ID') and err.count('\n') == 1


def test_af_hemo_record_without_a_verb_is_the_standalone_recorder(bed, tmp_path, capsys):
    """`af-hemo record --out ...` still runs the standalone recorder; its bag works with
    bag info, bag merge and play like the node's."""
    from af_hemo_ros.recording.reader import RecordingReader
    status = cli.main(['record', '--out', str(tmp_path), '--name', 'standalone', '--node', '/bed/virtual_patient',
                       '--duration', '4'])
    out, _ = capsys.readouterr()
    assert status == 0 and 'wrote ' in out and 'in 1 file(s)' in out
    bag = str(tmp_path / 'standalone')
    beats = [m for m in RecordingReader(bag).messages(topics=['/bed/virtual_patient/beat'])]
    assert len(beats) >= 3
    assert cli.main(['bag', 'info', bag]) == 0
    assert re.search(rf'Topic: /bed/virtual_patient/beat +\| Type: af_hemo_msgs/msg/BeatMetrics +\| '
                     rf'Count: {len(beats)} \|', capsys.readouterr().out)
    assert cli.main(['bag', 'merge', bag, str(tmp_path / 'merged')]) == 0
    merged = [m.data for m in RecordingReader(str(tmp_path / 'merged')).messages(topics=['/bed/virtual_patient/beat'])]
    assert merged == [m.data for m in beats]
    with pytest.raises(SystemExit) as stopped:          # argparse: not a verb
        cli.main(['record', 'walk3'])
    assert stopped.value.code == 2 and "invalid choice: 'walk3'" in capsys.readouterr().err


def test_a_service_client_alone_is_not_a_patient(bed, capsys):
    """A dashboard (or anyone) holding a set_exercise client for a patient that is gone must
    not make that patient appear."""
    from af_hemo_msgs.srv import SetExercise
    spun = SpunPatients()
    try:
        holder = rclpy.create_node('client_holder', context=spun.context)
        holder.create_client(SetExercise, '/gone/virtual_patient/set_exercise')
        spun.executor.add_node(holder)
        spun.nodes.append(holder)
        status, out, _ = af_hemo(capsys, 'list')
        assert status == 0 and '/gone/virtual_patient' not in out and '/bed/virtual_patient' in out
    finally:
        spun.close()
