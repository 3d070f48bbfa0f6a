"""Time constants and the integer-nanosecond clock arithmetic every layer shares.

Simulation and stamp times travel as integer nanoseconds (no float drift); this module is the
one home of the conversion factor and of the ``(sec, nanosec)`` split used by ROS stamps and
rosbag2 metadata. It imports nothing, so any layer (patient, recording, ros) may use it.
"""
from __future__ import annotations

NS_PER_S = 1_000_000_000


def split_ns(ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> (seconds, nanoseconds within the second), as ROS Time holds them."""
    ns = int(ns)
    return ns // NS_PER_S, ns % NS_PER_S


def join_ns(sec: int, nanosec: int) -> int:
    """(seconds, nanoseconds) -> integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)
