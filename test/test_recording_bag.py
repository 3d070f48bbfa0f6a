"""BagRecorder writes rosbag2-identical MCAP bags that mcap, mcap_ros2 and rosbags all read."""
import os
import re
import sys
import warnings
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo
from std_msgs.msg import Float64, Header

from af_hemo_ros.recording import schema
from af_hemo_ros.recording.bag import BagRecorder, RecordingExistsError, header_stamp_ns
from af_hemo_ros.recording.qos_yaml import offered_qos_profiles_string, qos_to_dict
from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning

SHARE = Path(sys.prefix) / 'share'
SEP = b'\n' + b'=' * 80 + b'\n'
T0 = 1_765_000_000_000_000_000  # ns since the epoch
STATE_QOS = QoSProfile(depth=10)
INFO_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def msg_text(pkg, name):
    return (SHARE / pkg / 'msg' / f'{name}.msg').read_bytes()


def stamped(cls, t_ns, **fields):
    msg = cls(**fields)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def record_sample_bag(tmp_path, name='session', n_states=300, dt_ns=10_000_000, **kwargs):
    """States at 100 Hz (3 s), a beat every 80 states, one info and one event message."""
    provenance = {'seed': '7', 'rhythm': 'af', 'command_line': 'pytest'}
    with BagRecorder(str(tmp_path), name, provenance, **kwargs) as rec:
        rec.add_topic('/virtual_patient/info', PatientInfo, INFO_QOS)
        rec.add_topic('/virtual_patient/state', HemodynamicState, STATE_QOS)
        rec.add_topic('/virtual_patient/beat', BeatMetrics, STATE_QOS)
        rec.add_topic('/virtual_patient/events', PatientEvent, STATE_QOS)
        rec.write('/virtual_patient/info', stamped(PatientInfo, T0, seed=7, rhythm='af'), T0)
        for i in range(n_states):
            t = T0 + i * dt_ns
            rec.write('/virtual_patient/state', stamped(HemodynamicState, t, sample_index=i, p_la=float(i)), t)
            if i % 80 == 79:
                rec.write('/virtual_patient/beat',
                          stamped(BeatMetrics, t, beat_index=i // 80, rhythm='af', sv=70.0 + i), t)
        rec.write('/virtual_patient/events', stamped(PatientEvent, t, kind='met', value=4.0), t)
    return rec


# ---------------------------------------------------------------- schema (rosbag2 algorithm)
def test_schema_hemodynamic_state_matches_independent_expectation():
    expected = (msg_text('af_hemo_msgs', 'HemodynamicState')
                + SEP + b'MSG: std_msgs/Header\n' + msg_text('std_msgs', 'Header')
                + SEP + b'MSG: builtin_interfaces/Time\n' + msg_text('builtin_interfaces', 'Time'))
    definition = schema.message_definition('af_hemo_msgs/msg/HemodynamicState')
    assert definition.encoding == 'ros2msg'
    assert definition.name == 'af_hemo_msgs/msg/HemodynamicState'
    assert definition.data == expected


def test_schema_std_msgs_and_our_types_byte_for_byte():
    header, time_ = msg_text('std_msgs', 'Header'), msg_text('builtin_interfaces', 'Time')
    assert schema.message_definition('std_msgs/msg/Float64').data == msg_text('std_msgs', 'Float64')
    assert schema.message_definition('std_msgs/msg/Header').data == (
        header + SEP + b'MSG: builtin_interfaces/Time\n' + time_)
    header_deps = SEP + b'MSG: std_msgs/Header\n' + header + SEP + b'MSG: builtin_interfaces/Time\n' + time_
    for name in ('BeatMetrics', 'PatientEvent', 'WaveformChunk'):
        assert schema.message_definition(f'af_hemo_msgs/msg/{name}').data == \
            msg_text('af_hemo_msgs', name) + header_deps
    # PatientInfo uses Time directly: dependencies in sorted order, each included once
    assert schema.message_definition('af_hemo_msgs/msg/PatientInfo').data == (
        msg_text('af_hemo_msgs', 'PatientInfo') + SEP + b'MSG: builtin_interfaces/Time\n' + time_
        + SEP + b'MSG: std_msgs/Header\n' + header)


def test_schema_dependency_rules():
    text = b'Vector3 a\n  geometry_msgs/Point[] b\nfloat64[3] c\nstring<=5 d\n# Foo x\nuint8 K=1\n'
    assert schema._dependencies(text, 'geometry_msgs/msg/X', idl=False) == [
        b'geometry_msgs/Point', b'geometry_msgs/Vector3']
    assert schema.message_definition('no/slash/type/at/all').encoding == 'unknown'
    assert schema.message_definition('not_a_package_xyz/msg/Nothing') == schema.MessageDefinition(
        'not_a_package_xyz/msg/Nothing', 'unknown', b'')


def test_type_hash_from_rosidl_json():
    assert schema.type_hash('std_msgs/msg/Float64') == \
        'RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a'
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', schema.type_hash('af_hemo_msgs/msg/BeatMetrics'))
    assert schema.type_hash('not_a_package_xyz/msg/Nothing') == ''
    assert schema.type_name_of(Header) == 'std_msgs/msg/Header'
    assert schema.type_name_of(BeatMetrics()) == 'af_hemo_msgs/msg/BeatMetrics'


def test_share_lookup_without_ament_prefix_path(monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    assert schema.package_share_directory('std_msgs') == str(SHARE / 'std_msgs')
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    assert os.path.samefile(schema.package_share_directory('af_hemo_msgs'), SHARE / 'af_hemo_msgs')


def test_qos_yaml_jazzy_v9_strings():
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    text = offered_qos_profiles_string([qos_to_dict(qos)])
    assert not text.endswith('\n') and text.startswith('- history: keep_last\n  depth: 10\n')
    parsed = yaml.safe_load(text)
    assert parsed == [{'history': 'keep_last', 'depth': 10, 'reliability': 'best_effort',
                       'durability': 'transient_local', 'deadline': {'sec': 0, 'nsec': 0},
                       'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'system_default',
                       'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
                       'avoid_ros_namespace_conventions': False}]
    assert list(parsed[0]) == ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                               'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']


# ---------------------------------------------------------------- file contents
def test_mcap_records_follow_rosbag2(tmp_path):
    rec = record_sample_bag(tmp_path)
    assert rec.path == str(tmp_path / 'session')
    assert sorted(os.listdir(rec.path)) == ['metadata.yaml', 'session_0.mcap']
    with open(rec.files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2' and header.library.startswith('af_hemo_ros/')
        summary = reader.get_summary()
        stats = summary.statistics
        assert stats.message_count == 300 + 3 + 2 and stats.channel_count == 4 and stats.schema_count == 4
        assert stats.message_start_time == T0 and stats.message_end_time == T0 + 299 * 10_000_000
        by_topic = {c.topic: c for c in summary.channels.values()}
        state = by_topic['/virtual_patient/state']
        assert state.message_encoding == 'cdr'
        assert set(state.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert state.metadata['topic_type_hash'] == schema.type_hash('af_hemo_msgs/msg/HemodynamicState')
        assert yaml.safe_load(by_topic['/virtual_patient/info'].metadata['offered_qos_profiles'])[0][
            'durability'] == 'transient_local'
        for s in summary.schemas.values():
            assert s.encoding == 'ros2msg' and s.data == schema.message_definition(s.name).data
        n_state = 0
        for sch, channel, message, decoded in reader.iter_decoded_messages():
            assert message.sequence == 0 and message.log_time == message.publish_time
            assert message.log_time == decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
            if channel.topic == '/virtual_patient/state':
                assert decoded.p_la == float(decoded.sample_index) == float(n_state)
                n_state += 1
        assert n_state == 300
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert records['af_hemo_ros'] == {'seed': '7', 'rhythm': 'af', 'command_line': 'pytest',
                                      'af_hemo_ros_version': records['af_hemo_ros']['af_hemo_ros_version']}
    bag = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert 'rosbag2_bagfile_information' not in bag
    assert bag['version'] == 9 and bag['message_count'] == 305 and bag['ros_distro'] == 'jazzy'


def test_metadata_yaml_v9_layout(tmp_path):
    rec = record_sample_bag(tmp_path)
    text = (Path(rec.path) / 'metadata.yaml').read_text()
    assert '&id' not in text and '*id' not in text  # no YAML anchors/aliases
    info = yaml.safe_load(text)['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                          'topics_with_message_count', 'compression_format', 'compression_mode',
                          'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['starting_time'] == {'nanoseconds_since_epoch': T0}
    assert info['duration'] == {'nanoseconds': 299 * 10_000_000}
    assert info['relative_file_paths'] == ['session_0.mcap']
    assert info['files'][0]['message_count'] == 305
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    meta = topics['/virtual_patient/beat']['topic_metadata']
    assert list(meta) == ['name', 'type', 'serialization_format', 'offered_qos_profiles', 'type_description_hash']
    assert meta['type'] == 'af_hemo_msgs/msg/BeatMetrics' and meta['serialization_format'] == 'cdr'
    assert isinstance(meta['offered_qos_profiles'], list)  # v9: a sequence, not a string
    assert topics['/virtual_patient/beat']['message_count'] == 3
    assert info['custom_data']['seed'] == '7'


def test_rosbags_reads_the_bag_dir_and_decodes_with_stored_schemas(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    rec = record_sample_bag(tmp_path)
    with Reader(rec.path) as reader:
        assert reader.message_count == 305
        assert {c.topic: c.msgtype for c in reader.connections}['/virtual_patient/beat'] == \
            'af_hemo_msgs/msg/BeatMetrics'
    with AnyReader([Path(rec.path)]) as reader:  # af_hemo_msgs is not in rosbags' type store
        beats = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                 if c.topic == '/virtual_patient/beat']
    assert [b.beat_index for b in beats] == [0, 1, 2] and beats[1].sv == 70.0 + 159
    assert beats[0].header.stamp.sec * 10**9 + beats[0].header.stamp.nanosec == T0 + 79 * 10_000_000


def test_split_files_each_complete_and_listed(tmp_path):
    rec = record_sample_bag(tmp_path, split_seconds=1.0, min_split_wall_seconds=0)
    names = [os.path.basename(f) for f in rec.files]
    assert names == ['session_0.mcap', 'session_1.mcap', 'session_2.mcap']
    info = yaml.safe_load((Path(rec.path) / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == names
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 305
    for f, entry in zip(rec.files, info['files']):
        with open(f, 'rb') as fh:
            reader = make_reader(fh)
            assert reader.get_summary().statistics.message_count == entry['message_count']
            assert {m.name for m in reader.iter_metadata()} == {'rosbag2', 'af_hemo_ros'}
    states = [deserialize_message(m.data, HemodynamicState)
              for m in RecordingReader(rec.path).messages(topics=['/virtual_patient/state'])]
    assert [s.sample_index for s in states] == list(range(300))


def test_split_interval_starts_at_a_files_first_stamp_not_at_an_older_message(tmp_path):
    """Topics arrive with different lags (a subscriber behind its publisher takes a state from
    one queue and a seconds-older beat from another in turn): the older messages go into the
    file in progress and do not make the next state split. Measured from the oldest stamp
    instead, every state opened a file (one per message, whose cost made a loaded recorder fall
    further behind and lose states)."""
    with BagRecorder(str(tmp_path), 'lagged', split_seconds=1.0, min_split_wall_seconds=0) as rec:
        rec.add_topic('/virtual_patient/state', HemodynamicState, STATE_QOS)
        rec.add_topic('/virtual_patient/beat', BeatMetrics, STATE_QOS)
        for i in range(150):                      # states over 1.5 s, beats 5 s behind them
            t = T0 + 10 * 10**9 + i * 10_000_000
            rec.write('/virtual_patient/state', stamped(HemodynamicState, t, sample_index=i), t)
            old = t - 5 * 10**9
            rec.write('/virtual_patient/beat', stamped(BeatMetrics, old, beat_index=i), old)
    assert len(rec.files) == 2                    # one split, when the states pass 1 s
    with open(rec.files[0], 'rb') as f:
        first = [deserialize_message(m.data, HemodynamicState).sample_index
                 for _, c, m in make_reader(f).iter_messages() if c.topic.endswith('/state')]
    assert first == list(range(100))


def test_split_by_bytes(tmp_path):
    rec = record_sample_bag(tmp_path, split_bytes=20_000)
    assert len(rec.files) >= 4
    assert sum(1 for _ in RecordingReader(rec.path).messages()) == 305


def test_zstd_compression_option(tmp_path):
    rec = record_sample_bag(tmp_path, compression='zstd')
    with open(rec.files[0], 'rb') as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {'zstd'}
    assert sum(1 for _ in RecordingReader(rec.path).decoded()) == 305


# ---------------------------------------------------------------- safety
@pytest.mark.parametrize('name', ['../x', '/abs', 'a/b', '..', '.', 'a\x00b', 'x/../y', 'a\\b'])
def test_path_escapes_refused(tmp_path, name):
    root = tmp_path / 'rec'
    with pytest.raises(ValueError, match='invalid recording name'):
        BagRecorder(str(root), name)
    assert not root.exists() or list(root.iterdir()) == []
    assert sorted(os.listdir(tmp_path)) in ([], ['rec'])


def test_empty_name_gets_timestamped_default(tmp_path):
    first = BagRecorder(str(tmp_path), '   ')
    second = BagRecorder(str(tmp_path), '')
    first.close()
    second.close()
    assert re.fullmatch(r'af_hemo_\d{8}_\d{6}', first.name)
    assert second.name != first.name and second.name.startswith('af_hemo_')
    assert os.path.isfile(os.path.join(first.path, f'{first.name}_0.mcap'))


def test_existing_recording_never_overwritten(tmp_path):
    rec = record_sample_bag(tmp_path)
    before = {p: os.path.getsize(os.path.join(rec.path, p)) for p in os.listdir(rec.path)}
    with pytest.raises(RecordingExistsError, match='already exists'):
        BagRecorder(str(tmp_path), 'session')
    (tmp_path / 'plainfile').write_text('x')
    with pytest.raises(ValueError):
        BagRecorder(str(tmp_path), 'plainfile')
    assert {p: os.path.getsize(os.path.join(rec.path, p)) for p in os.listdir(rec.path)} == before


def test_close_is_idempotent_and_writes_after_close_fail(tmp_path):
    rec = record_sample_bag(tmp_path)
    rec.close()
    with pytest.raises(ValueError, match='closed'):
        rec.write('/virtual_patient/state', HemodynamicState(), T0)
    with BagRecorder(str(tmp_path), 'other') as other:
        with pytest.raises(ValueError, match='not registered'):
            other.write('/nope', Float64(), T0)
        with pytest.raises(ValueError, match='fully qualified'):
            other.add_topic('relative', Float64, STATE_QOS)
        with pytest.raises(ValueError, match='strings'):
            other.update_provenance({'seed': 3})


def test_provenance_update_is_recorded(tmp_path):
    with BagRecorder(str(tmp_path), 'prov', {'command_line': 'x'}) as rec:
        rec.add_topic('/f', Float64, STATE_QOS)
        rec.write('/f', Float64(data=1.0), T0)
        rec.update_provenance({'seed': '42', 'model_version': '0.1.0'})
    reader = RecordingReader(rec.path)
    assert len(list(reader.messages())) == 1
    assert reader.provenance()['seed'] == '42' and reader.provenance()['command_line'] == 'x'
    assert header_stamp_ns(stamped(PatientEvent, T0 + 5)) == T0 + 5


# ---------------------------------------------------------------- reading damaged files
def test_truncated_last_file_recovered_with_warning(tmp_path):
    rec = record_sample_bag(tmp_path, chunk_size=8_000)
    path = rec.files[0]
    data = Path(path).read_bytes()
    Path(path).write_bytes(data[:len(data) * 2 // 3])
    reader = RecordingReader(rec.path)
    with pytest.warns(RecoveryWarning, match='truncated'):
        states = [m for m in reader.messages(type_names=['af_hemo_msgs/msg/HemodynamicState'])]
    assert 50 < len(states) < 300
    idx = [deserialize_message(m.data, HemodynamicState).sample_index for m in states]
    assert idx == list(range(len(idx)))  # a clean prefix, nothing garbled
    assert reader.reports[0].complete is False and 'truncated' in reader.warnings[0]
    assert reader.provenance()['seed'] == '7'  # written at the start of the file


def test_unlisted_empty_file_in_bag_dir_is_skipped_with_warning(tmp_path):
    rec = record_sample_bag(tmp_path)
    Path(rec.path, 'session_1.mcap').write_bytes(b'')  # a file killed before anything hit the disk
    with pytest.warns(RecoveryWarning, match='skipping unfinished file'):
        reader = RecordingReader(rec.path)
    assert len(list(reader.messages())) == 305


@pytest.mark.parametrize('content, message', [
    (b'', 'empty'), (b'not an mcap file at all', 'not an MCAP file'),
    (b'\x89MCAP0\r\n' + b'\xff' * 3, 'corrupt')])
def test_bad_files_give_clear_errors(tmp_path, content, message):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(content)
    with pytest.raises(ValueError, match=message):
        list(RecordingReader(str(bad)).messages())


def test_missing_paths_and_empty_dirs(tmp_path):
    with pytest.raises(FileNotFoundError):
        RecordingReader(str(tmp_path / 'nope'))
    with pytest.raises(ValueError, match='no MCAP files'):
        RecordingReader(str(tmp_path))
    with pytest.raises(ValueError, match='no recording'):
        RecordingReader([])


def test_reads_a_plain_mcap_file_and_metadata_yaml_path(tmp_path):
    rec = record_sample_bag(tmp_path)
    assert sum(1 for _ in RecordingReader(rec.files[0]).messages()) == 305
    assert sum(1 for _ in RecordingReader(os.path.join(rec.path, 'metadata.yaml')).messages()) == 305
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # a complete bag reads without any warning
        beats = [d for _, d in RecordingReader(rec.path).decoded(type_names=['af_hemo_msgs/msg/BeatMetrics'])]
    assert [b.beat_index for b in beats] == [0, 1, 2]


def test_foreign_mcap_with_schemaless_channel_and_idl_schema(tmp_path):
    """Any MCAP: channels without schema are read raw; undecodable ones give a clean error."""
    from mcap.writer import Writer
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        raw = w.register_channel('/raw', 'cdr', 0)
        idl = w.register_schema('x_msgs/msg/Y', 'ros2idl', b'module x_msgs { };')
        typed = w.register_channel('/idl', 'cdr', idl)
        w.add_message(raw, log_time=1, data=b'\x00\x01\x00\x00', publish_time=1)
        w.add_message(typed, log_time=2, data=b'\x00\x01\x00\x00', publish_time=2)
        w.finish()
    reader = RecordingReader(str(path))
    assert [(m.topic, m.type_name) for m in reader.messages()] == [('/raw', ''), ('/idl', 'x_msgs/msg/Y')]
    with pytest.raises(ValueError, match='cannot decode topic /raw'):
        list(reader.decoded())


def test_listed_but_missing_file_is_a_warning(tmp_path):
    rec = record_sample_bag(tmp_path, split_seconds=1.0, min_split_wall_seconds=0)
    os.remove(rec.files[1])
    with pytest.warns(RecoveryWarning, match='lists missing file'):
        reader = RecordingReader(rec.path)
    assert len(reader.files) == 2 and 0 < len(list(reader.messages())) < 305
