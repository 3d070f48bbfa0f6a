"""``af-hemo play``: every beat of a recorded bag arrives, in order, with /clock from bag time,
on the recorded QoS (the latched ~/info stays latched); bad input is one line and exit 2.
Also bag info / play / merge on a bag recorded by the node itself."""
import os
import signal

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo
from af_hemo_ros import cli
from af_hemo_ros.recording.reader import RecordingReader
from af_hemo_ros.ros.node import VirtualPatientNode
from ros_helpers import LATCHED, RosHarness, managed_process, stamp_ns
from test_recording_bag import T0, record_sample_bag


@pytest.fixture(scope='module')
def ros():
    with RosHarness('play_probe') as harness:
        yield harness


def play(bag, *options):
    return managed_process(['af-hemo', 'play', str(bag), '--wait-for-subscribers', *options])


def finish(ros, proc, timeout_s=30):
    assert ros.spin_until(lambda: proc.poll() is not None, timeout_s), 'player did not finish'
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    return out


def test_every_beat_in_order_with_clock_and_latched_info(ros, tmp_path):
    rec = record_sample_bag(tmp_path, n_states=1000)     # 10 s: 12 beats, states, info, event
    beats = ros.subscribe(BeatMetrics, '/virtual_patient/beat')
    states = ros.subscribe(HemodynamicState, '/virtual_patient/state')
    clock = ros.subscribe(Clock, '/clock')
    info = ros.subscribe(PatientInfo, '/virtual_patient/info', LATCHED)
    ros.subscribe(PatientEvent, '/virtual_patient/events')
    with play(rec.path, '--rate', '10', '--loop') as proc:
        # first pass: wait for one full loop of beats, in order
        assert ros.spin_until(lambda: len(beats) >= 12, 30), proc.stderr.read() if proc.poll() else ''
        assert [b.beat_index for b in beats.messages[:12]] == list(range(12))
        assert ros.spin_until(lambda: len(states) >= 1000, 30)
        assert [s.sample_index for s in states.messages[:1000]] == list(range(1000))
        assert [stamp_ns(b) for b in beats.messages[:12]] == sorted(stamp_ns(b) for b in beats.messages[:12])
        # /clock carries bag time: inside the recording's span, and moving forward
        times = [stamp_ns(c.clock) for c in clock.messages]
        assert len(times) >= 10 and all(T0 <= t <= T0 + 999 * 10_000_000 for t in times[:10])
        assert times[:10] == sorted(times[:10])
        # QoS as recorded: ~/info latched, a late subscriber still gets it
        (pub_info,) = ros.probe.get_publishers_info_by_topic('/virtual_patient/info')
        assert pub_info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert ros.spin_until(lambda: len(info) >= 1, 10)
        late = ros.subscribe(PatientInfo, '/virtual_patient/info', LATCHED)
        assert ros.spin_until(lambda: len(late) >= 1, 10) and late[0].seed == 7
        proc.send_signal(signal.SIGINT)
        out = finish(ros, proc)
    assert 'published ' in out


def test_topics_start_and_rate(ros, tmp_path):
    rec = record_sample_bag(tmp_path, n_states=1000)
    beats = ros.subscribe(BeatMetrics, '/virtual_patient/beat')
    ros.subscribe(Clock, '/clock')
    with play(rec.path, '--rate', '20', '--start', '5', '--topics', '/virtual_patient/beat') as proc:
        out = finish(ros, proc)
    assert ros.spin_until(lambda: len(beats) >= 6, 10)
    # beats 6..11 lie at or after 5 s into the bag
    assert [b.beat_index for b in beats.messages] == list(range(6, 12))
    assert 'published 6 messages (/virtual_patient/beat 6)' in out
    assert '/virtual_patient/state' not in ros.topic_types() or \
        not ros.probe.get_publishers_info_by_topic('/virtual_patient/state')


@pytest.mark.parametrize('argv, message', [
    (['--rate', '-2'], '--rate must be positive'),
    (['--rate', '0'], '--rate must be positive'),
    (['--start', '99'], 'past the end of the recording'),
    (['--topics', '/nope'], 'not in the recording: /nope'),
])
def test_bad_options_are_one_line(tmp_path, capsys, argv, message):
    rec = record_sample_bag(tmp_path)
    assert cli.main(['play', rec.path, *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1


def test_not_a_bag_is_one_line(tmp_path, capsys):
    (tmp_path / 'x.mcap').write_bytes(b'not an mcap at all')
    for path in (tmp_path / 'x.mcap', tmp_path / 'missing', tmp_path):
        assert cli.main(['play', str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith('af-hemo play: error: ') and err.count('\n') == 1


def test_node_recorded_bag_info_play_and_merge(ros, tmp_path, capsys):
    node = ros.add(VirtualPatientNode(context=ros.context, namespace='/rec', parameter_overrides=[
        Parameter('real_time_factor', value=20.0), Parameter('record', value=True),
        Parameter('recording_dir', value=str(tmp_path / 'recordings'))]))
    live = ros.subscribe(BeatMetrics, '/rec/virtual_patient/beat')
    assert ros.spin_until(lambda: len(live) >= 20, 60)
    bag = node.recording_path
    ros.remove(node)                                   # finishes the bag
    assert sorted(os.listdir(bag)) == [os.path.basename(bag) + '_0.mcap', 'metadata.yaml']
    recorded = [m for m in RecordingReader(bag).messages(topics=['/rec/virtual_patient/beat'])]
    assert cli.main(['bag', 'info', bag]) == 0
    out = capsys.readouterr().out
    assert f'Topic: /rec/virtual_patient/beat' in out and f'Count: {len(recorded)} ' in out
    replayed = ros.subscribe(BeatMetrics, '/rec/virtual_patient/beat')
    ros.subscribe(Clock, '/clock')
    with play(bag, '--rate', '50', '--topics', '/rec/virtual_patient/beat') as proc:
        finish(ros, proc, 60)
    assert ros.spin_until(lambda: len(replayed) >= len(recorded), 10)
    expected = [d.beat_index for _, d in RecordingReader(bag).decoded(topics=['/rec/virtual_patient/beat'])]
    assert [b.beat_index for b in replayed.messages] == expected
    assert cli.main(['bag', 'merge', bag, str(tmp_path / 'copy')]) == 0
    assert len(list(RecordingReader(str(tmp_path / 'copy')).messages())) == len(list(RecordingReader(bag).messages()))
