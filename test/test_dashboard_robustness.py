"""The Foxglove server under bad clients: malformed, oversized, stuck and vanishing ones.

None of them may stop the server, and none may slow the patient: its ~/state lateness (receive
wall time - sample stamp, seen by a ROS subscriber here) stays as it was without clients.
"""
from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import statistics
import struct
import threading
from urllib.parse import urlparse

import pytest

from af_hemo_msgs.msg import HemodynamicState
from af_hemo_ros.recording.schema import message_definition
from af_hemo_ros.ros.bridge.server import MAX_CLIENT_MESSAGE_BYTES
from dashboard_helpers import patients_and_bridge
from foxglove_client import FoxgloveClient, encode
from ros_helpers import RosHarness

STATE = '/virtual_patient/state'
SDK_FRAME_LIMIT = 16 * 1024 * 1024        # foxglove-sdk 0.30's WebSocket message size limit


@pytest.fixture(scope='module')
def bridge_url():
    with patients_and_bridge() as (url, _monitor, _procs):
        yield url


async def still_serving(url) -> None:
    async with FoxgloveClient(url) as client:
        await client.wait_for_topics([STATE])
        sub = await client.subscribe(STATE)
        await client.wait_until(lambda: len(client.messages[sub]) >= 10, 20, 'state messages')


def test_malformed_and_oversized_messages_get_an_error_status(bridge_url):
    async def body():
        async with FoxgloveClient(bridge_url) as client:
            await client.wait_for_topics([STATE, '/virtual_patient/heart_rate_command'])
            await client.wait_until(lambda: '/virtual_patient/set_exercise' in client.services, 20,
                                    'the services')

            async def error_after(send, what):
                n = len(client.statuses)
                await send()
                got = await client.wait_until(lambda: client.statuses_since(n), 10, f'a status for {what}')
                assert got[0]['level'] == 2, got
                return got[0]['message']

            assert 'Invalid message' in await error_after(lambda: client.ws.send('garbage{'), 'bad JSON')
            assert 'Invalid message' in await error_after(lambda: client.send({'op': 'nonsense'}), 'bad op')
            assert 'opcode' in await error_after(lambda: client.ws.send(b'\x09\x00\x00'), 'bad opcode')
            assert 'nope/msg/Missing' in await error_after(
                lambda: client.advertise('/x', 'nope/msg/Missing', ''), 'an unknown type')
            schema = message_definition('std_msgs/msg/Float64').data.decode()
            channel = await client.advertise('/virtual_patient/heart_rate_command', 'std_msgs/msg/Float64',
                                             schema)
            assert 'malformed' in await error_after(
                lambda: client.publish(channel, b'\x00\x01\x00\x00\x01'), 'malformed CDR')
            assert 'limit' in await error_after(
                lambda: client.publish(channel, b'\x00\x01\x00\x00' + b'\x00' * MAX_CLIENT_MESSAGE_BYTES),
                'an oversized message')
            # a service request that is not CDR of the request type fails with the reason
            svc = client.services['/virtual_patient/set_exercise']
            with pytest.raises(RuntimeError, match='malformed'):
                await raw_call(client, svc['id'], b'\x00\x01\x00\x00\x01')
            with pytest.raises(RuntimeError, match='limit'):
                await raw_call(client, svc['id'], b'\x00' * (MAX_CLIENT_MESSAGE_BYTES + 1))
            # still a working connection: data flows and a valid call works
            sub = await client.subscribe(STATE)
            await client.wait_until(lambda: len(client.messages[sub]) >= 10, 20, 'state messages')
            ok = await client.call_service('/virtual_patient/set_exercise', {'met': 1.0, 'ramp_s': 0.0})
            assert ok.success
            assert len(encode('std_msgs/msg/Float64', schema, {'data': 1.0})) == 12

        # a frame beyond the SDK's limit closes that connection (no status possible); the
        # server itself carries on
        async with FoxgloveClient(bridge_url) as big:
            await big.wait_until(lambda: big.server_info, 10, 'serverInfo')
            try:
                await big.ws.send(b'\x01' + b'\x00' * SDK_FRAME_LIMIT)
            except Exception:
                pass
            await big.wait_until(lambda: big.closed_by_server is not None, 20, 'the server to close it')
        await still_serving(bridge_url)
    asyncio.run(body())


async def raw_call(client: FoxgloveClient, service_id: int, payload: bytes):
    call_id = client._new_id()
    future = asyncio.get_running_loop().create_future()
    client._service_results[call_id] = future
    await client.ws.send(struct.pack('<BIII', 2, service_id, call_id, 3) + b'cdr' + payload)
    return await asyncio.wait_for(future, 15)


class StuckClient:
    """A raw WebSocket client that subscribes to channels and then never reads a byte."""

    def __init__(self, url: str, channel_ids: list[int]):
        u = urlparse(url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=10)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f'GET / HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n'
                           f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                           'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n')
                          .encode())
        response = b''
        while b'\r\n\r\n' not in response:
            chunk = self.sock.recv(1)            # the headers only; no frame is ever read
            assert chunk, 'server closed during the handshake'
            response += chunk
        assert response.startswith(b'HTTP/1.1 101'), response
        self.send_text(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': i + 1, 'channelId': c} for i, c in enumerate(channel_ids)]}))

    def send_text(self, text: str) -> None:
        data = text.encode()
        mask = os.urandom(4)
        header = bytes([0x81]) + (bytes([0x80 | len(data)]) if len(data) < 126
                                  else bytes([0x80 | 126]) + struct.pack('>H', len(data)))
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def close(self) -> None:
        self.sock.close()


def lateness_ms(log, start: int) -> list[float]:
    out = []
    for msg, received in zip(log.messages[start:], log.received_ns[start:]):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        out.append((received - stamp) / 1e6)
    return out


def test_stuck_and_vanishing_clients_do_not_slow_the_patient(bridge_url):
    n = 300                                     # 3 s of ~/state per window
    with RosHarness('lateness_probe') as ros:
        log = ros.subscribe(HemodynamicState, STATE)
        assert ros.spin_until(lambda: len(log) >= 50, 30)
        start = len(log)
        assert ros.spin_until(lambda: len(log) >= start + n, 30)
        baseline = lateness_ms(log, start)

        async def clients_on():
            watcher = FoxgloveClient(bridge_url)           # closed at the end of the test
            await watcher.__aenter__()
            await watcher.wait_for_topics([STATE, '/virtual_patient/waveforms'])
            ids = sorted(watcher.channels)
            stuck = [StuckClient(bridge_url, ids) for _ in range(2)]
            for _ in range(3):              # clients that vanish mid-stream (no close frame)
                gone = FoxgloveClient(bridge_url)
                await gone.__aenter__()
                await gone.wait_for_topics([STATE])
                for topic in {c['topic'] for c in gone.channels.values()}:
                    await gone.subscribe(topic, decode=False)
                await gone.wait_until(lambda: sum(map(len, gone.messages.values())) > 50, 20, 'data')
                gone.ws.transport.abort()
                gone._reader.cancel()
            sub = await watcher.subscribe(STATE)
            return stuck, watcher, sub

        # the clients live on an event loop of their own thread, so they read (or not) while
        # this thread spins ROS
        loop = asyncio.new_event_loop()
        thread = threading.Thread(target=loop.run_forever, daemon=True)
        thread.start()

        def call(coro):
            return asyncio.run_coroutine_threadsafe(coro, loop).result(60)
        try:
            stuck, watcher, sub = call(clients_on())
            start = len(log)
            assert ros.spin_until(lambda: len(log) >= start + n, 30)
            with_clients = lateness_ms(log, start)
            # the healthy client kept getting everything while the stuck ones stalled
            call(watcher.wait_until(lambda: len(watcher.messages[sub]) >= 200, 20,
                                    'the healthy client\'s data'))
            got = [m.data.sample_index for m in watcher.messages[sub]]
            assert got == list(range(got[0], got[0] + len(got)))
            for s in stuck:
                s.close()
            call(watcher.__aexit__())
        finally:
            loop.call_soon_threadsafe(loop.stop)
            thread.join(10)
            loop.close()
        indices = [m.sample_index for m in log.messages]
        assert indices == list(range(indices[0], indices[0] + len(indices)))   # the patient lost nothing
    base_median, with_median = statistics.median(baseline), statistics.median(with_clients)
    print(f'~/state lateness median: {base_median:.2f} ms without clients, {with_median:.2f} ms with '
          f'2 stuck + 3 vanished + 1 healthy client')
    assert with_median <= max(2.0 * base_median, base_median + 5.0)
    asyncio.run(still_serving(bridge_url))
