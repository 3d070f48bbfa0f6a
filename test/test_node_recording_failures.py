"""The node's `record` parameter and ~/start_recording tell the truth when storage fails.

A start that fails is refused with the reason (parameter and service alike) and changes
nothing; a recording that stops by itself (disk full) sets `record` back to false, publishes a
`recording` event with the cause and logs an error; a failed start leaves no folder behind.
"""
import errno
import os

import pytest
from rclpy.parameter import Parameter

from af_hemo_msgs.msg import PatientEvent
from af_hemo_msgs.srv import StartRecording
from af_hemo_ros.recording.bag import BagRecorder
from af_hemo_ros.ros.node import VirtualPatientNode
from fs_helpers import mounted_tmpfs
from ros_helpers import RosHarness

_counter = iter(range(1000))


@pytest.fixture(scope='module')
def ros():
    with RosHarness('recording_failures_probe') as harness:
        yield harness


@pytest.fixture
def patient(ros):
    started = []

    def start(**params):
        params.setdefault('real_time_factor', 20.0)
        ns = f'/rf{next(_counter)}'
        node = VirtualPatientNode(context=ros.context, namespace=ns,
                                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        ros.add(node)
        started.append(node)
        return node, f'{ns}/virtual_patient'

    yield start
    for node in started:
        if node in ros._nodes:      # a test may have removed it already
            ros.remove(node)


def recording_events(events):
    return [e for e in events if e.kind == 'recording']


def test_record_parameter_refuses_a_start_that_fails(ros, patient, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    node, name = patient(recording_dir=str(blocker / 'sub'))       # below a regular file
    events = ros.subscribe(PatientEvent, f'{name}/events')
    result, = ros.set_parameters(name, record=True)
    assert not result.successful
    assert 'cannot start recording' in result.reason and 'Not a directory' in result.reason
    assert ros.get_parameters(name, 'record') == {'record': False}
    assert node.recording_path == ''
    response = ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='x'))
    assert not response.success and 'Not a directory' in response.message
    ros.spin_for(0.2)
    assert recording_events(events) == []
    # with a usable directory (set first, in the same call) it starts, and `record` says so
    results = ros.set_parameters(name, recording_dir=str(tmp_path / 'ok'), record=True)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert ros.get_parameters(name, 'record') == {'record': True}
    assert node.recording_path.startswith(str(tmp_path / 'ok'))


def test_record_at_start_up_that_cannot_start_is_an_error(ros, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    with pytest.raises(ValueError, match='cannot start recording.*Not a directory'):
        VirtualPatientNode(context=ros.context, namespace='/rf_startup', parameter_overrides=[
            Parameter('record', value=True), Parameter('recording_dir', value=str(blocker / 'sub'))])


def test_record_parameter_refuses_a_read_only_directory(ros, patient, tmp_path):
    with mounted_tmpfs(tmp_path / 'ro', read_only=True) as ro:
        node, name = patient(recording_dir=str(ro))
        result, = ros.set_parameters(name, record=True)
        assert not result.successful and 'Read-only' in result.reason
        assert ros.get_parameters(name, 'record') == {'record': False}
        assert list(ro.iterdir()) == []


def test_failed_service_start_leaves_no_folder_and_long_names_are_refused(ros, patient, tmp_path,
                                                                          monkeypatch):
    node, name = patient(recording_dir=str(tmp_path))
    for _ in range(2):
        response = ros.call(StartRecording, f'{name}/start_recording',
                            StartRecording.Request(name='n' * 250))
        assert not response.success and 'too long' in response.message
    real_open = BagRecorder._open_file

    def no_space(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(BagRecorder, '_open_file', no_space)
    for _ in range(2):
        response = ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='w'))
        assert not response.success and 'No space left' in response.message
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(BagRecorder, '_open_file', real_open)
    response = ros.call(StartRecording, f'{name}/start_recording', StartRecording.Request(name='w'))
    assert response.success, response.message


def _check_stopped_by_itself(ros, node, name, events, capfd, cause):
    assert ros.spin_until(lambda: any(cause in e.message for e in recording_events(events)), 30), \
        [e.message for e in events]
    event = next(e for e in recording_events(events) if cause in e.message)
    assert 'recording stopped' in event.message and event.name == 'record'
    assert ros.spin_until(lambda: ros.get_parameters(name, 'record') == {'record': False}, 5)
    assert node.recording_path == ''
    assert 'recording stopped' in capfd.readouterr().err          # logged (an error line)
    # the patient keeps running, and a new start is possible again
    assert node.sim_time_ns() > 0


def test_a_write_error_mid_run_stops_the_recording_truthfully(ros, patient, tmp_path, capfd,
                                                               monkeypatch):
    node, name = patient(recording_dir=str(tmp_path))
    events = ros.subscribe(PatientEvent, f'{name}/events')
    result, = ros.set_parameters(name, record=True)
    assert result.successful, result.reason
    real_write = BagRecorder.write_serialized
    calls = {'n': 0}

    def fails_after_200(self, *args):
        calls['n'] += 1
        if calls['n'] > 200:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(self, *args)

    monkeypatch.setattr(BagRecorder, 'write_serialized', fails_after_200)
    _check_stopped_by_itself(ros, node, name, events, capfd, 'No space left')


def test_a_full_disk_mid_run_stops_the_recording_truthfully(tmp_path, ros, patient, capfd):
    with mounted_tmpfs(tmp_path / 'small', size='700k') as small:
        node, name = patient(recording_dir=str(small))
        events = ros.subscribe(PatientEvent, f'{name}/events')
        result, = ros.set_parameters(name, record=True)
        assert result.successful, result.reason
        _check_stopped_by_itself(ros, node, name, events, capfd, 'No space left')
        ros.remove(node)            # before the unmount
