"""ROS_DOMAIN_ID values that every DDS implementation accepts on Linux. No rclpy import: set
the variable with these before rclpy is imported (test/conftest.py, benchmarks/).

The RTPS ports of domain d start at 7400 + 250·d. Above d = 101 they fall into Linux's
ephemeral port range (32768–60999), where a port taken by any other socket makes a participant
fail at random; above 232 Fast DDS refuses outright ("Calculated port number is too high").
ROS 2 therefore recommends 0–101 on Linux, the range used here.
"""
from __future__ import annotations

SAFE_DOMAIN_IDS = range(0, 102)          # 0..101 inclusive


def domain_id_for(key: int, first: int = 1) -> int:
    """A domain ID in [first, 101] derived from ``key`` (e.g. a process id): runs with
    different keys are isolated from each other (and from domain 0, the default, if first > 0)."""
    if not SAFE_DOMAIN_IDS.start <= first < SAFE_DOMAIN_IDS.stop:
        raise ValueError(f'first must be in 0..{SAFE_DOMAIN_IDS.stop - 1}, got {first}')
    return first + int(key) % (SAFE_DOMAIN_IDS.stop - first)


def checked_domain_id(text: str, source: str = 'ROS_DOMAIN_ID') -> int:
    """``text`` as a domain ID; ValueError (one line) unless it is an integer in 0..101."""
    try:
        value = int(str(text).strip())
    except ValueError:
        raise ValueError(f'{source} must be an integer in 0..101, got {text!r}') from None
    if value not in SAFE_DOMAIN_IDS:
        raise ValueError(f'{source} must be in 0..101 (ROS 2 on Linux; Fast DDS refuses IDs '
                         f'above 232), got {value}')
    return value
