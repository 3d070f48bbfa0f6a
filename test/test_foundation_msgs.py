"""The interface package is built into the venv and every message survives CDR serialization."""
import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from af_hemo_msgs import msg as hemo_msg
from af_hemo_msgs import srv as hemo_srv

MESSAGES = [hemo_msg.HemodynamicState, hemo_msg.WaveformChunk, hemo_msg.BeatMetrics,
            hemo_msg.PatientEvent, hemo_msg.PatientInfo]
SERVICES = [hemo_srv.SetExercise, hemo_srv.SetHeartRate, hemo_srv.StartRecording]
BEAT_FIELDS = ('p_laed p_lved v_laed v_lved v_lves p_sas_mean p_sas_syst p_sas_dias p_pas_mean '
               'p_pas_syst p_pas_dias p_pvn_mean sv ef co tti_min sw_min').split()


def _filled(msg_type):
    """A message of msg_type with a distinct non-default value in every field."""
    msg = msg_type()
    for i, (name, kind) in enumerate(msg.get_fields_and_field_types().items()):
        value = None
        if kind == 'double':
            value = 1.5 + i
        elif kind in ('uint32', 'uint64', 'int32', 'int64'):
            value = 7 + i
        elif kind == 'boolean':
            value = True
        elif kind == 'string':
            value = f'{name}-{i}'
        elif kind == 'sequence<double>':
            value = [0.25 * i, -1.0, 3.0]
        elif kind == 'sequence<string>':
            value = [name, 'x']
        elif kind == 'std_msgs/Header':
            value = getattr(msg, name)
            value.frame_id = 'patient'
            value.stamp.sec, value.stamp.nanosec = 1_765_000_000, 123_456_789
        elif kind == 'builtin_interfaces/Time':
            value = getattr(msg, name)
            value.sec, value.nanosec = 42, 7
        else:
            raise AssertionError(f'{msg_type.__name__}.{name}: unhandled field type {kind}')
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize('msg_type', MESSAGES + [getattr(s, part) for s in SERVICES
                                                 for part in ('Request', 'Response')],
                         ids=lambda t: t.__name__)
def test_message_round_trips_through_cdr(msg_type):
    original = _filled(msg_type)
    data = serialize_message(original)
    assert data[:4] == b'\x00\x01\x00\x00'  # CDR little-endian encapsulation, as rosbag2 stores it
    assert deserialize_message(data, msg_type) == original


def test_beat_metrics_carries_the_paper_variables():
    fields = hemo_msg.BeatMetrics.get_fields_and_field_types()
    for name in BEAT_FIELDS + ['beat_index', 'rr_s', 'heart_rate_bpm', 'met',
                               'resting_heart_rate_bpm', 'rhythm', 'header']:
        assert name in fields, name
    assert all(fields[name] == 'double' for name in BEAT_FIELDS)


def test_state_has_pressures_volumes_flows_angles_of_every_compartment():
    fields = hemo_msg.HemodynamicState.get_fields_and_field_types()
    chambers, valves = ('la', 'lv', 'ra', 'rv'), ('mi', 'ao', 'ti', 'po')
    vessels = ('sas', 'sat', 'svn', 'pas', 'pat', 'pvn')
    expected = ([f'p_{c}' for c in chambers + vessels] + [f'v_{c}' for c in chambers]
                + [f'q_{v}' for v in valves] + [f'theta_{v}' for v in valves])
    assert all(fields.get(name) == 'double' for name in expected)
    for name in ('beat_index', 'met', 'heart_rate_bpm', 'rhythm'):
        assert name in fields


def test_waveform_chunk_signals_are_arrays():
    fields = hemo_msg.WaveformChunk.get_fields_and_field_types()
    assert fields['sample_rate_hz'] == 'double' and fields['first_sample_index'] == 'uint64'
    assert fields['p_lv'] == 'sequence<double>' and fields['theta_ao'] == 'sequence<double>'


def test_nan_survives_serialization():
    m = hemo_msg.PatientEvent(value=float('nan'))
    assert math.isnan(deserialize_message(serialize_message(m), hemo_msg.PatientEvent).value)
