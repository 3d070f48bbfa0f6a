"""A small Foxglove WebSocket protocol client for tests and benchmarks (subprotocol foxglove.sdk.v1).

It decodes and encodes CDR with the schemas the server advertises (mcap_ros2's dynamic
ros2msg codec), never with the ROS message classes, so what it checks is what a third-party
client (the Foxglove app, the monitor page) gets.

    async with FoxgloveClient(url) as client:
        await client.wait_for_topics(['/virtual_patient/state'])
        sub = await client.subscribe('/virtual_patient/state')
        msg = await client.next_message(sub)            # ReceivedMessage(.data, .log_time_ns, ...)
"""
from __future__ import annotations

import asyncio
import json
import struct
import time
from dataclasses import dataclass

import websockets
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

SUBPROTOCOLS = ['foxglove.sdk.v1']
OP_MESSAGE_DATA, OP_TIME, OP_SERVICE_RESPONSE = 1, 2, 3
CLIENT_OP_MESSAGE_DATA, CLIENT_OP_SERVICE_REQUEST = 1, 2


@dataclass
class ReceivedMessage:
    subscription_id: int
    log_time_ns: int
    received_ns: int        # wall time when the client read it
    payload: bytes
    data: object            # decoded with the advertised schema


class FoxgloveClient:
    def __init__(self, url: str, open_timeout_s: float = 10.0):
        self.url = url
        self.open_timeout_s = open_timeout_s
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}          # id -> advertised channel
        self.services: dict[str, dict] = {}          # name -> advertised service
        self.statuses: list[dict] = []
        self.parameter_values: list[dict] = []       # every parameterValues message
        self.server_times_ns: list[int] = []
        self.messages: dict[int, list[ReceivedMessage]] = {}
        self._decoders: dict[int, object] = {}
        self._subscription_channel: dict[int, int] = {}
        self._subscription_topic: dict[int, str] = {}
        self.resubscribed = 0
        self._next_id = 1
        self._service_results: dict[int, asyncio.Future] = {}
        self._changed = asyncio.Event()
        self._reader: asyncio.Task | None = None
        self.closed_by_server: BaseException | None = None
        self.ws = None

    async def __aenter__(self) -> 'FoxgloveClient':
        self.ws = await websockets.connect(self.url, subprotocols=SUBPROTOCOLS, max_size=None,
                                           open_timeout=self.open_timeout_s)
        self._reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc) -> None:
        self._reader.cancel()
        try:
            await self._reader
        except (asyncio.CancelledError, Exception):
            pass
        await self.ws.close()

    # ---- receiving --------------------------------------------------------------------------
    async def _read(self) -> None:
        try:
            async for frame in self.ws:
                if isinstance(frame, str):
                    self._on_json(json.loads(frame))
                else:
                    self._on_binary(frame)
                self._changed.set()
        except websockets.ConnectionClosed as exc:
            self.closed_by_server = exc
            self._changed.set()

    def _on_json(self, msg: dict) -> None:
        op = msg.get('op')
        if op == 'serverInfo':
            self.server_info = msg
        elif op == 'advertise':
            for ch in msg['channels']:
                self.channels[ch['id']] = ch
                # like the Foxglove app: a topic that comes back under a new channel id is
                # subscribed again (counted, so tests can tell)
                for sub_id, topic in self._subscription_topic.items():
                    if topic == ch['topic'] and self._subscription_channel[sub_id] != ch['id']:
                        self._subscription_channel[sub_id] = ch['id']
                        self.resubscribed += 1
                        asyncio.get_running_loop().create_task(self.send(
                            {'op': 'subscribe', 'subscriptions': [{'id': sub_id, 'channelId': ch['id']}]}))
        elif op == 'unadvertise':
            for cid in msg['channelIds']:
                self.channels.pop(cid, None)
        elif op == 'advertiseServices':
            for svc in msg['services']:
                self.services[svc['name']] = svc
        elif op == 'unadvertiseServices':
            for name in [n for n, s in self.services.items() if s['id'] in msg['serviceIds']]:
                del self.services[name]
        elif op == 'status':
            self.statuses.append(msg)
        elif op == 'parameterValues':
            self.parameter_values.append(msg)
        elif op == 'serviceCallFailure':
            future = self._service_results.pop(msg['callId'], None)
            if future is not None and not future.done():
                future.set_exception(RuntimeError(msg['message']))

    def _on_binary(self, frame: bytes) -> None:
        op = frame[0]
        if op == OP_MESSAGE_DATA:
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            payload = frame[13:]
            decoder = self._decoders.get(sub_id)
            data = decoder(payload) if decoder is not None else None
            self.messages.setdefault(sub_id, []).append(
                ReceivedMessage(sub_id, log_time, time.time_ns(), payload, data))
        elif op == OP_TIME:
            self.server_times_ns.append(struct.unpack_from('<Q', frame, 1)[0])
        elif op == OP_SERVICE_RESPONSE:
            _service_id, call_id, enc_len = struct.unpack_from('<III', frame, 1)
            payload = frame[13 + enc_len:]
            future = self._service_results.pop(call_id, None)
            if future is not None and not future.done():
                future.set_result(payload)

    async def wait_until(self, predicate, timeout_s: float = 20.0, what: str = 'condition'):
        """Wait (event-driven: re-checked on every frame) until ``predicate()`` is truthy."""
        deadline = time.monotonic() + timeout_s
        while True:
            result = predicate()
            if result:
                return result
            if self.closed_by_server is not None:
                raise ConnectionError(f'server closed the connection while waiting for {what}: '
                                      f'{self.closed_by_server}')
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f'timed out after {timeout_s:g} s waiting for {what}')
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), remaining)
            except asyncio.TimeoutError:
                pass

    # ---- channels and subscriptions ---------------------------------------------------------
    def channel(self, topic: str) -> dict | None:
        return next((c for c in self.channels.values() if c['topic'] == topic), None)

    async def wait_for_topics(self, topics, timeout_s: float = 30.0) -> None:
        await self.wait_until(lambda: all(self.channel(t) for t in topics), timeout_s,
                              f'topics {topics}')

    async def subscribe(self, topic: str, decode: bool = True, send: bool = True) -> int:
        """Subscribe to ``topic``'s channel; ``send=False`` only records the subscription here,
        which leaves the client as a subscribe the server dropped would (lost-subscription tests)."""
        ch = self.channel(topic)
        if ch is None:
            raise KeyError(f'{topic} is not advertised')
        sub_id = self._new_id()
        if decode:
            self._decoders[sub_id] = generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]
        self._subscription_channel[sub_id] = ch['id']
        self._subscription_topic[sub_id] = topic
        self.messages[sub_id] = []
        if send:
            await self.send({'op': 'subscribe', 'subscriptions': [{'id': sub_id, 'channelId': ch['id']}]})
        return sub_id

    async def unsubscribe(self, sub_id: int) -> None:
        await self.send({'op': 'unsubscribe', 'subscriptionIds': [sub_id]})

    async def next_matching(self, sub_id: int, predicate, timeout_s: float = 20.0,
                            start: int = 0) -> ReceivedMessage:
        def find():
            return next((m for m in self.messages[sub_id][start:] if predicate(m.data)), None)
        return await self.wait_until(find, timeout_s, f'a matching message on subscription {sub_id}')

    # ---- requests ---------------------------------------------------------------------------
    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id

    async def send(self, msg: dict) -> None:
        await self.ws.send(json.dumps(msg))

    async def set_parameters(self, values: dict, timeout_s: float = 15.0) -> dict:
        """setParameters with a request id; returns {name: value} of the server's answer."""
        request_id = f'set-{self._new_id()}'
        await self.send({'op': 'setParameters', 'id': request_id,
                         'parameters': [{'name': k, 'value': v} for k, v in values.items()]})
        answer = await self.wait_until(
            lambda: next((m for m in self.parameter_values if m.get('id') == request_id), None),
            timeout_s, f'the answer to {request_id}')
        return {p['name']: p.get('value') for p in answer['parameters']}

    async def get_parameters(self, names: list[str], timeout_s: float = 15.0) -> dict:
        request_id = f'get-{self._new_id()}'
        await self.send({'op': 'getParameters', 'id': request_id, 'parameterNames': names})
        answer = await self.wait_until(
            lambda: next((m for m in self.parameter_values if m.get('id') == request_id), None),
            timeout_s, f'the answer to {request_id}')
        return {p['name']: p.get('value') for p in answer['parameters']}

    async def call_service(self, name: str, request: dict, timeout_s: float = 15.0):
        """Call an advertised service; request/response CDR coded with the advertised schemas."""
        svc = self.services[name]
        req_schema, resp_schema = svc['request'], svc['response']
        payload = serialize_dynamic(req_schema['schemaName'], req_schema['schema'])[
            req_schema['schemaName']](request)
        call_id = self._new_id()
        future = asyncio.get_running_loop().create_future()
        self._service_results[call_id] = future
        encoding = b'cdr'
        await self.ws.send(struct.pack('<BIII', CLIENT_OP_SERVICE_REQUEST, svc['id'], call_id,
                                       len(encoding)) + encoding + payload)
        raw = await asyncio.wait_for(future, timeout_s)
        return generate_dynamic(resp_schema['schemaName'], resp_schema['schema'])[
            resp_schema['schemaName']](raw)

    async def advertise(self, topic: str, schema_name: str, schema: str) -> int:
        channel_id = self._new_id()
        await self.send({'op': 'advertise', 'channels': [{
            'id': channel_id, 'topic': topic, 'encoding': 'cdr', 'schemaName': schema_name,
            'schemaEncoding': 'ros2msg', 'schema': schema}]})
        return channel_id

    async def publish(self, channel_id: int, payload: bytes) -> None:
        await self.ws.send(struct.pack('<BI', CLIENT_OP_MESSAGE_DATA, channel_id) + payload)

    def statuses_since(self, n: int) -> list[dict]:
        return self.statuses[n:]


def encode(schema_name: str, schema: str, value: dict) -> bytes:
    return serialize_dynamic(schema_name, schema)[schema_name](value)
