"""QoS profiles as rosbag2 stores them (metadata version 9: string enum values).

rosbag2 (``rosbag2_storage/qos.cpp``, ``yaml.hpp``) keeps, per topic, the list of QoS profiles
the publishers offered. In the MCAP channel metadata ``offered_qos_profiles`` it is a string
(``YAML::Dump`` of the sequence); inside ``metadata.yaml`` / ``serialized_metadata`` (v9) it is
the sequence itself. Both are produced here from the same ordered mapping so they cannot
disagree. Durations are written as given (``{sec: 0, nsec: 0}`` = rmw default; publisher info
from DDS reports "infinite" as ``{sec: 9223372036, nsec: 854775807}``).
"""
from __future__ import annotations

from af_hemo_ros.recording.yaml_emit import emit_block
from af_hemo_ros.timebase import split_ns

# v8 integer codes (rmw enum values), for reading older bags.
_V8_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_V8_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
_V8_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
_V8_LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
                  4: 'unknown', 5: 'best_available'}


def _duration(nanoseconds: int) -> dict:
    sec, nsec = split_ns(nanoseconds)
    return {'sec': sec, 'nsec': nsec}


def qos_to_dict(qos) -> dict:
    """One rosbag2 v9 QoS map (keys in rosbag2's order) from an ``rclpy.qos.QoSProfile``."""
    return {
        'history': qos.history.short_key,
        'depth': int(qos.depth),
        'reliability': qos.reliability.short_key,
        'durability': qos.durability.short_key,
        'deadline': _duration(qos.deadline.nanoseconds),
        'lifespan': _duration(qos.lifespan.nanoseconds),
        'liveliness': qos.liveliness.short_key,
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def offered_qos_profiles_string(profiles: list[dict]) -> str:
    """The channel-metadata string: the YAML sequence, no trailing newline (like YAML::Dump)."""
    return emit_block(profiles, indent=0).rstrip('\n')


def normalize_qos_dict(profile: dict) -> dict:
    """A QoS map read from any bag version with string enum values (v8 ints converted)."""
    out = dict(profile)
    for key, table in (('history', _V8_HISTORY), ('reliability', _V8_RELIABILITY),
                       ('durability', _V8_DURABILITY), ('liveliness', _V8_LIVELINESS)):
        if isinstance(out.get(key), int):
            out[key] = table.get(out[key], 'unknown')
    return out
