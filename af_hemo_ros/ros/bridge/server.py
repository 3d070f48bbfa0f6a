"""The Foxglove WebSocket server: every topic, service and parameter of the domain, live.

One rclpy node (``af_hemo_bridge``) looks at the ROS graph once per ``discovery_period_s`` and
keeps the Foxglove server in step with it:

* every topic whose type is installed becomes a ``cdr`` channel with its ``ros2msg`` schema;
  a raw subscription hands the CDR bytes to the channel as they are (no re-serialising). The
  log time of a message is its own stamp when it starts with a Header or a Time (all the
  patient's topics and ``/clock``), else the latest ``/clock`` time, else the wall time;
* ``/clock`` is also broadcast as the server time;
* services (except the parameter services) are advertised and forwarded to ROS;
* parameters of every node are offered with foxglove_bridge's names (``/virtual_patient.met``):
  get, set (a refused value is reported to clients as an error status with the node's reason,
  and the unchanged value is sent back) and subscribe (``/parameter_events``);
* clients may publish (``~/heart_rate_command`` from a controller in the browser): their CDR
  is checked by deserialising it before it is published;
* a client subscription that foxglove-sdk refused in its advertise race (``lost_subscriptions``)
  is repaired at the next discovery round by re-advertising that channel under a new id.

The foxglove-sdk calls the listener and the service handlers on its own threads; they only
wait on rclpy futures, which the executor thread completes. Entities that take part in the
executor's wait set (subscriptions, clients) are created and destroyed on the executor thread.
"""
from __future__ import annotations

import functools
import logging
import struct
import threading
import time
from dataclasses import dataclass

import foxglove
from foxglove.websocket import Capability, ServerListener
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from af_hemo_ros.ros.bridge import graph, parameters, ros_types
from af_hemo_ros.ros.bridge.lost_subscriptions import LostSubscriptionWatch

BRIDGE_NODE_NAME = 'af_hemo_bridge'
SERVER_NAME = 'af_hemo_ros'
DISCOVERY_PERIOD_S = 1.0
# A topic or service missing from the graph for this many rounds in a row is dropped: under
# load DDS discovery can briefly under-report, and re-creating a channel would orphan the
# clients' subscriptions to it (a new channel has a new id).
MISSING_ROUNDS_TO_DROP = 3
CALL_TIMEOUT_S = 5.0                   # a ROS service / parameter call from a client
# Client messages (published data, service requests) larger than this are refused with a
# status: nothing the patient accepts is near it (a SetHeartRate request is 25 bytes).
MAX_CLIENT_MESSAGE_BYTES = 64 * 1024
CLIENT_PUBLISH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
NS_PER_S = 1_000_000_000
POLL_S = 0.002                         # how often a waiting client thread looks at its future

log = logging.getLogger(__name__)


@dataclass
class _Topic:
    name: str
    type_name: str
    schema: foxglove.Schema
    channel: foxglove.Channel          # replaced when re-advertised (executor thread only)
    stamped: bool
    subscription: object = None


@dataclass
class _ServiceProxy:
    name: str
    type_name: str
    service_type: type
    client: object


@dataclass
class _ClientChannel:
    topic: str
    type_name: str
    msg_class: type


def _wait(future, timeout_s: float, what: str):
    """Block this (foxglove) thread until the executor thread completes ``future``.

    Polls ``done()`` rather than adding a done-callback: rclpy runs done-callbacks as executor
    tasks, which a busy or stopping executor may run late or never.
    """
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > deadline:
            future.cancel()
            raise TimeoutError(f'{what}: no answer within {timeout_s:g} s')
        time.sleep(POLL_S)
    if future.exception() is not None:
        raise future.exception()
    return future.result()


class FoxgloveBridge:
    """The server and its ROS node. Spin ``bridge.node`` in an executor; ``close()`` at the end."""

    def __init__(self, ros_context, host: str = '127.0.0.1', port: int = 8765, *,
                 node_name: str = BRIDGE_NODE_NAME, discovery_period_s: float = DISCOVERY_PERIOD_S):
        self.node = Node(node_name, context=ros_context, start_parameter_services=False)
        self._own_prefix = self.node.get_fully_qualified_name() + '/'
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._services: dict[str, _ServiceProxy] = {}
        self._parameter_clients: dict[str, AsyncParameterClient] = {}
        self._parameter_subscriptions: set[str] = set()
        self._client_channels: dict[tuple[int, int], _ClientChannel] = {}
        self._publishers: dict[str, list] = {}          # topic -> [publisher, type, users]
        self._unavailable: set[tuple[str, str]] = set()  # (name, type) reported once
        self._missing: dict[str, int] = {}               # name -> discovery rounds not seen
        self._clock_ns: int | None = None
        self.counts = {'forwarded': 0, 'client_published': 0, 'refused': 0, 'readvertised': 0}
        self._fox = foxglove.Context()
        self._lost = LostSubscriptionWatch()
        self._lost.install()
        try:
            self.server = foxglove.start_server(
                name=SERVER_NAME, host=host, port=port, context=self._fox,
                capabilities=[Capability.ClientPublish, Capability.Parameters,
                              Capability.Services, Capability.Time],
                server_listener=_Listener(self), supported_encodings=[ros_types.CDR])
        except BaseException:
            self._lost.remove()
            self.node.destroy_node()
            raise
        self.node.create_subscription(ParameterEvent, '/parameter_events',
                                      self._on_parameter_event, 100)
        self.discover()
        self._timer = self.node.create_timer(discovery_period_s, self.discover)

    @property
    def port(self) -> int:
        return self.server.port

    # ------------------------------------------------------------------------------------------
    # discovery (executor thread)
    # ------------------------------------------------------------------------------------------
    def discover(self) -> None:
        """Bring channels, subscriptions, services and parameter clients in line with the graph.

        Runs as a timer callback: whatever goes wrong with one round is logged and the next
        round tries again (an exception here would stop the executor, i.e. the server).
        """
        try:
            self._discover()
        except Exception as exc:            # noqa: BLE001 - keep serving whatever happens
            self.node.get_logger().error(f'discovery round failed: {type(exc).__name__}: {exc}',
                                         throttle_duration_sec=10.0)

    def _discover(self) -> None:
        topics = {name: types[0] for name, types in self.node.get_topic_names_and_types() if types}
        services = {name: types[0] for name, types in self.node.get_service_names_and_types() if types}
        with self._lock:
            self._readvertise(self._lost.take())
            for name, topic in list(self._topics.items()):
                if topics.get(name) == topic.type_name:
                    self._missing.pop(name, None)
                elif name in topics or self._missed(name):     # type changed, or gone for good
                    self._drop_topic(name)
            for name, type_name in topics.items():
                try:
                    if name not in self._topics:
                        self._add_topic(name, type_name)
                    topic = self._topics.get(name)
                    if topic is not None and topic.subscription is None:
                        self._subscribe(topic)
                except Exception as exc:    # noqa: BLE001 - one odd topic must not stop the rest
                    self._unavailable_once(name, type_name, f'{type(exc).__name__}: {exc}')
            wanted = {n: t for n, t in services.items() if graph.served_service(n, t, self._own_prefix)}
            gone = []
            for name, proxy in self._services.items():
                if wanted.get(name) == proxy.type_name:
                    self._missing.pop(name, None)
                elif name in wanted or self._missed(name):
                    gone.append(name)
            for name in gone:
                self.node.destroy_client(self._services.pop(name).client)
            if gone:
                self.server.remove_services(gone)
            for name, type_name in wanted.items():
                try:
                    if name not in self._services:
                        self._add_service(name, type_name)
                except Exception as exc:    # noqa: BLE001
                    self._unavailable_once(name, type_name, f'{type(exc).__name__}: {exc}')
            nodes = {n for n in graph.node_names(self.node.get_node_names_and_namespaces())
                     if n + '/get_parameters' in services and not (n + '/').startswith(self._own_prefix)}
            for name in set(self._parameter_clients) - nodes:
                self._destroy_parameter_client(self._parameter_clients.pop(name))
            for name in nodes - set(self._parameter_clients):
                self._parameter_clients[name] = AsyncParameterClient(self.node, name)

    def _missed(self, name: str) -> bool:
        """Count one more round without ``name``; True once it is time to drop it."""
        self._missing[name] = self._missing.get(name, 0) + 1
        if self._missing[name] < MISSING_ROUNDS_TO_DROP:
            return False
        del self._missing[name]
        return True

    def _unavailable_once(self, name: str, type_name: str, reason: str) -> None:
        if (name, type_name) not in self._unavailable:
            self._unavailable.add((name, type_name))
            self.node.get_logger().info(f'not serving {name} ({type_name}): {reason}')

    def _add_topic(self, name: str, type_name: str) -> None:
        try:
            schema = ros_types.channel_schema(type_name)
            ros_types.message_class(type_name)
        except ros_types.UnknownTypeError as exc:
            self._unavailable_once(name, type_name, str(exc))
            return
        self._topics[name] = _Topic(name, type_name, schema, self._new_channel(name, schema),
                                    ros_types.has_leading_stamp(type_name))
        self.node.get_logger().debug(f'serving {name} ({type_name})')

    def _new_channel(self, name: str, schema) -> foxglove.Channel:
        return foxglove.Channel(name, schema=schema, message_encoding=ros_types.CDR, context=self._fox)

    def _readvertise(self, channel_ids: set[int]) -> None:
        """Close and re-create the served channels some client's subscription to was lost
        (see lost_subscriptions): every client is told the topic moved to a new channel id and
        subscribes again, the one the SDK refused included.

        All closes come before all new advertisements: a client answering a new advertisement
        can hit the race again, and the SDK then logs while holding that client's lock, which a
        close() made at that moment (holding the GIL) would wait for."""
        lost = [topic for topic in self._topics.values() if topic.channel.id() in channel_ids]
        old_ids = [topic.channel.id() for topic in lost]
        for topic in lost:
            topic.channel.close()
        for topic, old_id in zip(lost, old_ids):
            topic.channel = self._new_channel(topic.name, topic.schema)
            self.counts['readvertised'] += 1
            self.node.get_logger().info(
                f'{topic.name}: a client\'s subscription to channel {old_id} was refused by '
                f'foxglove-sdk\'s advertise race; re-advertised as channel {topic.channel.id()}')

    def _subscribe(self, topic: _Topic) -> None:
        infos = self.node.get_publishers_info_by_topic(topic.name)
        infos = [i for i in infos if (i.node_namespace.rstrip('/') + '/' + i.node_name + '/')
                 .replace('//', '/') != self._own_prefix]
        if not infos:
            return              # nobody publishes (yet): subscribe once someone does
        qos = graph.subscription_qos([i.qos_profile for i in infos])
        topic.subscription = self.node.create_subscription(
            ros_types.message_class(topic.type_name), topic.name, self._forwarder(topic), qos, raw=True)

    def _drop_topic(self, name: str) -> None:
        topic = self._topics.pop(name)
        self.node.get_logger().info(f'no longer serving {name} (gone from the ROS graph)')
        if topic.subscription is not None:
            self.node.destroy_subscription(topic.subscription)
        topic.channel.close()

    def _forwarder(self, topic: _Topic):
        stamped, is_clock = topic.stamped, topic.name == '/clock'
        counts = self.counts

        def forward(data: bytes) -> None:
            try:
                _forward(data)
            except Exception as exc:        # noqa: BLE001 - a subscription callback must not stop the executor
                self.node.get_logger().error(f'forwarding {topic.name} failed: {type(exc).__name__}: {exc}',
                                             throttle_duration_sec=10.0)

        def _forward(data: bytes) -> None:
            t_ns = None
            if stamped and len(data) >= 12:
                sec, nanosec = (_STAMP_LE if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
                t_ns = sec * NS_PER_S + nanosec
            if is_clock and t_ns is not None:
                self._clock_ns = t_ns
                self.server.broadcast_time(t_ns)
            if t_ns is None:
                t_ns = self._clock_ns if self._clock_ns is not None else time.time_ns()
            topic.channel.log(data, log_time=t_ns)
            counts['forwarded'] += 1
        return forward

    def _add_service(self, name: str, type_name: str) -> None:
        try:
            service_type = ros_types.service_class(type_name)
            schema = ros_types.service_schema(type_name)
        except ros_types.UnknownTypeError as exc:
            self._unavailable_once(name, type_name, str(exc))
            return
        proxy = _ServiceProxy(name, type_name, service_type, self.node.create_client(service_type, name))
        self._services[name] = proxy
        self.server.add_services([foxglove.Service(
            name, schema=schema, handler=functools.partial(self._call_service, proxy))])

    def _destroy_parameter_client(self, client: AsyncParameterClient) -> None:
        for attr in ('_get_parameter_client', '_list_parameter_client', '_set_parameter_client',
                     '_describe_parameters_client', '_get_parameter_types_client',
                     '_set_parameters_atomically_client'):
            c = getattr(client, attr, None)
            if c is not None:
                self.node.destroy_client(c)

    # ------------------------------------------------------------------------------------------
    # services (foxglove threads)
    # ------------------------------------------------------------------------------------------
    def _call_service(self, proxy: _ServiceProxy, request: foxglove.ServiceRequest) -> bytes:
        """Forward one client call; an exception becomes the client's serviceCallFailure."""
        if request.encoding != ros_types.CDR:
            raise ValueError(f'{proxy.name}: request encoding {request.encoding!r} is not supported (cdr)')
        if len(request.payload) > MAX_CLIENT_MESSAGE_BYTES:
            raise ValueError(f'{proxy.name}: request of {len(request.payload)} bytes refused '
                             f'(limit {MAX_CLIENT_MESSAGE_BYTES})')
        if ros_types.request_has_fields(proxy.service_type):
            try:
                msg = deserialize_message(request.payload, proxy.service_type.Request)
            except Exception as exc:        # rclpy raises several kinds for bad CDR
                raise ValueError(f'{proxy.name}: malformed {proxy.type_name} request: {exc}') from None
        else:
            msg = proxy.service_type.Request()
        if not proxy.client.service_is_ready():
            raise RuntimeError(f'{proxy.name} is not available')
        response = _wait(proxy.client.call_async(msg), CALL_TIMEOUT_S, proxy.name)
        return serialize_message(response)

    # ------------------------------------------------------------------------------------------
    # parameters (foxglove threads, except the parameter-event callback)
    # ------------------------------------------------------------------------------------------
    def _ready_parameter_client(self, node: str) -> AsyncParameterClient | None:
        with self._lock:
            client = self._parameter_clients.get(node)
        return client if client is not None and client.services_are_ready() else None

    def _values(self, by_node: dict[str, list[str] | None]) -> dict[str, tuple[str, object]]:
        """{foxglove name: (node, ParameterValue msg)}; ``None`` lists every parameter of a node."""
        clients = {node: c for node in by_node if (c := self._ready_parameter_client(node)) is not None}
        listings = {node: clients[node].list_parameters() for node, names in by_node.items()
                    if names is None and node in clients}
        names_by_node = {node: names for node, names in by_node.items() if names is not None}
        for node, future in listings.items():
            try:
                names_by_node[node] = list(_wait(future, CALL_TIMEOUT_S, f'{node} list_parameters').result.names)
            except (TimeoutError, RuntimeError) as exc:
                self.node.get_logger().warning(str(exc))
        gets = {node: (names, clients[node].get_parameters(names))
                for node, names in names_by_node.items() if node in clients and names}
        out = {}
        for node, (names, future) in gets.items():
            try:
                values = _wait(future, CALL_TIMEOUT_S, f'{node} get_parameters').values
            except (TimeoutError, RuntimeError) as exc:
                self.node.get_logger().warning(str(exc))
                continue
            for name, value in zip(names, values):
                out[parameters.join_name(node, name)] = (node, value)
        return out

    def get_parameters(self, names: list[str]) -> list[foxglove.Parameter]:
        by_node: dict[str, list[str] | None] = {}
        if not names:
            with self._lock:
                by_node = {node: None for node in self._parameter_clients}
        for name in names:
            try:
                node, parameter = parameters.split_name(name)
            except ValueError:
                continue
            by_node.setdefault(node, []).append(parameter)
        return [parameters.to_foxglove(name, value) for name, (_node, value)
                in sorted(self._values(by_node).items()) if value.type != 0]

    def set_parameters(self, requested: list[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Set what the nodes accept; report each refusal (with the node's reason) as a status."""
        by_node: dict[str, list[tuple[str, foxglove.Parameter]]] = {}
        for p in requested:
            try:
                node, parameter = parameters.split_name(p.name)
            except ValueError as exc:
                self._refuse(str(exc))
                continue
            by_node.setdefault(node, []).append((parameter, p))
        current = self._values({node: [name for name, _ in items] for node, items in by_node.items()})
        futures = []
        for node, items in by_node.items():
            client = self._ready_parameter_client(node)
            if client is None:
                self._refuse(f'cannot set {", ".join(p.name for _, p in items)}: '
                             f'node {node} is not available')
                continue
            ros_params = []
            for name, p in items:
                known = current.get(p.name)
                try:
                    ros_params.append(parameters.to_ros(name, p.get_value(),
                                                        known[1].type if known else None))
                except (ValueError, TypeError) as exc:
                    self._refuse(f'{p.name} = {p.get_value()!r} refused: {exc}')
            if ros_params:
                futures.append((node, ros_params, client.set_parameters(ros_params)))
        for node, ros_params, future in futures:
            try:
                results = _wait(future, CALL_TIMEOUT_S, f'{node} set_parameters').results
            except (TimeoutError, RuntimeError) as exc:
                self._refuse(str(exc))
                continue
            for p, result in zip(ros_params, results):
                if not result.successful:
                    self._refuse(f'{parameters.join_name(node, p.name)} = {p.value!r} refused: '
                                 f'{result.reason}')
        names = [p.name for p in requested]
        return [p for p in self.get_parameters(names)] if names else []

    def _refuse(self, message: str) -> None:
        self.counts['refused'] += 1
        self.node.get_logger().warning(message)
        self.server.publish_status(message, foxglove.StatusLevel.Error)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        with self._lock:
            subscribed = set(self._parameter_subscriptions)
        if not subscribed:
            return
        changed = [parameters.to_foxglove(parameters.join_name(event.node, p.name), p.value)
                   for p in (*event.new_parameters, *event.changed_parameters)
                   if parameters.join_name(event.node, p.name) in subscribed]
        if changed:
            self.server.publish_parameter_values(changed)

    def subscribe_parameters(self, names: list[str], subscribe: bool) -> None:
        with self._lock:
            (self._parameter_subscriptions.update if subscribe
             else self._parameter_subscriptions.difference_update)(names)

    # ------------------------------------------------------------------------------------------
    # client publish (foxglove threads)
    # ------------------------------------------------------------------------------------------
    def client_advertise(self, client_id: int, channel) -> None:
        if channel.encoding != ros_types.CDR:
            self._refuse(f'client channel {channel.topic}: encoding {channel.encoding!r} is not '
                         'supported (cdr)')
            return
        try:
            type_name = ros_types.normalise_message_type(channel.schema_name)
            msg_class = ros_types.message_class(type_name)
        except (ValueError, ros_types.UnknownTypeError) as exc:
            self._refuse(f'client channel {channel.topic}: {exc}')
            return
        with self._lock:
            existing = self._topics.get(channel.topic)
            if existing is not None and existing.type_name != type_name:
                self._refuse(f'client channel {channel.topic}: type {type_name} does not match '
                             f'the topic\'s {existing.type_name}')
                return
            entry = self._publishers.get(channel.topic)
            if entry is not None and entry[1] != type_name:
                self._refuse(f'client channel {channel.topic}: another client publishes {entry[1]}')
                return
            try:
                if entry is None:
                    entry = self._publishers[channel.topic] = [
                        self.node.create_publisher(msg_class, channel.topic, CLIENT_PUBLISH_QOS), type_name, 0]
            except Exception as exc:      # invalid topic name
                self._refuse(f'client channel {channel.topic!r}: {exc}')
                return
            entry[2] += 1
            self._client_channels[(client_id, channel.id)] = _ClientChannel(channel.topic, type_name, msg_class)

    def client_unadvertise(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            channel = self._client_channels.pop((client_id, channel_id), None)
            if channel is None:
                return
            entry = self._publishers[channel.topic]
            entry[2] -= 1
            if entry[2] == 0:
                del self._publishers[channel.topic]
                self.node.destroy_publisher(entry[0])

    def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        with self._lock:
            channel = self._client_channels.get((client_id, channel_id))
            entry = self._publishers.get(channel.topic) if channel is not None else None
        if channel is None or entry is None:
            self._refuse(f'message on client channel {channel_id}, which is not advertised')
            return
        if len(data) > MAX_CLIENT_MESSAGE_BYTES:
            self._refuse(f'message of {len(data)} bytes on {channel.topic} refused '
                         f'(limit {MAX_CLIENT_MESSAGE_BYTES})')
            return
        try:
            msg = deserialize_message(data, channel.msg_class)
        except Exception as exc:            # rclpy raises several kinds for bad CDR
            self._refuse(f'malformed {channel.type_name} message on {channel.topic}: {exc}')
            return
        entry[0].publish(msg)
        self.counts['client_published'] += 1

    # ------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop serving; then destroy ``self.node`` (done here too)."""
        self.server.stop()
        self._lost.remove()
        with self._lock:
            for name in list(self._topics):
                self._drop_topic(name)
        self.node.destroy_node()


class _Listener(ServerListener):
    """foxglove-sdk callbacks -> the bridge (each may run on any of the SDK's threads)."""

    def __init__(self, bridge: FoxgloveBridge):
        self._bridge = bridge

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._guard(lambda: self._bridge.get_parameters(list(param_names)), [])

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._guard(lambda: self._bridge.set_parameters(list(parameters)), [])

    def on_parameters_subscribe(self, param_names):
        self._bridge.subscribe_parameters(list(param_names), True)

    def on_parameters_unsubscribe(self, param_names):
        self._bridge.subscribe_parameters(list(param_names), False)

    def on_client_advertise(self, client, channel):
        self._guard(lambda: self._bridge.client_advertise(client.id, channel), None)

    def on_client_unadvertise(self, client, client_channel_id):
        self._guard(lambda: self._bridge.client_unadvertise(client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id, data):
        self._guard(lambda: self._bridge.client_message(client.id, client_channel_id, data), None)

    def _guard(self, action, fallback):
        # An exception must never reach the SDK's threads: it becomes an error status instead.
        try:
            return action()
        except Exception as exc:
            self._bridge._refuse(f'{type(exc).__name__}: {exc}')
            return fallback
