"""Read our recordings or any rosbag2 MCAP bag, recovering what truncated files still hold.

Accepts a bag directory (files from ``metadata.yaml``, plus any ``*.mcap`` it does not list —
e.g. the unfinished last file of a killed recording), a ``metadata.yaml`` path, or a single
``.mcap`` file. Every file is read sequentially with ``mcap.stream_reader.StreamReader``:
Schema, Channel, Metadata and Message records (also those inside chunks) are collected until
the footer. If the file breaks off before the footer (a killed recorder), reading stops at
the break and a ``RecoveryWarning`` says how many messages were recovered; messages in the
incomplete last chunk are lost. A chunk whose CRC does not match (damaged bytes) is skipped
with a warning, and reading goes on with the next chunk.

Decoding uses the ``ros2msg`` schemas stored in the file (``mcap_ros2``), so no ROS install
and no rclpy are needed, and any rosbag2 bag with our types works.

Errors (``ValueError``/``FileNotFoundError``, one clear line): missing path, empty file, a
file that is not MCAP, a file with no valid MCAP header, a directory without MCAP files.
"""
from __future__ import annotations

import glob
import os
import re
import warnings
from dataclasses import dataclass, field
from typing import Iterable, Iterator

from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

MCAP_MAGIC = b'\x89MCAP0\r\n'
_SPLIT_INDEX = re.compile(r'_(\d+)\.mcap$')


class RecoveryWarning(UserWarning):
    """A file was truncated (e.g. the recorder was killed); only part of it was read."""


@dataclass
class RecordedMessage:
    """One message as stored: raw CDR ``data`` plus where and when."""
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    file: str
    schema: Schema | None = field(repr=False)
    channel: Channel = field(repr=False)


@dataclass
class FileReport:
    """What reading one file found."""
    path: str
    messages: int = 0
    complete: bool = False
    error: str = ''
    truncated: bool = False       # the file ends before its footer (vs. damaged bytes)
    bad_chunks: int = 0           # chunks skipped because their CRC did not match


def _check_mcap_file(path: str) -> None:
    if not os.path.exists(path):
        raise FileNotFoundError(f'no such recording: {path}')
    if os.path.isdir(path):
        raise IsADirectoryError(f'{path} is a directory, expected an .mcap file')
    size = os.path.getsize(path)
    if size == 0:
        raise ValueError(f'{path} is empty (0 bytes): not a recording')
    with open(path, 'rb') as f:
        magic = f.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        raise ValueError(f'{path} is not an MCAP file (bad magic bytes)')


def _split_sort_key(path: str):
    match = _SPLIT_INDEX.search(os.path.basename(path))
    return (int(match.group(1)) if match else -1, os.path.basename(path))


def bag_files(path: str) -> list[tuple[str, bool]]:
    """(file, required) for the MCAP files of a recording path (bag dir, metadata.yaml or .mcap).

    ``required`` is False for files of a bag directory that its metadata.yaml does not list (the
    unfinished last file of a killed recording): damage there is a warning, not an error.
    """
    path = os.path.expanduser(str(path))
    if not os.path.exists(path):
        raise FileNotFoundError(f'no such recording: {path}')
    if os.path.isfile(path) and os.path.basename(path) == 'metadata.yaml':
        path = os.path.dirname(path) or '.'
    if os.path.isfile(path):
        return [(path, True)]
    listed: list[str] = []
    metadata_path = os.path.join(path, 'metadata.yaml')
    if os.path.isfile(metadata_path):
        listed = _files_from_metadata(metadata_path)
    present = sorted(glob.glob(os.path.join(glob.escape(path), '*.mcap')), key=_split_sort_key)
    missing = [p for p in listed if not os.path.exists(p)]
    if missing:
        warnings.warn(f'{metadata_path} lists missing file(s): {", ".join(map(os.path.basename, missing))}',
                      RecoveryWarning, stacklevel=3)
    listed = [p for p in listed if os.path.exists(p)]
    extra = [p for p in present if p not in listed]
    if not listed and not extra:
        raise ValueError(f'{path} holds no MCAP files (not a recording)')
    return [(p, True) for p in listed] + [(p, False) for p in extra]


def _files_from_metadata(metadata_path: str) -> list[str]:
    import yaml
    base = os.path.dirname(metadata_path)
    try:
        with open(metadata_path, encoding='utf-8') as f:
            info = (yaml.safe_load(f) or {}).get('rosbag2_bagfile_information', {})
        names = info.get('relative_file_paths') or [entry['path'] for entry in info.get('files', [])]
        return [os.path.join(base, str(name)) for name in names]
    except Exception as exc:  # a broken metadata.yaml must not hide the data files
        warnings.warn(f'{metadata_path} unreadable ({exc}); using the .mcap files found', RecoveryWarning,
                      stacklevel=3)
        return []


class RecordingReader:
    """Iterate the messages of one or more recordings (bag dirs or .mcap files).

    ``reports`` (one ``FileReport`` per file read) and ``warnings`` (text) fill in as files are
    read; ``metadata`` collects every MCAP Metadata record as (name, dict) in file order.
    """

    def __init__(self, paths: str | Iterable[str]):
        paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
        if not paths:
            raise ValueError('no recording given')
        self.files: list[str] = []
        self._required: dict[str, bool] = {}
        self.warnings: list[str] = []
        for p in paths:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always', RecoveryWarning)
                files = bag_files(os.fspath(p))
            for w in caught:
                self._warn(str(w.message))
            for f, required in files:
                if f in self._required:
                    continue
                try:
                    _check_mcap_file(f)
                except (ValueError, OSError) as exc:
                    if required:
                        raise
                    self._warn(f'skipping unfinished file: {exc}')
                    continue
                self.files.append(f)
                self._required[f] = required
        if not self.files:
            raise ValueError(f'no readable MCAP file in {", ".join(map(str, paths))}')
        self._open_warnings = list(self.warnings)
        self.reports: list[FileReport] = []
        self.metadata: list[tuple[str, dict]] = []
        self.topic_types: dict[str, str] = {}

    def messages(self, type_names: Iterable[str] | None = None,
                 topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """All messages (optionally of the given types / topics), file by file, in file order."""
        wanted_types = set(type_names) if type_names is not None else None
        wanted_topics = set(topics) if topics is not None else None
        self.reports, self.warnings, self.metadata = [], list(self._open_warnings), []
        for path in self.files:
            yield from self._read_file(path, wanted_types, wanted_topics)

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        warnings.warn(text, RecoveryWarning, stacklevel=3)

    def decoded(self, type_names: Iterable[str] | None = None,
                topics: Iterable[str] | None = None) -> Iterator[tuple[RecordedMessage, object]]:
        """(message, decoded object) pairs, decoded with the file's own ros2msg schema."""
        from mcap_ros2.decoder import DecoderFactory
        factory, current_file, cache = None, None, {}
        for msg in self.messages(type_names, topics):
            if msg.file != current_file:  # schema ids are per file
                factory, current_file, cache = DecoderFactory(), msg.file, {}
            key = msg.channel.schema_id
            decoder = cache.get(key)
            if decoder is None:
                decoder = factory.decoder_for(msg.channel.message_encoding, msg.schema)
                if decoder is None:
                    encoding = msg.schema.encoding if msg.schema else 'no schema'
                    raise ValueError(f'{msg.file}: cannot decode topic {msg.topic} '
                                     f'(encoding {msg.channel.message_encoding}/{encoding})')
                cache[key] = decoder
            yield msg, decoder(msg.data)

    def provenance(self) -> dict[str, str]:
        """Merged ``af_hemo_ros`` metadata records (later records win); read messages first."""
        merged: dict[str, str] = {}
        for name, data in self.metadata:
            if name == 'af_hemo_ros':
                merged.update(data)
        return merged

    def _read_file(self, path, wanted_types, wanted_topics) -> Iterator[RecordedMessage]:
        report = FileReport(path)
        self.reports.append(report)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        keep: dict[int, bool] = {}
        seen_header = False
        last_time = None
        size = os.path.getsize(path)
        with open(path, 'rb') as f:
            # Chunks are checked one by one (not the whole data section), so one damaged
            # chunk costs only its own messages.
            reader = StreamReader(f, emit_chunks=True, record_size_limit=size)
            try:
                for record in self._unchunked(reader.records, report):
                    if isinstance(record, Message):
                        use = keep.get(record.channel_id)
                        if use is None:
                            continue
                        if use:
                            channel = channels[record.channel_id]
                            schema = schemas.get(channel.schema_id)  # None for schemaless channels
                            report.messages += 1
                            last_time = record.log_time
                            yield RecordedMessage(channel.topic, schema.name if schema else '', record.log_time,
                                                  record.publish_time, record.data, path, schema, channel)
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                        schema = schemas.get(record.schema_id)
                        type_name = schema.name if schema else ''
                        self.topic_types.setdefault(record.topic, type_name)
                        keep[record.id] = ((wanted_types is None or type_name in wanted_types)
                                           and (wanted_topics is None or record.topic in wanted_topics))
                    elif isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Metadata):
                        self.metadata.append((record.name, dict(record.metadata)))
                    elif isinstance(record, Header):
                        seen_header = True
                report.complete = True
            except Exception as exc:  # truncated or damaged: keep what was read so far
                report.error = f'{type(exc).__name__}: {exc}'
                # a record longer than the whole file: it was cut off (or its length damaged)
                report.truncated = (isinstance(exc, (EndOfFile, RecordLengthLimitExceeded))
                                    or f.tell() >= size)
        if not seen_header:
            text = f'{path} is corrupt: no valid MCAP header ({report.error or "empty"})'
            if self._required[path]:
                raise ValueError(text)
            self._warn(f'skipping unfinished file: {text}')
            return
        selected = ' of the selected type(s)' if wanted_types is not None or wanted_topics is not None else ''
        if report.bad_chunks:
            self._warn(f'{path} is damaged: {report.bad_chunks} chunk(s) failed the CRC check and '
                       f'were skipped (their messages are lost); recovered {report.messages} '
                       f'message(s){selected} from the rest')
        if not report.complete:
            where = f' up to log time {last_time} ns' if last_time is not None else ''
            what = ('is truncated (unfinished recording?)' if report.truncated
                    else 'is damaged (unreadable record)')
            self._warn(f'{path} {what}: recovered {report.messages} message(s){selected}{where}; '
                       f'the rest of the file is lost [{report.error}]')

    @staticmethod
    def _unchunked(records, report: FileReport):
        """The records with every chunk broken up into its records; a chunk that fails its
        CRC check is counted in ``report.bad_chunks`` and skipped."""
        for record in records:
            if isinstance(record, Chunk):
                try:
                    yield from breakup_chunk(record, validate_crc=True)
                except Exception:   # CRC mismatch, or a chunk too damaged to decompress
                    report.bad_chunks += 1
            else:
                yield record
