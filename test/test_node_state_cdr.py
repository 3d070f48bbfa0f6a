"""The batch CDR encoding of ~/state decodes to exactly the messages conversion.state_messages
builds, with rclpy's serialized length (the padding bytes rclpy leaves uninitialised, ours are 0)."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from af_hemo_msgs.msg import HemodynamicState
from af_hemo_ros.model import SIGNAL_NAMES
from af_hemo_ros.patient.setpoints import BeatTargets
from af_hemo_ros.patient.stream import BeatContext, SampleBlock
from af_hemo_ros.ros import conversion
from af_hemo_ros.ros.state_cdr import serialized_states

EPOCH = 1_765_000_123_456_789_012


def block(rhythm, decimation, first_index, n=57, offset_ns=0, local_first=None, beat_index=7):
    rng = np.random.default_rng(first_index)
    ctx = BeatContext(beat_index, 3_210_000_000, 4_000_000_000, 0.79,
                      BeatTargets(4.0, 70.0, 90.0, 'exercise'), rhythm, 100.0 * decimation, decimation)
    samples = rng.normal(50, 30, (n, len(SIGNAL_NAMES)))
    return SampleBlock(ctx, first_index, samples, offset_ns,
                       first_index if local_first is None else local_first)


@pytest.mark.parametrize('rhythm', ['af', 'sinus', 'paced', 'x', 'ab', 'abc', 'abcde'])
@pytest.mark.parametrize('decimation, first_index', [(1, 0), (5, 1603), (5, 1600), (3, 7), (10, 123_456_789)])
def test_batch_bytes_decode_to_the_same_messages(rhythm, decimation, first_index):
    b = block(rhythm, decimation, first_index, offset_ns=1_234_567 if decimation == 3 else 0,
              local_first=first_index - 5 if decimation == 3 else None)
    messages = conversion.state_messages(b, EPOCH)
    data, stamps = serialized_states(b, EPOCH, conversion.STATE_SIGNALS, conversion._STATE_COLUMNS)
    assert len(data) == len(messages) > 0
    for raw, msg, stamp in zip(data, messages, stamps):
        assert len(raw) == len(serialize_message(msg))
        assert deserialize_message(raw, HemodynamicState) == msg
        assert stamp == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    back = deserialize_message(data[-1], HemodynamicState)
    assert back.rhythm == rhythm and back.p_lv == messages[-1].p_lv


def test_an_empty_selection_gives_no_messages():
    b = block('af', 5, 1601, n=2)                     # rows 1601, 1602: no multiple of 5
    assert serialized_states(b, EPOCH, conversion.STATE_SIGNALS, conversion._STATE_COLUMNS)[0] == []


def test_clock_bytes_decode_to_the_clock_message():
    from rosgraph_msgs.msg import Clock
    stamp = EPOCH + 987_654_321
    back = deserialize_message(conversion.clock_bytes(stamp), Clock)
    assert back == Clock(clock=conversion.time_msg(stamp))
    assert len(conversion.clock_bytes(stamp)) == len(serialize_message(back))
