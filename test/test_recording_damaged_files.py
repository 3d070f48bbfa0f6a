"""Truncated and CRC-damaged .mcap files: the reader says what is wrong and how much it
recovered, and `af-hemo analyze` shows that finding also when no beat survived."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState
from af_hemo_ros.recording.bag import BagRecorder
from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning

T0 = 1_765_000_000_000_000_000
BEAT = 'af_hemo_msgs/msg/BeatMetrics'


def stamped(cls, t_ns, **fields):
    msg = cls(**fields)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def write_session(tmp_path, n_beats=120, chunk_size=4_000):
    """One .mcap: 100 Hz states and a beat every 80 states (small chunks: many of them)."""
    # a frozen clock: no wall-time flush, so the chunk layout (and which chunk is damaged) is
    # the same on every run, however slow the machine
    with BagRecorder(str(tmp_path), 'session', chunk_size=chunk_size, split_seconds=1e6,
                     clock=lambda: 0.0) as rec:
        rec.add_topic('/virtual_patient/state', HemodynamicState, QoSProfile(depth=10))
        rec.add_topic('/virtual_patient/beat', BeatMetrics, QoSProfile(depth=10))
        for i in range(n_beats * 80):
            t = T0 + i * 10_000_000
            rec.write('/virtual_patient/state', stamped(HemodynamicState, t, sample_index=i), t)
            if i % 80 == 79:
                rec.write('/virtual_patient/beat', stamped(
                    BeatMetrics, t, beat_index=i // 80, rhythm='af', met=1.0,
                    resting_heart_rate_bpm=70.0, rr_s=0.8, heart_rate_bpm=75.0, sv=70.0, co=5.0), t)
    assert len(rec.files) == 1
    return Path(rec.files[0])


def flip_bytes_in_a_chunk(path: Path, fraction: float) -> None:
    """Invert 4 bytes inside a chunk holding a beat, at about ``fraction`` of the file: its CRC
    fails (and at least one beat is lost with it)."""
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    beat_channel = next(c.id for c in summary.channels.values() if c.topic.endswith('/beat'))
    chunks = [c for c in summary.chunk_indexes if beat_channel in c.message_index_offsets]
    chunk = chunks[int(len(chunks) * fraction)]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 4] = bytes(b ^ 0xFF for b in data[middle:middle + 4])
    path.write_bytes(bytes(data))


def analyze(path, *args):
    # run where the bag is: the default timeline figure goes to the working directory
    return subprocess.run([sys.executable, '-m', 'af_hemo_ros.cli', 'analyze', str(path), *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=os.path.dirname(os.path.abspath(path)))


def test_a_crc_failure_is_named_and_the_rest_of_the_file_still_read(tmp_path):
    path = write_session(tmp_path)
    flip_bytes_in_a_chunk(path, 0.5)
    reader = RecordingReader(str(path))
    with pytest.warns(RecoveryWarning, match='CRC'):
        beats = list(reader.messages(type_names=[BEAT]))
    assert 100 < len(beats) < 120                      # one chunk lost, the chunks after it kept
    text = reader.warnings[-1]
    assert 'failed the CRC check' in text and f'recovered {len(beats)} message(s)' in text
    assert str(path) in text


def test_analyze_prints_the_truncation_when_no_beat_survived(tmp_path):
    path = write_session(tmp_path, n_beats=20, chunk_size=786432)      # one big chunk
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    res = analyze(path)
    assert res.returncode == 2 and 'Traceback' not in res.stderr
    assert 'no af_hemo_msgs/msg/BeatMetrics messages' in res.stderr
    assert 'truncated' in res.stderr and 'recovered 0 message(s)' in res.stderr, res.stderr
    assert res.stderr.count('\n') == 1


def test_analyze_prints_the_crc_finding_when_no_beat_survived(tmp_path):
    path = write_session(tmp_path, n_beats=20, chunk_size=786432)
    flip_bytes_in_a_chunk(path, 0.0)
    res = analyze(path)
    assert res.returncode == 2 and 'Traceback' not in res.stderr
    assert 'CRC' in res.stderr and 'recovered 0 message(s)' in res.stderr, res.stderr


def test_analyze_warns_with_the_count_when_beats_survived(tmp_path):
    path = write_session(tmp_path)
    flip_bytes_in_a_chunk(path, 0.5)
    res = analyze(path, '--skip-beats', '0')
    assert res.returncode == 0, res.stderr
    assert 'warning' in res.stderr and 'CRC' in res.stderr and 'recovered' in res.stderr
    assert 'beats from 1 file' in res.stdout
