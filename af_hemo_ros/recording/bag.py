"""BagRecorder: write a rosbag2-identical MCAP bag folder, split into crash-safe files.

Layout (as ``ros2 bag record -s mcap`` on Jazzy writes it)::

    <recording_dir>/<name>/<name>_0.mcap, <name>_1.mcap, ...
    <recording_dir>/<name>/metadata.yaml      (BagMetadata v9, rewritten after every split)

Every file is a complete MCAP (``profile ros2``; ``ros2msg`` schemas built by rosbag2's
algorithm; ``cdr`` channels with ``offered_qos_profiles`` + ``topic_type_hash``; messages with
``log_time == publish_time ==`` the sample stamp and ``sequence 0``; Statistics; a ``rosbag2``
metadata record with ``serialized_metadata``), plus an ``af_hemo_ros`` metadata record holding
the provenance (model version, parameters, seed, rhythm, command line...) written at the start
of each file, so even a truncated file says how it was made.

One file per recording by default, as ``ros2 bag record`` writes it; a new file starts only
when asked: once a message is ``split_seconds`` of stamp (sim) time past the current file's
first message (older messages never split: topics arrive with different lags) (but not more often
than every ``min_split_wall_seconds`` of wall time, so a run at 100x real time does not produce
thousands of files) or holds ``split_bytes`` of message data (``max_bag_duration_s`` /
``max_bag_size_mb`` on the node and the recorder).

Crash safety: at least every ``flush_interval_s`` of wall time (default 1 s; on a write, or on
``flush_if_due()`` from the owner's loop when no messages come) the chunk in progress is closed,
written and fsync'ed, so a SIGKILL (or a power cut) loses at most the last interval; the reader
recovers every complete chunk of the unfinished file. Finished files are fsync'ed and listed in
``metadata.yaml``.

Compression: rosbag2's default (no compression, 786432-byte chunks) unless ``compression="zstd"``.

Thread safety: write/close are serialized with a lock. Do not call ``close()`` from a signal
handler (set a flag and close from the main flow; ``atexit`` is fine).
"""
from __future__ import annotations

import os
import re
import shutil
import threading
import time

import mcap
from mcap.writer import CompressionType, Writer

from af_hemo_ros import __version__
from af_hemo_ros.recording.qos_yaml import offered_qos_profiles_string, qos_to_dict
from af_hemo_ros.recording.schema import message_definition, type_hash, type_name_of
from af_hemo_ros.recording.yaml_emit import emit_block
from af_hemo_ros.timebase import NS_PER_S, join_ns

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
ROSBAG2_CHUNK_SIZE = 786432  # libmcap 1.3.0 default, used by rosbag2's default storage preset
PROVENANCE_RECORD = 'af_hemo_ros'
DEFAULT_SPLIT_SECONDS = None     # one file, like ros2 bag record without --max-bag-duration
DEFAULT_SPLIT_BYTES = None       # ... and without --max-bag-size
DEFAULT_MIN_SPLIT_WALL_SECONDS = 1.0
DEFAULT_FLUSH_INTERVAL_S = 1.0   # a SIGKILL loses at most about this much wall time
_COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD}
_BAD_NAME_CHARS = re.compile(r'[\x00-\x1f/\\]')
# File names are limited to 255 bytes (NAME_MAX of ext4, xfs, btrfs, tmpfs); the longest file
# of a bag is ``<name>_<split index>.mcap``: keep room for a six-digit split index.
NAME_MAX_BYTES = 255
LONGEST_FILE_SUFFIX = '_999999.mcap'
MAX_BAG_NAME_BYTES = NAME_MAX_BYTES - len(LONGEST_FILE_SUFFIX)


class RecordingExistsError(FileExistsError, ValueError):
    """The requested recording already exists (never overwritten)."""


def default_bag_name(now: float | None = None) -> str:
    """``af_hemo_YYYYmmdd_HHMMSS`` in local time."""
    return time.strftime('af_hemo_%Y%m%d_%H%M%S', time.localtime(now))


def validate_bag_name(name: str) -> str:
    """The bag name if it is one safe path component; ValueError otherwise.

    Refused: '/', '\\', NUL or control characters, '..' anywhere, '.' and absolute paths.
    Surrounding whitespace is stripped; the empty name is the caller's business (see
    ``resolve_bag_dir``).
    """
    if not isinstance(name, str):
        raise ValueError(f'recording name must be a string, got {type(name).__name__}')
    stripped = name.strip()
    if (os.path.isabs(stripped) or _BAD_NAME_CHARS.search(stripped) or '..' in stripped
            or stripped in ('', '.') or (os.altsep and os.altsep in stripped)):
        raise ValueError(f'invalid recording name {name!r}: it must be a single path component '
                         "(no '/', no '..', not absolute, not empty)")
    size = len(os.fsencode(stripped))
    if size > MAX_BAG_NAME_BYTES:
        raise ValueError(f'recording name too long: {size} bytes, at most {MAX_BAG_NAME_BYTES} '
                         f'(file names are limited to {NAME_MAX_BYTES} bytes, and the bag\'s files '
                         f'add up to {len(LONGEST_FILE_SUFFIX)} for "{LONGEST_FILE_SUFFIX}")')
    return stripped


def resolve_bag_dir(recording_dir: str, name: str | None) -> tuple[str, str]:
    """(bag name, bag directory path) under ``recording_dir``; nothing is created.

    An empty/None name becomes a timestamped default (with a numeric suffix if taken).
    Raises ValueError for unsafe names and RecordingExistsError for existing recordings.
    """
    if not recording_dir or not str(recording_dir).strip():
        raise ValueError('recording_dir must not be empty')
    root = os.path.realpath(os.path.expanduser(str(recording_dir)))
    if os.path.exists(root) and not os.path.isdir(root):
        raise ValueError(f'recording_dir {root} exists and is not a directory')
    if name is None or (isinstance(name, str) and not name.strip()):
        base = default_bag_name()
        bag, n = base, 1
        while os.path.lexists(os.path.join(root, bag)):
            bag, n = f'{base}_{n}', n + 1
    else:
        bag = validate_bag_name(name)
    path = os.path.join(root, bag)
    if os.path.lexists(path):
        raise RecordingExistsError(f'recording {path} already exists (refusing to overwrite)')
    return bag, path


def header_stamp_ns(msg) -> int:
    """``msg.header.stamp`` in nanoseconds."""
    stamp = msg.header.stamp
    return join_ns(stamp.sec, stamp.nanosec)


def _serialize(msg) -> bytes:
    """rclpy's C serializer (imported on first use: reading bags never needs rclpy)."""
    global _serialize
    from rclpy.serialization import serialize_message
    _serialize = serialize_message
    return serialize_message(msg)


class _Topic:
    __slots__ = ('name', 'type_name', 'qos_profiles', 'qos_string', 'type_hash', 'definition', 'count')

    def __init__(self, name, type_name, qos_profiles, definition=None, hash_string=None):
        self.name = name
        self.type_name = type_name
        self.qos_profiles = qos_profiles
        self.qos_string = offered_qos_profiles_string(qos_profiles)
        self.type_hash = type_hash(type_name) if hash_string is None else hash_string
        self.definition = definition     # None: built from the installed .msg files
        self.count = 0


class _FileStats:
    __slots__ = ('path', 'count', 'first_ns', 'start_ns', 'end_ns', 'bytes', 'wall_start')

    def __init__(self, path, wall_start):
        self.path = path
        self.count = 0
        self.first_ns = None    # stamp of the file's first message: where its split interval starts
        self.start_ns = None    # min / max stamp in the file (metadata.yaml)
        self.end_ns = None
        self.bytes = 0
        self.wall_start = wall_start

    def add(self, stamp_ns, size):
        self.count += 1
        self.bytes += size
        if self.first_ns is None:
            self.first_ns = stamp_ns
        self.start_ns = stamp_ns if self.start_ns is None else min(self.start_ns, stamp_ns)
        self.end_ns = stamp_ns if self.end_ns is None else max(self.end_ns, stamp_ns)


class BagRecorder:
    """Write ROS 2 messages into ``<recording_dir>/<name>/`` as a rosbag2 MCAP bag.

    ``split_seconds`` / ``split_bytes``: None or 0 = never split on that criterion (default:
    one file). Extra keyword arguments: ``compression`` ("none" = rosbag2 default, or "zstd"),
    ``chunk_size`` (bytes, default 786432), ``min_split_wall_seconds`` (default 1 s; 0 splits
    purely on stamp time), ``flush_interval_s`` (default 1 s of wall time), ``clock`` (the
    monotonic clock in seconds, for tests).
    """

    def __init__(self, recording_dir: str, name: str | None, provenance: dict[str, str] | None = None,
                 split_seconds: float | None = DEFAULT_SPLIT_SECONDS,
                 split_bytes: int | None = DEFAULT_SPLIT_BYTES,
                 *, compression: str = 'none', chunk_size: int = ROSBAG2_CHUNK_SIZE,
                 min_split_wall_seconds: float = DEFAULT_MIN_SPLIT_WALL_SECONDS,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, clock=time.monotonic):
        if compression not in _COMPRESSION:
            raise ValueError(f'compression must be one of {sorted(_COMPRESSION)}, got {compression!r}')
        for label, value in (('split_seconds', split_seconds), ('split_bytes', split_bytes)):
            if value is not None and not value >= 0:
                raise ValueError(f'{label} must be >= 0 (0 or None: no split), got {value!r}')
        if not chunk_size > 0:
            raise ValueError('chunk_size must be positive')
        if min_split_wall_seconds < 0:
            raise ValueError('min_split_wall_seconds must be >= 0')
        if not flush_interval_s > 0:
            raise ValueError(f'flush_interval_s must be positive, got {flush_interval_s!r}')
        self._provenance = self._checked_provenance(provenance or {})
        self._provenance.setdefault('af_hemo_ros_version', __version__)
        self.name, self.path = resolve_bag_dir(recording_dir, name)
        self._split_ns = int(round(split_seconds * NS_PER_S)) if split_seconds else None
        self._split_bytes = int(split_bytes) if split_bytes else None
        self._flush_interval = float(flush_interval_s)
        self._clock = clock
        self._last_flush = clock()
        self.flush_count = 0       # chunk flushes forced by the interval (for tests/benchmarks)
        self._min_split_wall = float(min_split_wall_seconds)
        self._compression = compression
        self._chunk_size = int(chunk_size)
        self._topics: dict[str, _Topic] = {}
        self._finished: list[_FileStats] = []
        self._lock = threading.Lock()
        self._closed = False
        self._writer = None
        self._stream = None
        self.error = ''          # why the recording stopped by itself (e.g. disk full), if it did
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        try:
            os.mkdir(self.path)  # atomic: a concurrent recorder with the same name loses here
        except FileExistsError as exc:
            raise RecordingExistsError(f'recording {self.path} already exists (refusing to overwrite)') from exc
        try:
            self._open_file()
        except BaseException:
            # A failed start leaves nothing behind: the name stays free for the next attempt.
            self._closed = True
            self._discard_stream()
            shutil.rmtree(self.path, ignore_errors=True)
            raise

    # ------------------------------------------------------------------ public API
    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def files(self) -> list[str]:
        """Paths of all files of this bag so far (finished ones, then the open one)."""
        current = [self._current.path] if self._writer is not None else []
        return [f.path for f in self._finished] + current

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    @property
    def provenance(self) -> dict[str, str]:
        return dict(self._provenance)

    def add_topic(self, topic_name: str, msg_type, qos_profile, *, definition=None,
                  type_hash_string: str | None = None) -> None:
        """Register a channel. ``msg_type``: an rclpy message class or a ``pkg/msg/Type`` string;
        ``qos_profile``: an ``rclpy.qos.QoSProfile`` or a list of them (one per publisher), or
        rosbag2 QoS dicts. ``definition`` (a schema.MessageDefinition) and ``type_hash_string``
        copy another bag's schema as is (bag merge) instead of building it from the .msg files."""
        if not isinstance(topic_name, str) or not topic_name.startswith('/'):
            raise ValueError(f'topic name must be fully qualified (start with "/"), got {topic_name!r}')
        type_name = msg_type if isinstance(msg_type, str) else type_name_of(msg_type)
        profiles = qos_profile if isinstance(qos_profile, (list, tuple)) else [qos_profile]
        qos = [p if isinstance(p, dict) else qos_to_dict(p) for p in profiles]
        with self._lock:
            self._check_open()
            if topic_name in self._topics:
                if self._topics[topic_name].type_name != type_name:
                    raise ValueError(f'topic {topic_name} already registered with type '
                                     f'{self._topics[topic_name].type_name}')
                return
            topic = _Topic(topic_name, type_name, qos, definition, type_hash_string)
            self._topics[topic_name] = topic
            self._register(topic)

    def write(self, topic_name: str, msg, stamp_ns: int) -> None:
        """Serialize ``msg`` (rclpy) and store it at ``stamp_ns`` (log = publish time)."""
        self.write_serialized(topic_name, _serialize(msg), stamp_ns)

    def write_serialized(self, topic_name: str, data: bytes, stamp_ns: int) -> None:
        """Store already CDR-serialized bytes (e.g. from a ``raw=True`` subscription)."""
        with self._lock:
            self._check_open()
            topic = self._topics.get(topic_name)
            if topic is None:
                raise ValueError(f'topic {topic_name!r} is not registered (call add_topic first)')
            stamp_ns = int(stamp_ns)
            if stamp_ns < 0:
                raise ValueError(f'stamp_ns must be >= 0, got {stamp_ns}')
            try:
                if self._split_due(stamp_ns):
                    self._finish_file()
                    self._open_file()
                self._writer.add_message(self._channel_ids[topic_name], log_time=stamp_ns, data=data,
                                         publish_time=stamp_ns, sequence=0)
                self._current.add(stamp_ns, len(data))
                topic.count += 1
                self._flush_if_due_locked()
            except OSError as exc:
                self._fail(exc)
                raise

    def flush_if_due(self) -> bool:
        """Flush + fsync the chunk in progress if ``flush_interval_s`` has passed since the last
        flush (call it from the owner's loop: writes alone do not come when the source pauses).
        True if it flushed."""
        with self._lock:
            if self._closed:
                return False
            try:
                return self._flush_if_due_locked()
            except OSError as exc:
                self._fail(exc)
                raise

    def _flush_if_due_locked(self) -> bool:
        now = self._clock()
        if now - self._last_flush < self._flush_interval:
            return False
        self._last_flush = now
        if self._writer is None or self._current.count == self._flushed_count:
            return False            # nothing new since the last flush
        self._writer.flush()        # closes the chunk in progress and writes it out
        os.fsync(self._stream.fileno())
        self._flushed_count = self._current.count
        self.flush_count += 1
        return True

    def update_provenance(self, extra: dict[str, str]) -> None:
        """Merge ``extra`` into the provenance; a new record goes into the current file now
        (readers merge records in order, last value wins) and into every later file."""
        extra = self._checked_provenance(extra)
        with self._lock:
            self._check_open()
            self._provenance.update(extra)
            self._writer.add_metadata(PROVENANCE_RECORD, dict(self._provenance))

    def close(self) -> None:
        """Finish the current file and write metadata.yaml. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._writer is not None:
                try:
                    self._finish_file()
                except OSError as exc:
                    self._fail(exc)
                    raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):  # last resort; close() explicitly
        try:
            if not self._closed and self._writer is not None:
                self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _checked_provenance(provenance: dict) -> dict[str, str]:
        if not isinstance(provenance, dict):
            raise ValueError('provenance must be a dict of strings')
        for key, value in provenance.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ValueError(f'provenance must map strings to strings; bad entry {key!r}: {value!r}')
        return dict(provenance)

    def _check_open(self):
        if self._closed:
            raise ValueError(f'recording {self.path} is closed'
                             + (f' (it stopped: {self.error})' if self.error else ''))

    def _fail(self, exc: OSError) -> None:
        """Storage failed (disk full, I/O error): the recording ends here. Finished files and
        metadata.yaml stay as they are; the unfinished file keeps what reached the disk (the
        reader recovers its complete chunks). The file is closed so nothing holds the disk."""
        self.error = str(exc)
        self._closed = True
        self._discard_stream()

    def _discard_stream(self) -> None:
        stream, self._stream, self._writer = self._stream, None, None
        if stream is not None:
            try:
                stream.close()
            except OSError:
                pass        # the buffered rest cannot be written either; the fd is closed anyway

    def _split_due(self, stamp_ns: int) -> bool:
        current = self._current
        if current.count == 0:
            return False
        if self._split_bytes is not None and current.bytes >= self._split_bytes:
            return True
        # measured from the file's first stamp, not its oldest: topics arrive with different lags
        # (a backlog of beats can be seconds older than the newest state), and an older message
        # must not make the next newer one split (that was a split per message, whose cost made
        # the recorder fall further behind and lose states from its DDS queue under load)
        return (self._split_ns is not None and stamp_ns - current.first_ns >= self._split_ns
                and self._clock() - current.wall_start >= self._min_split_wall)

    def _open_file(self):
        index = len(self._finished)
        path = os.path.join(self.path, f'{self.name}_{index}.mcap')
        self._stream = open(path, 'xb')  # exclusive: never overwrite
        self._writer = Writer(self._stream, chunk_size=self._chunk_size,
                              compression=_COMPRESSION[self._compression])
        self._writer.start(profile='ros2', library=f'af_hemo_ros/{__version__}; mcap-python/{mcap.__version__}')
        self._writer.add_metadata(PROVENANCE_RECORD, dict(self._provenance))
        self._stream.flush()  # a file killed from here on still has a valid header + provenance
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._current = _FileStats(path, self._clock())
        self._flushed_count = 0
        for topic in self._topics.values():
            self._register(topic)

    def _register(self, topic: _Topic):
        schema_id = self._schema_ids.get(topic.type_name)
        if schema_id is None:
            definition = topic.definition or message_definition(topic.type_name)
            schema_id = self._writer.register_schema(definition.name, definition.encoding, definition.data)
            self._schema_ids[topic.type_name] = schema_id
        self._channel_ids[topic.name] = self._writer.register_channel(
            topic.name, 'cdr', schema_id,
            {'offered_qos_profiles': topic.qos_string, 'topic_type_hash': topic.type_hash})

    def _finish_file(self):
        files = self._finished + [self._current]
        self._writer.add_metadata('rosbag2', {'serialized_metadata': emit_block(self._bag_metadata(files))})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._writer = self._stream = None
        self._finished.append(self._current)
        self._write_metadata_yaml()

    def _bag_metadata(self, files: list[_FileStats]) -> dict:
        """BagMetadata v9 in rosbag2's key order (rosbag2_storage/yaml.hpp)."""
        starts = [f.start_ns for f in files if f.count]
        ends = [f.end_ns for f in files if f.count]
        start = min(starts) if starts else 0
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f.count for f in files),
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': [dict(q) for q in t.qos_profiles],
                    'type_description_hash': t.type_hash,
                }, 'message_count': t.count}
                for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [os.path.basename(f.path) for f in files],
            'files': [{
                'path': os.path.basename(f.path),
                'starting_time': {'nanoseconds_since_epoch': f.start_ns or 0},
                'duration': {'nanoseconds': (f.end_ns - f.start_ns) if f.count else 0},
                'message_count': f.count,
            } for f in files],
            'custom_data': dict(self._provenance) or None,
            'ros_distro': ROS_DISTRO,
        }

    def _write_metadata_yaml(self):
        text = emit_block({'rosbag2_bagfile_information': self._bag_metadata(self._finished)})
        final = os.path.join(self.path, 'metadata.yaml')
        tmp = final + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, final)  # atomic: a kill never leaves a half-written metadata.yaml
