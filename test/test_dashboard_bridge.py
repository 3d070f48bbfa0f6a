"""The Foxglove WebSocket server, tested as a client sees it (foxglove.sdk.v1 over a socket).

Two patients run as subprocesses (/virtual_patient, which owns /clock, and /bed1/virtual_patient)
plus `af-hemo bridge`; the client decodes CDR with the schemas the server advertises.
"""
from __future__ import annotations

import asyncio
import time

import pytest

from af_hemo_ros.recording.schema import message_definition, service_definitions
from dashboard_helpers import patients_and_bridge
from foxglove_client import FoxgloveClient, encode

PATIENT = '/virtual_patient'
BED1 = '/bed1/virtual_patient'
TOPICS = ('state', 'beat', 'events', 'info', 'waveforms', 'heart_rate_command')
SERVICES = ('set_exercise', 'set_heart_rate', 'reset', 'start_recording', 'stop_recording')


@pytest.fixture(scope='module')
def bridge_url():
    with patients_and_bridge(patients=(('', True), ('/bed1', False))) as (url, _monitor, _procs):
        yield url


def run(coro):
    return asyncio.run(coro)


async def connected(url) -> FoxgloveClient:
    client = FoxgloveClient(url)
    await client.__aenter__()
    await client.wait_for_topics([f'{p}/{t}' for p in (PATIENT, BED1) for t in TOPICS] + ['/clock'])
    await client.wait_until(lambda: all(f'{p}/{s}' in client.services for p in (PATIENT, BED1)
                                        for s in SERVICES), 30, 'the patients\' services')
    return client


def test_serves_every_topic_of_every_patient_with_the_mcap_schema(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            info = client.server_info
            assert info['supportedEncodings'] == ['cdr']
            assert {'time', 'parameters', 'parametersSubscribe', 'services', 'clientPublish'} <= set(
                info['capabilities'])
            for prefix in (PATIENT, BED1):
                for topic in TOPICS:
                    ch = client.channel(f'{prefix}/{topic}')
                    assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg'
                    # the very text the MCAP recordings carry for that type
                    assert ch['schema'] == message_definition(ch['schemaName']).data.decode()
            svc = client.services[f'{BED1}/set_exercise']
            request, response = service_definitions('af_hemo_msgs/srv/SetExercise')
            assert svc['type'] == 'af_hemo_msgs/srv/SetExercise'
            assert svc['request']['schema'] == request.data.decode()
            assert svc['response']['schema'] == response.data.decode()
        finally:
            await client.__aexit__()
    run(body())


def test_state_stream_is_decoded_at_full_rate_with_clock_as_server_time(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            state = await client.subscribe(f'{PATIENT}/state')
            beat = await client.subscribe(f'{PATIENT}/beat')
            await client.wait_until(lambda: len(client.messages[state]) >= 1, 20, 'a first state message')
            first = len(client.messages[state])
            # Count over a measured wall interval of at least 3 s (event-driven waiting).
            t0 = client.messages[state][first - 1].received_ns
            await client.wait_until(lambda: client.messages[state][-1].received_ns - t0 >= 3e9, 20,
                                    '3 s of state messages')
            window = client.messages[state][first - 1:]
            rate = (len(window) - 1) / ((window[-1].received_ns - window[0].received_ns) / 1e9)
            print(f'state messages received: {rate:.1f} /s over '
                  f'{(window[-1].received_ns - window[0].received_ns) / 1e9:.2f} s')
            assert rate >= 95
            indices = [m.data.sample_index for m in window]
            assert indices == list(range(indices[0], indices[0] + len(indices)))     # none lost
            m = window[-1]
            stamp = m.data.header.stamp.sec * 1_000_000_000 + m.data.header.stamp.nanosec
            assert m.log_time_ns == stamp                   # log time = the sample's own stamp
            assert 0.0 < m.data.p_sas < 250.0 and 0.0 <= m.data.v_lv < 300.0
            assert m.data.rhythm == 'af'
            await client.wait_until(lambda: client.messages[beat], 20, 'a beat')
            assert 30 < client.messages[beat][0].data.heart_rate_bpm < 200
            # /clock is the server time, in the same time base as the stamps
            assert client.server_times_ns
            assert abs(client.server_times_ns[-1] - stamp) < 2e9
        finally:
            await client.__aexit__()
    run(body())


def test_met_set_through_the_server_reaches_the_beats(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            beat = await client.subscribe(f'{BED1}/beat')
            answer = await client.set_parameters({f'{BED1}.met': 4})   # an integer, as Foxglove sends it
            assert answer == {f'{BED1}.met': 4.0}
            start = len(client.messages[beat])
            msg = await client.next_matching(beat, lambda b: b.met == 4.0, 20, start)
            assert msg.data.mean_heart_rate_bpm == pytest.approx(90.0)    # 70 + 20 bpm at 4 MET
            values = await client.get_parameters([f'{BED1}.met', f'{PATIENT}.met'])
            assert values == {f'{BED1}.met': 4.0, f'{PATIENT}.met': 1.0}   # only bed 1 changed
            await client.set_parameters({f'{BED1}.met': 1.0})
        finally:
            await client.__aexit__()
    run(body())


def test_refused_met_is_an_error_status_and_changes_nothing(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            n = len(client.statuses)
            answer = await client.set_parameters({f'{PATIENT}.met': -3})
            assert answer == {f'{PATIENT}.met': 1.0}
            status = await client.wait_until(lambda: client.statuses_since(n), 10, 'a status')
            assert status[0]['level'] == 2                  # error
            assert 'met' in status[0]['message'] and 'refused' in status[0]['message']
            assert '8' in status[0]['message']              # the node's reason carries the range
            assert await client.get_parameters([f'{PATIENT}.met']) == {f'{PATIENT}.met': 1.0}
        finally:
            await client.__aexit__()
    run(body())


def test_all_parameters_are_listed_with_foxglove_bridge_names(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            values = await client.get_parameters([])
            for prefix in (PATIENT, BED1):
                assert values[f'{prefix}.resting_heart_rate_bpm'] == 70.0
                assert values[f'{prefix}.rhythm'] == 'af'
            assert values[f'{BED1}.publish_clock'] is False
        finally:
            await client.__aexit__()
    run(body())


def test_services_are_called_through_the_server(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            ok = await client.call_service(f'{BED1}/set_heart_rate',
                                           {'heart_rate_bpm': 80.0, 'ramp_s': 0.0, 'hold': False})
            assert ok.success and '80' in ok.message
            refused = await client.call_service(f'{BED1}/set_heart_rate',
                                                {'heart_rate_bpm': 500.0, 'ramp_s': 0.0, 'hold': False})
            assert not refused.success and '190' in refused.message
            reset = await client.call_service(f'{BED1}/reset', {})
            assert reset.success
        finally:
            await client.__aexit__()
    run(body())


def test_a_client_publishes_heart_rate_commands(bridge_url):
    async def body():
        client = await connected(bridge_url)
        try:
            events = await client.subscribe(f'{BED1}/events')
            schema = message_definition('std_msgs/msg/Float64').data.decode()
            channel = await client.advertise(f'{BED1}/heart_rate_command', 'std_msgs/msg/Float64', schema)
            payload = encode('std_msgs/msg/Float64', schema, {'data': 110.0})

            def commanded():
                return next((m for m in client.messages[events]
                             if m.data.kind == 'heart_rate_command' and m.data.value == 110.0), None)
            # publish once per beat-ish until the node reports the command (it may take a
            # discovery round before the bridge's publisher matches the node's subscription)
            deadline = time.monotonic() + 20
            while not commanded() and time.monotonic() < deadline:
                await client.publish(channel, payload)
                try:
                    await client.wait_until(commanded, 0.5, 'the command event')
                except TimeoutError:
                    pass
            assert commanded()
        finally:
            await client.__aexit__()
    run(body())
