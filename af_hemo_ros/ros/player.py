"""Replay a recording on ROS 2, like ``ros2 bag play``: ``af-hemo play``.

Messages go out in log-time order with their recorded bytes (raw publish, no decoding), paced
so that bag time advances ``rate`` times faster than wall time, on publishers with the QoS
the recording offered (reliability, durability, depth: the latched ``~/info`` stays latched).
``/clock`` carries the bag's time, published ``clock_hz`` times per wall second (default 100),
so ``use_sim_time`` consumers (controllers, dashboards) follow the replay.
A ``/clock`` topic inside the bag is not replayed (the player owns the clock).
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field

from rosgraph_msgs.msg import Clock as ClockMsg

from af_hemo_ros.recording.ordered import OrderedRecording
from af_hemo_ros.ros.conversion import time_msg
from af_hemo_ros.ros.qos import CLOCK_QOS, recorded_qos
from af_hemo_ros.timebase import NS_PER_S

CLOCK_TOPIC = '/clock'
DEFAULT_CLOCK_HZ = 100.0
MAX_SLEEP_S = 0.05      # pacing sleeps are cut short this often to check for Ctrl-C


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (ValueError if it is not installed)."""
    try:
        package, _, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f'message type {type_name!r} is not installed') from None


@dataclass
class PlayStats:
    published: dict = field(default_factory=dict)   # topic -> messages
    clock_messages: int = 0
    loops: int = 0
    bag_start_ns: int = 0
    bag_end_ns: int = 0


class BagPlayer:
    """Publishers for a recording on ``node``; :meth:`play` replays it (blocking)."""

    def __init__(self, node, paths, *, rate: float = 1.0, start_offset_s: float = 0.0,
                 loop: bool = False, topics: list[str] | None = None, clock_hz: float = DEFAULT_CLOCK_HZ):
        if not rate > 0 or rate != rate or rate == float('inf'):
            raise ValueError(f'--rate must be a positive number, got {rate:g}')
        if not start_offset_s >= 0:
            raise ValueError(f'--start must be >= 0 s, got {start_offset_s:g}')
        if not clock_hz >= 0:
            raise ValueError(f'--clock-hz must be >= 0, got {clock_hz:g}')
        self.node = node
        self.rate = float(rate)
        self.loop = loop
        self.clock_period_s = 1.0 / clock_hz if clock_hz > 0 else None
        self.recording = OrderedRecording(paths)
        self.recording.scan_all()
        available = {t for t in self.recording.topics if t != CLOCK_TOPIC}
        if topics:
            unknown = sorted(set(topics) - available)
            if unknown:
                raise ValueError(f'not in the recording: {", ".join(unknown)} '
                                 f'(it has {", ".join(sorted(available))})')
            available = set(topics)
        if not available:
            raise ValueError('the recording holds no topic to play')
        self.topics = sorted(available)
        self.publishers = {}
        for name in self.topics:
            info = self.recording.topics[name]
            self.publishers[name] = node.create_publisher(
                message_class(info.type_name), name, recorded_qos(info.offered_qos_profiles))
        self.clock_publisher = node.create_publisher(ClockMsg, CLOCK_TOPIC, CLOCK_QOS)
        self._span = self._time_span()
        self.start_ns = self._span[0] + int(round(start_offset_s * NS_PER_S))
        if self.start_ns > self._span[1]:
            raise ValueError(f'--start {start_offset_s:g} s is past the end of the recording '
                             f'({(self._span[1] - self._span[0]) / NS_PER_S:.3f} s long)')

    def _time_span(self) -> tuple[int, int]:
        starts, ends = [], []
        for summary in self.recording.summaries.values():
            if summary is not None and summary.statistics.message_count:
                starts.append(summary.statistics.message_start_time)
                ends.append(summary.statistics.message_end_time)
        if not self.recording.complete:
            times = [m.log_time_ns for m in self.recording.messages()
                     if self.recording.summaries[m.file] is None]
            if times:
                starts.append(min(times))
                ends.append(max(times))
        if not starts:
            raise ValueError('the recording holds no messages')
        return min(starts), max(ends)

    @property
    def length_s(self) -> float:
        """Bag seconds from the start point to the last message."""
        return (self._span[1] - self.start_ns) / NS_PER_S

    def subscribers_matched(self) -> bool:
        """True once every played topic and /clock has at least one subscriber."""
        pubs = list(self.publishers.values()) + [self.clock_publisher]
        return all(p.get_subscription_count() > 0 for p in pubs)

    def _publish_clock(self, bag_ns: int, stats: PlayStats) -> None:
        self.clock_publisher.publish(ClockMsg(clock=time_msg(bag_ns)))
        stats.clock_messages += 1

    def play(self, stop=lambda: False, on_loop=None) -> PlayStats:
        """Replay until the end (or for ever with ``loop``) or until ``stop()``."""
        stats = PlayStats(published={t: 0 for t in self.topics}, bag_start_ns=self.start_ns,
                          bag_end_ns=self._span[1])
        while not stop():
            wall0 = time.monotonic()
            self._publish_clock(self.start_ns, stats)
            next_clock = wall0 + (self.clock_period_s or 0.0)
            bag_at = lambda wall: self.start_ns + int((wall - wall0) * self.rate * NS_PER_S)  # noqa: E731
            for m in self.recording.messages(topics=self.topics, start_ns=self.start_ns):
                due = wall0 + (m.log_time_ns - self.start_ns) / NS_PER_S / self.rate
                while True:
                    if stop():
                        return stats
                    now = time.monotonic()
                    if self.clock_period_s is not None and now >= next_clock:
                        self._publish_clock(min(bag_at(now), m.log_time_ns), stats)
                        next_clock = max(next_clock + self.clock_period_s, now)
                    if now >= due:
                        break
                    wake = min(due, next_clock) if self.clock_period_s is not None else due
                    time.sleep(min(MAX_SLEEP_S, max(0.0, wake - now)))
                self.publishers[m.topic].publish(m.data)
                stats.published[m.topic] += 1
            stats.loops += 1
            if not self.loop:
                break
            if on_loop is not None:
                on_loop(stats)
        return stats

    def wait_for_delivery(self, timeout_s: float = 5.0) -> bool:
        """Wait until reliable subscribers acknowledged everything published (before exiting)."""
        from rclpy.duration import Duration
        ok = True
        for publisher in list(self.publishers.values()) + [self.clock_publisher]:
            ok = publisher.wait_for_all_acked(Duration(seconds=timeout_s)) and ok
        return ok
