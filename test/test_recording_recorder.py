"""The standalone recorder against a tiny in-test publisher of af_hemo_msgs types.

The publisher stands in for the virtual_patient node (same topic layout, sim-time stamps at
~5x real time); the recorder runs as a subprocess, so it can be stopped with SIGTERM or killed
with SIGKILL like a real one.
"""
import math
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo

from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning
from af_hemo_ros.ros.recorder_node import node_topics, stamp_from_cdr_header

NODE = '/fake_patient'
T0 = 1_765_000_000_000_000_000
STATE_DT_NS = 10_000_000      # 100 Hz of sim time
STATES_PER_TICK = 5           # 5 states per 10 ms wall tick: 5x real time
BEAT_EVERY = 20               # a beat every 0.2 s of sim time


def stamp(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


class FakePatient:
    """Publishes ~/state, ~/beat, ~/events and a latched ~/info like the virtual_patient."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('fake_patient', context=self.context)
        # keep every sample until the recorder has it: at 500 states/s a depth-50 history was
        # 0.1 s of slack, and a recorder stalled longer than that on a loaded machine lost
        # states (what the tests check is the recorder, not DDS history sizing)
        data = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_state = self.node.create_publisher(HemodynamicState, '/fake_patient/state', data)
        self.pub_beat = self.node.create_publisher(BeatMetrics, '/fake_patient/beat', data)
        self.pub_events = self.node.create_publisher(PatientEvent, '/fake_patient/events', data)
        pub_info = self.node.create_publisher(PatientInfo, '/fake_patient/info', latched)
        pub_info.publish(stamp(PatientInfo(model_name='fake', model_version='9.9', rhythm='af', seed=11,
                                           parameters_yaml='e_lv_max: 2.5\n'), T0))
        self.k = 0
        self.node.create_timer(0.01, self.tick)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                break

    def tick(self):
        for _ in range(STATES_PER_TICK):
            t = T0 + self.k * STATE_DT_NS
            self.pub_state.publish(stamp(HemodynamicState(sample_index=self.k, rhythm='af', met=1.0), t))
            if self.k % BEAT_EVERY == BEAT_EVERY - 1:
                i = self.k // BEAT_EVERY
                self.pub_beat.publish(stamp(BeatMetrics(
                    beat_index=i, rr_s=0.2, heart_rate_bpm=300.0, met=1.0, resting_heart_rate_bpm=70.0,
                    rhythm='af', sv=70.0 + math.sin(i), p_sas_mean=95.0, p_sas_sd=15.0), t))
                if i % 2 == 0:
                    self.pub_events.publish(stamp(PatientEvent(kind='met', value=1.0), t))
            self.k += 1

    def close(self):
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5)
        self.node.destroy_node()


@pytest.fixture
def patient():
    fake = FakePatient()
    yield fake
    fake.close()


def start_recorder(out, *extra):
    cmd = [sys.executable, '-m', 'af_hemo_ros.ros.recorder_node', '--out', str(out),
           '--name', 'live', '--node', NODE, '--split-seconds', '1', '--min-split-wall-seconds', '0',
           *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith('recording '), (line, proc.stderr.read() if proc.poll() is not None else '')
    return proc


def wait_for(predicate, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


MCAP_MAGIC = b'\x89MCAP0\r\n'   # a finished MCAP file ends with it


def unfinished(path) -> bool:
    """An .mcap with data in it that does not end with the closing magic yet."""
    with open(path, 'rb') as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        if size <= len(MCAP_MAGIC):
            return False
        f.seek(size - len(MCAP_MAGIC))
        return f.read() != MCAP_MAGIC


def listed_count(bag, topic: str) -> int:
    """Messages of ``topic`` in the files metadata.yaml lists (0 before the first split)."""
    import yaml
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    except (FileNotFoundError, TypeError, KeyError, yaml.YAMLError):  # not there / being replaced
        return 0
    return sum(t['message_count'] for t in info['topics_with_message_count']
               if t['topic_metadata']['name'] == topic)


def finished_files(bag):
    meta = bag / 'metadata.yaml'
    if not meta.exists():
        return 0
    return meta.read_text().count('- path:')


def stop(proc, sig):
    try:
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f'recorder ignored signal {sig}')
    return out, err


def test_topic_layout_and_cdr_stamp():
    assert node_topics('/virtual_patient', False) == {
        '/virtual_patient/state': 'af_hemo_msgs/msg/HemodynamicState',
        '/virtual_patient/beat': 'af_hemo_msgs/msg/BeatMetrics',
        '/virtual_patient/events': 'af_hemo_msgs/msg/PatientEvent',
        '/virtual_patient/info': 'af_hemo_msgs/msg/PatientInfo'}
    assert '/vp/waveforms' in node_topics('vp', True)
    from rclpy.serialization import serialize_message
    assert stamp_from_cdr_header(serialize_message(stamp(BeatMetrics(), T0 + 123))) == T0 + 123
    assert stamp_from_cdr_header(b'\x00\x01') is None


def test_sigterm_finishes_a_complete_bag(tmp_path, patient):
    proc = start_recorder(tmp_path)
    bag = tmp_path / 'live'
    assert wait_for(lambda: finished_files(bag) >= 3), "no split files appeared"
    # Splits follow the stamps: the latched ~/info carries the fake patient's start time, so the
    # first splits can come within a few states of the subscription matching. Record on until
    # the finished files hold over 100 states (metadata.yaml is rewritten after every split).
    assert wait_for(lambda: listed_count(bag, '/fake_patient/state') > 100, 60), 'states do not arrive'
    out, err = stop(proc, signal.SIGTERM)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'wrote ' in out
    reader = RecordingReader(str(bag))
    messages = list(reader.messages())
    assert reader.warnings == [] and all(r.complete for r in reader.reports)
    listed = (bag / 'metadata.yaml').read_text()
    assert all(os.path.basename(f) in listed for f in reader.files)  # last file listed after close
    topics = {m.topic for m in messages}
    assert topics == {'/fake_patient/state', '/fake_patient/beat', '/fake_patient/events', '/fake_patient/info'}
    states = [deserialize_message(m.data, HemodynamicState) for m in messages if m.topic.endswith('/state')]
    assert len(states) > 100
    assert all(m.log_time_ns == m.publish_time_ns for m in messages)
    idx = [s.sample_index for s in states]
    assert idx == list(range(idx[0], idx[0] + len(idx)))  # nothing lost between split files
    assert states[5].header.stamp.nanosec == (T0 + idx[5] * STATE_DT_NS) % 10**9
    prov = reader.provenance()
    assert prov['seed'] == '11' and prov['model_version'] == '9.9' and prov['source_node'] == NODE
    assert prov['parameters_yaml'] == 'e_lv_max: 2.5\n' and 'recorder_node' in prov['command_line']
    channels = {}    # the channel carries the publisher's offered QoS (in whichever file the
    for path in reader.files:    # latched info first reached: a busy machine can split before)
        with open(path, 'rb') as f:
            for c in make_reader(f).get_summary().channels.values():
                channels.setdefault(c.topic, c)
    assert 'durability: transient_local' in channels['/fake_patient/info'].metadata['offered_qos_profiles']


def test_sigkill_leaves_an_analysable_bag(tmp_path, patient):
    proc = start_recorder(tmp_path)
    bag = tmp_path / 'live'
    assert wait_for(lambda: finished_files(bag) >= 3), 'no split files appeared'
    assert wait_for(lambda: listed_count(bag, '/fake_patient/beat') >= 3, 60), 'beats do not arrive'
    # kill while a file is in flight (written to, not yet finished: between finishing one file
    # and listing it in metadata.yaml every file on disk can be complete). Files split every 0.2 s of wall time here, so the check and the kill happen while the
    # recorder is stopped (SIGSTOP): nothing can finish the file in between.
    in_flight = lambda: any(unfinished(p) for p in bag.glob('*.mcap'))  # noqa: E731
    for _ in range(100):
        assert wait_for(in_flight), 'no file in flight'
        proc.send_signal(signal.SIGSTOP)
        if in_flight():
            break
        proc.send_signal(signal.SIGCONT)
    else:
        pytest.fail('never caught the recorder with a file in flight')
    proc.kill()
    proc.communicate(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    with pytest.warns(RecoveryWarning):
        reader = RecordingReader(str(bag))
        beats = [d for _, d in reader.decoded(type_names=['af_hemo_msgs/msg/BeatMetrics'])]
    assert len(beats) >= 3
    assert [b.beat_index for b in beats] == list(range(beats[0].beat_index, beats[0].beat_index + len(beats)))
    # the unfinished last file is reported, the finished ones are intact
    assert any('truncated' in w or 'skipping unfinished' in w for w in reader.warnings)
    assert sum(r.complete for r in reader.reports) >= 3
    result = subprocess.run([sys.executable, '-m', 'af_hemo_ros.cli', 'analyze', str(bag), '--skip-beats', '2', '--min-beats', '3',
                             '--json', str(tmp_path / 'out.json')], capture_output=True, text=True, timeout=60,
                            cwd=tmp_path)  # the default timeline figure goes to the working directory
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr and 'warning' in result.stderr.lower()
    assert (tmp_path / 'out.json').exists()


def test_duration_stops_by_itself_and_bad_name_is_refused(tmp_path, patient):
    # the duration counts from the first recorded message, so discovery time cannot eat it
    proc = start_recorder(tmp_path, '--duration', '2')
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    reader = RecordingReader(str(tmp_path / 'live'))
    topics = {message.topic for message in reader.messages()}
    assert {f'{NODE}/state', f'{NODE}/info'} <= topics, topics
    assert not reader.warnings
    bad = subprocess.run([sys.executable, '-m', 'af_hemo_ros.ros.recorder_node', '--out', str(tmp_path),
                          '--name', '../escape'], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and 'invalid recording name' in bad.stderr and 'Traceback' not in bad.stderr
    again = subprocess.run([sys.executable, '-m', 'af_hemo_ros.ros.recorder_node', '--out', str(tmp_path),
                            '--name', 'live'], capture_output=True, text=True, timeout=30)
    assert again.returncode == 2 and 'already exists' in again.stderr
    assert sorted(os.listdir(tmp_path)) == ['live']
