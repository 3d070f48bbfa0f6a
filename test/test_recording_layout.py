"""One file per recording unless asked; flushes every flush_interval_s; bag info; bag merge;
a SIGKILLed node loses at most about the flush interval and the rest is recovered."""
import os
import shutil
import signal
import subprocess
import sys

import pytest
import yaml
from mcap.reader import make_reader

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState
from af_hemo_ros import cli
from af_hemo_ros.recording.bag import BagRecorder
from af_hemo_ros.recording.bag_info import format_summary, summarize_bag
from af_hemo_ros.recording.merge import merge_bags
from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning
from ros_helpers import RosHarness, managed_process, stamp_ns
from test_recording_bag import T0, record_sample_bag


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def state(i):
    msg = HemodynamicState(sample_index=i)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 10_000_000, 1_000_000_000)
    return msg


def test_one_file_by_default_even_for_a_long_recording(tmp_path):
    rec = record_sample_bag(tmp_path, n_states=3000)        # 30 s of stamps
    assert [os.path.basename(f) for f in rec.files] == ['session_0.mcap']
    info = yaml.safe_load((tmp_path / 'session' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['session_0.mcap'] and info['message_count'] == 3000 + 37 + 2


def test_flush_interval_puts_every_message_on_disk_before_a_kill(tmp_path):
    clock = FakeClock()
    rec = BagRecorder(str(tmp_path), 'live', flush_interval_s=1.0, clock=clock)
    rec.add_topic('/p/state', HemodynamicState, [{'history': 'keep_last', 'depth': 10}])
    for i in range(50):
        rec.write('/p/state', state(i), T0 + i * 10_000_000)
    assert rec.flush_count == 0 and not rec.flush_if_due()
    clock.t += 1.0                         # the interval passed: the next write flushes
    rec.write('/p/state', state(50), T0 + 50 * 10_000_000)
    assert rec.flush_count == 1
    for i in range(51, 60):                # these stay in the chunk in progress ...
        rec.write('/p/state', state(i), T0 + i * 10_000_000)
    # ... what a SIGKILL would leave now is the file as it is on disk
    killed = tmp_path / 'killed.mcap'
    shutil.copyfile(rec.files[0], killed)
    with pytest.warns(RecoveryWarning, match='truncated'):
        got = [m for m in RecordingReader(str(killed)).messages()]
    assert [m.log_time_ns for m in got] == [T0 + i * 10_000_000 for i in range(51)]
    clock.t += 1.0                         # no write comes: the owner's loop flushes
    assert rec.flush_if_due() and not rec.flush_if_due()
    shutil.copyfile(rec.files[0], killed)
    with pytest.warns(RecoveryWarning):
        assert len(list(RecordingReader(str(killed)).messages())) == 60
    rec.close()
    assert len(list(RecordingReader(rec.path).messages())) == 60


def test_split_only_when_asked(tmp_path):
    rec = record_sample_bag(tmp_path, split_seconds=1.0, min_split_wall_seconds=0)
    assert len(rec.files) == 3
    with pytest.raises(ValueError, match='flush_interval_s must be positive'):
        BagRecorder(str(tmp_path), 'bad', flush_interval_s=0)
    with pytest.raises(ValueError, match='split_seconds must be >= 0'):
        BagRecorder(str(tmp_path), 'bad2', split_seconds=-1)
    assert not (tmp_path / 'bad').exists()


def test_bag_info_prints_what_ros2_bag_info_prints(tmp_path, capsys):
    record_sample_bag(tmp_path, split_seconds=1.0, min_split_wall_seconds=0)
    s = summarize_bag(str(tmp_path / 'session'))
    assert s.message_count == 305 and len(s.files) == 3
    assert s.start_ns == T0 and s.end_ns == T0 + 299 * 10_000_000
    assert {t.name: t.count for t in s.topics.values()} == {
        '/virtual_patient/info': 1, '/virtual_patient/state': 300, '/virtual_patient/beat': 3,
        '/virtual_patient/events': 1}
    assert cli.main(['bag', 'info', str(tmp_path / 'session')]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == 'Files:             session_0.mcap' and lines[1].strip() == 'session_1.mcap'
    for label in ('Bag size:', 'Storage id:        mcap', 'ROS Distro:        jazzy', 'Duration:          2.990s',
                  'Start:', 'End:', 'Messages:          305'):
        assert label in out
    assert ('Topic: /virtual_patient/state  | Type: af_hemo_msgs/msg/HemodynamicState | Count: 300 | '
            'Serialization Format: cdr') in out


def test_bag_info_and_merge_of_an_unfinished_bag(tmp_path, capsys):
    clock = FakeClock()
    rec = BagRecorder(str(tmp_path), 'killed', clock=clock)
    rec.add_topic('/p/state', HemodynamicState, [{'history': 'keep_last', 'depth': 10}])
    for i in range(40):
        rec.write('/p/state', state(i), T0 + i * 10_000_000)
    clock.t += 2.0
    rec.flush_if_due()
    s = summarize_bag(rec.path)          # no metadata.yaml, no summary: scanned
    assert s.message_count == 40 and any('truncated' in w for w in s.warnings)
    assert 'warning: ' in format_summary(s)
    result = merge_bags([rec.path], str(tmp_path / 'repaired'))
    assert result.messages == 40 and len(result.files) == 1
    reader = RecordingReader(str(tmp_path / 'repaired'))
    assert [m.log_time_ns for m in reader.messages()] == [T0 + i * 10_000_000 for i in range(40)]
    assert reader.warnings == [] and all(r.complete for r in reader.reports)
    rec.close()


def test_bag_merge_joins_split_files_and_bags(tmp_path, capsys):
    rec = record_sample_bag(tmp_path, split_seconds=1.0, min_split_wall_seconds=0)
    assert cli.main(['bag', 'merge', rec.path, str(tmp_path / 'joined')]) == 0
    assert 'wrote ' in capsys.readouterr().out
    joined = tmp_path / 'joined'
    assert sorted(os.listdir(joined)) == ['joined_0.mcap', 'metadata.yaml']
    info = yaml.safe_load((joined / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 305 and info['relative_file_paths'] == ['joined_0.mcap']
    original = [(m.topic, m.log_time_ns, m.data) for m in RecordingReader(rec.path).messages()]
    merged_reader = RecordingReader(str(joined))
    merged = [(m.topic, m.log_time_ns, m.data) for m in merged_reader.messages()]
    assert sorted(merged, key=lambda m: m[1]) == merged          # log-time order
    assert sorted(merged) == sorted(original)                    # same messages, same bytes
    prov = merged_reader.provenance()
    assert prov['seed'] == '7' and rec.path in prov['merged_from']
    with open(joined / 'joined_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    qos = {c.topic: c.metadata['offered_qos_profiles'] for c in summary.channels.values()}
    assert 'durability: transient_local' in qos['/virtual_patient/info']
    # the same recording twice (a copy): each message written once
    shutil.copytree(rec.path, tmp_path / 'copy')
    twice = merge_bags([rec.path, str(tmp_path / 'copy')], str(tmp_path / 'twice'))
    assert twice.duplicates == 305 and twice.messages == 305


@pytest.mark.parametrize('argv, message', [
    (['bag', 'info', 'NOPE'], 'no such recording'),
    (['bag', 'merge', 'NOPE', 'out'], 'no such recording'),
])
def test_bag_bad_input_is_one_line(tmp_path, capsys, argv, message):
    os.chdir(tmp_path)
    (tmp_path / 'text.mcap').write_text('hello')
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1
    assert cli.main(['bag', 'info', str(tmp_path / 'text.mcap')]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err


def test_sigkilled_node_loses_at_most_about_the_flush_interval(tmp_path):
    """Kill -9 a recording node at 1x; compare the last recovered sample with the last one a
    subscriber had received before the kill (so the figure is a loss, never flattered)."""
    with RosHarness() as ros, managed_process(
            ['virtual_patient', '--ros-args', '-p', 'record:=true', '-p', f'recording_dir:={tmp_path}',
             '-p', 'flush_interval_s:=1.0']) as proc:
        log = ros.subscribe(HemodynamicState, '/virtual_patient/state')
        assert ros.spin_until(lambda: len(log) >= 400, timeout_s=60), 'no states from the node'
        last_seen = stamp_ns(log[-1])
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    (bag,) = [tmp_path / d for d in os.listdir(tmp_path)]
    with pytest.warns(RecoveryWarning, match='truncated'):
        reader = RecordingReader(str(bag))
        stamps = [m.log_time_ns for m in reader.messages(topics=['/virtual_patient/state'])]
    assert len(stamps) >= 200
    assert stamps == list(range(stamps[0], stamps[0] + 10_000_000 * len(stamps), 10_000_000))
    lost_s = (last_seen - stamps[-1]) / 1e9
    print(f'SIGKILL loss at 1x, flush_interval_s 1.0: {lost_s:.3f} s of samples')
    assert lost_s <= 1.5        # the interval + one tick + the scheduling noise of a loaded VM
