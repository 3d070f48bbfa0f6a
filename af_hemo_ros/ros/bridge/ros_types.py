"""ROS type names -> Python classes and Foxglove schemas (the rosbag2 text of recording.schema).

Everything here is looked up once per type and cached: the bridge asks for the same few types
every discovery round.
"""
from __future__ import annotations

import functools
import importlib
import re

import foxglove

from af_hemo_ros.recording.schema import (ENCODING_MSG, message_definition, service_definitions,
                                          split_type_name)

CDR = 'cdr'
# CDR bytes of a message start with a 4-byte encapsulation header; a leading std_msgs/Header or
# builtin_interfaces/Time then puts int32 sec at offset 4 and uint32 nanosec at offset 8.
STAMP_OFFSET = 4
_STAMP_TYPES = {b'std_msgs/Header', b'std_msgs/msg/Header', b'builtin_interfaces/Time',
                b'builtin_interfaces/msg/Time'}
_FIRST_FIELD = re.compile(rb'^\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+[A-Za-z_][A-Za-z0-9_]*\s*(?:#.*)?$')
_SERVICE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:srv/)?([a-zA-Z0-9_]+)$')


class UnknownTypeError(LookupError):
    """The type is not installed here (no Python module or no definition file)."""


def normalise_message_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type`` (ValueError when not a type name)."""
    package, name = split_type_name(type_name)
    return f'{package}/msg/{name}'


@functools.lru_cache(maxsize=None)
def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Type``; UnknownTypeError when not importable."""
    try:
        package, name = split_type_name(type_name)
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise UnknownTypeError(f'message type {type_name!r} is not available: {exc}') from None


@functools.lru_cache(maxsize=None)
def service_class(type_name: str):
    """The rclpy service class of ``pkg/srv/Type``; UnknownTypeError when not importable."""
    match = _SERVICE_NAME.match(type_name)
    try:
        if match is None:
            raise ValueError('expected pkg/srv/Type')
        return getattr(importlib.import_module(f'{match.group(1)}.srv'), match.group(2))
    except (ValueError, ImportError, AttributeError) as exc:
        raise UnknownTypeError(f'service type {type_name!r} is not available: {exc}') from None


@functools.lru_cache(maxsize=None)
def channel_schema(type_name: str) -> foxglove.Schema:
    """The ``ros2msg`` schema of a topic type, byte for byte what the MCAP files carry."""
    definition = message_definition(type_name)
    if definition.encoding != ENCODING_MSG:
        raise UnknownTypeError(f'no .msg definition for {type_name}')
    return foxglove.Schema(name=definition.name, encoding=definition.encoding, data=definition.data)


@functools.lru_cache(maxsize=None)
def service_schema(type_name: str) -> foxglove.ServiceSchema:
    """Request/response schemas of a service type (``pkg/srv/Type_Request`` / ``_Response``)."""
    try:
        request, response = service_definitions(type_name)
    except (LookupError, ValueError) as exc:
        raise UnknownTypeError(f'no .srv definition for {type_name}: {exc}') from None

    def part(definition):
        return foxglove.MessageSchema(encoding=CDR, schema=foxglove.Schema(
            name=definition.name, encoding=definition.encoding, data=definition.data))
    return foxglove.ServiceSchema(name=type_name, request=part(request), response=part(response))


@functools.lru_cache(maxsize=None)
def has_leading_stamp(type_name: str) -> bool:
    """True when the type's first field is a Header or a Time (its stamp is at STAMP_OFFSET)."""
    data = message_definition(type_name).data
    for line in data.split(b'\n'):
        stripped = line.split(b'#', 1)[0].strip()
        if not stripped:
            continue
        if b'=' in stripped:          # a constant, not a field
            continue
        match = _FIRST_FIELD.match(stripped)
        if match is None:
            return False
        field_type = match.group(1)
        if field_type == b'Header' and type_name.startswith('std_msgs/'):
            return True
        return field_type in _STAMP_TYPES
    return False


def request_has_fields(service_type) -> bool:
    """False for requests like std_srvs/Trigger's, whose definition is empty."""
    return bool(service_type.Request.get_fields_and_field_types())
