"""BagRecorder when the file system says no: long names, full disks, failed starts.

A start that fails leaves nothing behind (the name stays free); names that cannot fit the
file system's 255-byte limit together with the file suffix are refused before anything is
created; a disk that fills up mid-recording raises OSError from write/close without leaking
the open file.
"""
import errno
import os

import pytest
from rclpy.qos import QoSProfile

from af_hemo_msgs.msg import HemodynamicState
from af_hemo_ros.recording import bag as bag_module
from af_hemo_ros.recording.bag import MAX_BAG_NAME_BYTES, BagRecorder
from fs_helpers import mounted_tmpfs

T0 = 1_765_000_000_000_000_000


def state(i):
    msg = HemodynamicState(sample_index=i, p_la=float(i))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(T0 + i * 10_000_000, 1_000_000_000)
    return msg


def test_a_name_too_long_for_the_file_system_is_refused_up_front_every_time(tmp_path):
    for _ in range(2):      # the second attempt gets the same answer, not "already exists"
        with pytest.raises(ValueError, match='too long'):
            BagRecorder(str(tmp_path), 'n' * 250)
    assert list(tmp_path.iterdir()) == []
    # multi-byte characters count in bytes (UTF-8), as the file system counts them
    with pytest.raises(ValueError, match='too long'):
        BagRecorder(str(tmp_path), 'é' * (MAX_BAG_NAME_BYTES // 2 + 1))
    # the longest allowed name works, with its longest file name within 255 bytes
    with BagRecorder(str(tmp_path), 'n' * MAX_BAG_NAME_BYTES) as rec:
        rec.add_topic('/s', HemodynamicState, QoSProfile(depth=10))
        rec.write('/s', state(0), T0)
    assert all(len(os.fsencode(p.name)) <= 255 for p in (tmp_path / ('n' * MAX_BAG_NAME_BYTES)).iterdir())


def test_a_start_that_fails_removes_its_folder_and_the_name_stays_free(tmp_path, monkeypatch):
    real_open = BagRecorder._open_file

    def no_space(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(BagRecorder, '_open_file', no_space)
    for _ in range(2):
        with pytest.raises(OSError, match='No space left'):
            BagRecorder(str(tmp_path), 'walk1')
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(BagRecorder, '_open_file', real_open)
    BagRecorder(str(tmp_path), 'walk1').close()
    assert (tmp_path / 'walk1' / 'metadata.yaml').is_file()


def test_a_failed_first_file_is_removed_as_well(tmp_path, monkeypatch):
    """The file was created, then writing its header failed: file and folder both go."""
    def broken_start(self, *args, **kwargs):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(bag_module.Writer, 'start', broken_start)
    with pytest.raises(OSError, match='Input/output error'):
        BagRecorder(str(tmp_path), 'walk1')
    assert list(tmp_path.iterdir()) == []


def test_full_disk_at_start_and_during_a_recording(tmp_path):
    with mounted_tmpfs(tmp_path / 'small', size='700k') as small:
        (small / 'filler').write_bytes(b'\0' * (700 * 1024))         # the disk is full
        for _ in range(2):
            with pytest.raises(OSError, match='No space left'):
                BagRecorder(str(small), 'walk1')
        assert sorted(p.name for p in small.iterdir()) == ['filler']
        (small / 'filler').unlink()
        rec = BagRecorder(str(small), 'walk1')
        rec.add_topic('/s', HemodynamicState, QoSProfile(depth=10))
        with pytest.raises(OSError, match='No space left'):
            for i in range(100_000):                                  # ~30 MB: more than fits
                rec.write('/s', state(i), T0 + i * 10_000_000)
        assert rec.closed and 'No space left' in rec.error
        rec.close()                                    # already reported: nothing more to raise
        assert rec._stream is None                     # no open file keeps the disk busy
        with pytest.raises(ValueError, match='closed'):
            rec.write('/s', state(0), T0)


def test_read_only_directory_is_refused_and_leaves_nothing(tmp_path):
    with mounted_tmpfs(tmp_path / 'ro', read_only=True) as ro:
        with pytest.raises(OSError, match='Read-only'):
            BagRecorder(str(ro), 'walk1')
        assert list(ro.iterdir()) == []
