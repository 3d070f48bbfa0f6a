"""What ``ros2 bag info`` prints, for our bags and any rosbag2 MCAP recording. ROS-free.

Complete files are summarised from their Statistics and Channel records (instant, as
rosbag2 does); an unfinished file (a killed recording) is scanned, and the summary says so.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

from af_hemo_ros.recording.ordered import OrderedRecording
from af_hemo_ros.timebase import NS_PER_S


@dataclass
class TopicCount:
    name: str
    type_name: str
    serialization_format: str
    count: int = 0


@dataclass
class BagSummary:
    path: str
    files: list[str]
    size_bytes: int
    start_ns: int | None = None
    end_ns: int | None = None
    topics: dict[str, TopicCount] = field(default_factory=dict)
    ros_distro: str = ''
    warnings: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self) -> int:
        return (self.end_ns - self.start_ns) if self.start_ns is not None else 0

    def add(self, topic: str, type_name: str, encoding: str, count: int) -> None:
        entry = self.topics.setdefault(topic, TopicCount(topic, type_name, encoding))
        entry.count += count

    def span(self, start_ns: int, end_ns: int) -> None:
        self.start_ns = start_ns if self.start_ns is None else min(self.start_ns, start_ns)
        self.end_ns = end_ns if self.end_ns is None else max(self.end_ns, end_ns)


def _ros_distro(path: str) -> str:
    import yaml
    base = path if os.path.isdir(path) else os.path.dirname(path)
    meta = os.path.join(base, 'metadata.yaml')
    try:
        with open(meta, encoding='utf-8') as f:
            return str(yaml.safe_load(f)['rosbag2_bagfile_information'].get('ros_distro', '') or '')
    except Exception:
        return ''


def summarize_bag(path: str) -> BagSummary:
    """Summary of a bag directory, metadata.yaml or .mcap file (ValueError if not a recording)."""
    recording = OrderedRecording(path)
    out = BagSummary(str(path), recording.files, sum(os.path.getsize(f) for f in recording.files),
                     ros_distro=_ros_distro(str(path)))
    for file, summary in recording.summaries.items():
        if summary is None:
            continue
        stats = summary.statistics
        per_channel = stats.channel_message_counts
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            out.add(channel.topic, schema.name if schema else '', channel.message_encoding,
                    per_channel.get(channel_id, 0))
        if stats.message_count:
            out.span(stats.message_start_time, stats.message_end_time)
    if not recording.complete:
        unfinished = [f for f, s in recording.summaries.items() if s is None]
        for m in recording.messages():
            if m.file in unfinished:
                out.add(m.topic, m.type_name, m.channel.message_encoding, 1)
                out.span(m.log_time_ns, m.log_time_ns)
    out.warnings = list(recording.warnings)
    return out


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'


def _time(ns: int) -> str:
    sec, rest = divmod(ns, NS_PER_S)
    ms = f'{rest // 1_000_000:03d}'
    return time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec)) + f'.{ms} ({sec}.{ms})'


def format_summary(s: BagSummary) -> str:
    """The text of ``ros2 bag info`` (Jazzy layout), plus warning lines for damaged files."""
    label = 'Files:             '
    files = [os.path.basename(f) for f in s.files]
    lines = [label + files[0]] + [' ' * len(label) + f for f in files[1:]]
    lines += [f'Bag size:          {_size(s.size_bytes)}',
              'Storage id:        mcap']
    if s.ros_distro:
        lines.append(f'ROS Distro:        {s.ros_distro}')
    lines.append(f'Duration:          {s.duration_ns / NS_PER_S:.3f}s')
    if s.start_ns is not None:
        lines += [f'Start:             {_time(s.start_ns)}', f'End:               {_time(s.end_ns)}']
    lines.append(f'Messages:          {s.message_count}')
    width = max((len(t.name) for t in s.topics.values()), default=0)
    type_width = max((len(t.type_name) for t in s.topics.values()), default=0)
    prefix = 'Topic information: '
    for i, t in enumerate(s.topics.values()):
        lines.append(f'{prefix if i == 0 else " " * len(prefix)}Topic: {t.name:<{width}} | '
                     f'Type: {t.type_name:<{type_width}} | Count: {t.count} | '
                     f'Serialization Format: {t.serialization_format}')
    if not s.topics:
        lines.append(prefix)
    lines += ['Service:           0', 'Service information: ']
    lines += [f'warning: {w}' for w in s.warnings]
    return '\n'.join(lines)
