"""``~/state`` messages of a sample block, CDR-serialized without building message objects.

Building one ``HemodynamicState`` per sample in Python (28 validated setattr calls, a Header,
a Time) and letting rclpy serialize it was most of the node's own work per tick. Here each
sample becomes its CDR encoding (XCDR1, little endian: what rclpy's ``serialize_message``
produces and Fast DDS sends) with one precompiled ``struct.pack`` call, published with
``Publisher.publish(bytes)`` and recorded with ``BagRecorder.write_serialized``. The bytes
decode to exactly the messages of ``conversion.state_messages`` and have the length
``serialize_message`` gives them (test_node_state_cdr.py); padding bytes are 0 (rclpy leaves
them uninitialised).

Layout of ``af_hemo_msgs/HemodynamicState`` (offsets after the 4-byte encapsulation header;
CDR aligns each primitive to its size, strings are uint32 length incl. NUL + bytes + NUL)::

    0  int32 stamp.sec   4 uint32 stamp.nanosec   8 uint32 len(frame_id)=1   12 '\\0'
    16 uint64 sample_index   24 uint32 beat_index   32..64 five float64 (t_sim_s .. mean HR)
    72 uint32 len(rhythm)+1  76 rhythm bytes + NUL   then the float64 signals, 8-aligned
"""
from __future__ import annotations

import functools
import struct

from af_hemo_ros.patient.stream import SampleBlock
from af_hemo_ros.timebase import NS_PER_S, split_ns
ENCAPSULATION = b'\x00\x01\x00\x00'      # CDR, little endian, no options


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


@functools.lru_cache(maxsize=16)
def state_struct(rhythm: str, n_signals: int) -> struct.Struct:
    """The packing of one serialized message (encapsulation header included)."""
    text = len(rhythm.encode('utf-8')) + 1
    pad = _align(76 + text, 8) - (76 + text)
    # enc, sec, nanosec, len(frame_id), NUL + 3 pad, sample_index, beat_index + 4 pad, 5 doubles,
    # len(rhythm), rhythm + NUL, pad, signals
    return struct.Struct(f'<4siII1s3xQI4x5dI{text}s{pad}x{n_signals}d')


def serialized_states(block: SampleBlock, epoch_ns: int, signals: tuple[str, ...],
                      columns: list[int]) -> tuple[list[bytes], list[int]]:
    """(CDR bytes of each ~/state message of ``block``, their stamps [ns]).

    The same messages as ``conversion.state_messages`` (every ``state_decimation``-th sample
    of the grid): ``signals`` are the message's signal fields in order, ``columns`` their
    columns in ``block.samples``.
    """
    ctx = block.beat
    dec = ctx.state_decimation
    first = block.first_index
    offset = (-first) % dec
    rows = block.samples[offset::dec, columns].tolist()
    pack = state_struct(ctx.rhythm, len(signals)).pack
    text = ctx.rhythm.encode('utf-8') + b'\0'
    met, mean_hr, hr, t_start = (ctx.targets.met, ctx.targets.mean_heart_rate_bpm,
                                 60.0 / ctx.rr_s, ctx.t_start_s)
    data, stamps = [], []
    for j, values in enumerate(rows):
        r = offset + j * dec
        t_ns = block.time_ns(r)
        t_s = t_ns / NS_PER_S
        stamp = epoch_ns + t_ns
        sec, nanosec = split_ns(stamp)
        data.append(pack(ENCAPSULATION, sec, nanosec, 1, b'\0', (first + r) // dec, ctx.beat_index,
                         t_s, max(0.0, t_s - t_start), met, hr, mean_hr, len(text), text, *values))
        stamps.append(stamp)
    return data, stamps
