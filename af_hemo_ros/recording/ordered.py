"""Messages of one or more recordings in log-time order (for play, merge, bag info). ROS-free.

A complete file is read through its index (``mcap`` SeekingReader, ``log_time_order``), so a
long recording streams without being held in memory. A file without a summary (the unfinished
last file of a killed recording) is read with the crash-recovering :class:`RecordingReader`
and sorted in memory; its ``RecoveryWarning`` text lands in ``OrderedRecording.warnings``.
Files are then merged by log time (split files of one bag do not overlap, several bags may).
"""
from __future__ import annotations

import heapq
import warnings
from dataclasses import dataclass, field
from typing import Iterable, Iterator

from mcap.reader import make_reader

from af_hemo_ros.recording.reader import RecordedMessage, RecordingReader, RecoveryWarning


@dataclass
class TopicInfo:
    """A channel as recorded: name, type, serialization, offered-QoS YAML string, schema."""
    name: str
    type_name: str
    message_encoding: str
    offered_qos_profiles: str
    type_hash: str
    schema_encoding: str
    schema_data: bytes = field(repr=False)


def _summary(path: str):
    """The file's summary (None when it has none: unfinished file)."""
    try:
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
    except Exception:       # no footer / damaged summary: read it sequentially instead
        return None
    return summary if summary is not None and summary.statistics is not None else None


class OrderedRecording:
    """``OrderedRecording(paths).messages(topics, start_ns)``: RecordedMessage in log-time order.

    ``files``: the MCAP files (as :class:`RecordingReader` finds them); ``topics``: name ->
    TopicInfo (filled when the files are opened); ``warnings``: recovery notes.
    """

    def __init__(self, paths: str | Iterable[str]):
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RecoveryWarning)
            self._reader = RecordingReader(paths)
        self.files = list(self._reader.files)
        self.warnings: list[str] = list(self._reader.warnings)
        self.summaries = {f: _summary(f) for f in self.files}
        self.topics: dict[str, TopicInfo] = {}
        for summary in self.summaries.values():
            if summary is not None:
                for channel in summary.channels.values():
                    self._add_topic(channel, summary.schemas.get(channel.schema_id))

    @property
    def complete(self) -> bool:
        """True when every file has its summary (no unfinished file)."""
        return all(s is not None for s in self.summaries.values())

    def _add_topic(self, channel, schema) -> None:
        if channel.topic in self.topics:
            known = self.topics[channel.topic].type_name
            if schema is not None and known and schema.name != known:
                raise ValueError(f'topic {channel.topic} has type {known} in one file and '
                                 f'{schema.name} in another')
            return
        self.topics[channel.topic] = TopicInfo(
            channel.topic, schema.name if schema else '', channel.message_encoding,
            channel.metadata.get('offered_qos_profiles', ''), channel.metadata.get('topic_type_hash', ''),
            schema.encoding if schema else '', schema.data if schema else b'')

    def provenance(self) -> dict[str, str]:
        """Merged af_hemo_ros provenance records of all files (later wins)."""
        merged: dict[str, str] = {}
        for path in self.files:
            with open(path, 'rb') as f:
                try:
                    for record in make_reader(f).iter_metadata():
                        if record.name == 'af_hemo_ros':
                            merged.update(record.metadata)
                except Exception:
                    pass        # unfinished file: its records are read by the scan below
        if not self.complete:
            self._scan_unfinished(None, None)
            merged.update(self._unfinished_provenance)
        return merged

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None
                 ) -> Iterator[RecordedMessage]:
        wanted = set(topics) if topics is not None else None
        streams = [self._file_messages(f, wanted, start_ns) for f in self.files]
        yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _file_messages(self, path, wanted, start_ns) -> Iterator[RecordedMessage]:
        summary = self.summaries[path]
        if summary is None:
            yield from self._unfinished_messages(path, wanted, start_ns)
            return
        with open(path, 'rb') as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(
                    topics=list(wanted) if wanted is not None else None, start_time=start_ns,
                    log_time_order=True):
                yield RecordedMessage(channel.topic, schema.name if schema else '', message.log_time,
                                      message.publish_time, message.data, path, schema, channel)

    def _scan_unfinished(self, wanted, start_ns):
        """Read the unfinished files once: messages sorted per file, their provenance."""
        if getattr(self, '_unfinished', None) is not None:
            return
        self._unfinished: dict[str, list[RecordedMessage]] = {}
        self._unfinished_provenance: dict[str, str] = {}
        for path, summary in self.summaries.items():
            if summary is not None:
                continue
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', RecoveryWarning)
                reader = RecordingReader(path)
                found = sorted(reader.messages(), key=lambda m: m.log_time_ns)
            self.warnings += [w for w in reader.warnings if w not in self.warnings]
            self._unfinished_provenance.update(reader.provenance())
            for m in found:
                self._add_topic(m.channel, m.schema)
            self._unfinished[path] = found

    def _unfinished_messages(self, path, wanted, start_ns) -> Iterator[RecordedMessage]:
        self._scan_unfinished(wanted, start_ns)
        for m in self._unfinished[path]:
            if (wanted is None or m.topic in wanted) and (start_ns is None or m.log_time_ns >= start_ns):
                yield m

    def scan_all(self) -> None:
        """Open every file far enough that ``topics`` and ``warnings`` are complete."""
        if not self.complete:
            self._scan_unfinished(None, None)
