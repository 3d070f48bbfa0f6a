"""ROS 2 message definitions for MCAP Schema records, built exactly like rosbag2 (Jazzy).

rosbag2's ``LocalMessageDefinitionSource::get_full_text`` (rosbag2_cpp) stores, for a type
``pkg/msg/Type``, the verbatim text of ``share/pkg/msg/Type.msg`` followed, depth first, by
every not-yet-included dependency as::

    "\\n" + "=" * 80 + "\\n" + "MSG: " + <dependency as written> + "\\n" + <its expanded text>

Dependencies of a text are the regex matches of ``MSG_FIELD_TYPE`` below that are not primitive
types, prefixed with the current package when written without one, visited in sorted order
(a ``std::set``). One global "seen" set spans the whole type. Without a ``.msg`` file rosbag2
falls back to the ``.idl`` text (encoding ``ros2idl``, delimiter ``IDL:``), and without either
it stores encoding ``unknown`` with empty data. Files are read as bytes, so the result is byte
for byte what rosbag2 writes.

The ``share/`` directories are found through ament_index_python (``AMENT_PREFIX_PATH``), falling
back to ``sys.prefix`` (the PyPI ROS wheels install ``share/<pkg>/msg`` into the venv) — so this
works on an apt install and in the wheel venv alike. No rclpy import here.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from dataclasses import dataclass

# rosbag2_cpp local_message_definition_source.cpp (jazzy), same patterns.
PACKAGE_TYPENAME = re.compile(rb'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
MSG_FIELD_TYPE = re.compile(rb'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
IDL_FIELD_TYPE = re.compile(rb'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
PRIMITIVE_TYPES = frozenset(
    b'bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string'.split())
DELIMITER = b'=' * 80 + b'\n'
MAX_RECURSION_DEPTH = 50  # ROSBAG2_STORAGE_MCAP_MAX_RECURSION_DEPTH

ENCODING_MSG = 'ros2msg'
ENCODING_IDL = 'ros2idl'
ENCODING_UNKNOWN = 'unknown'


class DefinitionNotFoundError(LookupError):
    """No .msg/.idl file for a type in any known share directory."""


@dataclass(frozen=True)
class MessageDefinition:
    """What goes into an MCAP Schema record: ``name``, ``encoding``, ``data``."""
    name: str        # full type name, e.g. "std_msgs/msg/Header"
    encoding: str    # "ros2msg", "ros2idl" or "unknown"
    data: bytes


def share_prefixes() -> list[str]:
    """Install prefixes to search for ``share/<pkg>``: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for extra in (sys.prefix, sys.base_prefix):
        if extra not in prefixes:
            prefixes.append(extra)
    return prefixes


def package_share_directory(package: str) -> str:
    """The ``share/<package>`` directory, via ament_index_python when it can find it."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory(package)
    except Exception:  # not installed, AMENT_PREFIX_PATH unset, or package not registered
        pass
    for prefix in share_prefixes():
        candidate = os.path.join(prefix, 'share', package)
        if os.path.isdir(candidate):
            return candidate
    raise DefinitionNotFoundError(f'package {package!r} not found (searched {share_prefixes()})')


def split_type_name(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type); ValueError when not understood."""
    match = PACKAGE_TYPENAME.match(type_name.encode())
    if match is None:
        raise ValueError(f'message type name not understood: {type_name!r} (expected pkg/msg/Type)')
    return match.group(1).decode(), match.group(2).decode()


@functools.lru_cache(maxsize=None)
def _read_definition_file(type_name: str, extension: str) -> bytes:
    package, name = split_type_name(type_name)
    path = os.path.join(package_share_directory(package), 'msg', name + extension)
    try:
        with open(path, 'rb') as f:
            return f.read()
    except OSError as exc:
        raise DefinitionNotFoundError(f'no {extension} file for {type_name} at {path}') from exc


def _dependencies(text: bytes, type_name: str, idl: bool) -> list[bytes]:
    if idl:
        return sorted(set(m.group(1) for m in IDL_FIELD_TYPE.finditer(text)))
    package = split_type_name(type_name)[0].encode()
    deps = set()
    for match in MSG_FIELD_TYPE.finditer(text):
        dep = match.group(1)
        if dep in PRIMITIVE_TYPES:
            continue
        deps.add(dep if b'/' in dep else package + b'/' + dep)
    return sorted(deps)  # std::set<std::string> order = bytewise order


def _full_text(root: str, idl: bool, root_text: bytes | None = None) -> bytes:
    """``root``'s text (read from its file, or ``root_text``) with its dependencies appended."""
    extension, tag = ('.idl', b'IDL: ') if idl else ('.msg', b'MSG: ')
    seen: set[bytes] = set()

    def append_recursive(type_name: str, depth: int, text: bytes | None = None) -> bytes:
        if depth <= 0:
            raise RecursionError(f'message definition of {root} nests deeper than {MAX_RECURSION_DEPTH}')
        if text is None:
            text = _read_definition_file(type_name, extension)
        result = text
        for dep in _dependencies(text, type_name, idl):
            if dep not in seen:
                seen.add(dep)
                result += b'\n' + DELIMITER + tag + dep + b'\n' + append_recursive(dep.decode(), depth - 1)
        return result

    return append_recursive(root, MAX_RECURSION_DEPTH, root_text)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> MessageDefinition:
    """The rosbag2 Schema content for ``type_name`` (``pkg/msg/Type``).

    Falls back like rosbag2: ``.msg`` -> ``.idl`` (``ros2idl``) -> encoding ``unknown``, empty data.
    """
    try:
        split_type_name(type_name)
    except ValueError:
        return MessageDefinition(type_name, ENCODING_UNKNOWN, b'')
    try:
        return MessageDefinition(type_name, ENCODING_MSG, _full_text(type_name, idl=False))
    except DefinitionNotFoundError:
        pass
    try:
        return MessageDefinition(type_name, ENCODING_IDL, _full_text(type_name, idl=True))
    except DefinitionNotFoundError:
        return MessageDefinition(type_name, ENCODING_UNKNOWN, b'')


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """``RIHS01_<hex>`` from ``share/<pkg>/msg/<Type>.json`` (as rosidl generates it), or ``""``.

    This is the hash rmw reports in ``get_publishers_info_by_topic`` and rosbag2 stores as
    ``topic_type_hash`` / ``type_description_hash``.
    """
    try:
        package, name = split_type_name(type_name)
        path = os.path.join(package_share_directory(package), 'msg', name + '.json')
        with open(path, encoding='utf-8') as f:
            hashes = json.load(f).get('type_hashes', [])
    except (ValueError, DefinitionNotFoundError, OSError):
        return ''
    full_name = f'{package}/msg/{name}'
    for entry in hashes:
        if entry.get('type_name') == full_name:
            return str(entry.get('hash_string', ''))
    return ''


def type_name_of(msg_type) -> str:
    """``pkg/msg/Type`` for an rclpy message class (or instance), e.g. std_msgs.msg.Header."""
    cls = msg_type if isinstance(msg_type, type) else type(msg_type)
    module_parts = cls.__module__.split('.')  # e.g. std_msgs.msg._header
    if len(module_parts) < 2 or module_parts[1] != 'msg':
        raise ValueError(f'{cls!r} is not a ROS 2 message class')
    return f'{module_parts[0]}/msg/{cls.__name__}'


SERVICE_TYPENAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:srv/)?([a-zA-Z0-9_]+)$')
SERVICE_SEPARATOR = re.compile(rb'^---[ \t]*\r?$', re.MULTILINE)


@functools.lru_cache(maxsize=None)
def service_definitions(type_name: str) -> tuple[MessageDefinition, MessageDefinition]:
    """Request and response definitions of a service ``pkg/srv/Type`` (``ros2msg``).

    The ``.srv`` text is split at its ``---`` line; each half is expanded with its dependencies
    exactly like a message (``message_definition``), under the names ``pkg/srv/Type_Request``
    and ``pkg/srv/Type_Response`` (what rosidl generates and foxglove_bridge advertises).
    Raises DefinitionNotFoundError when there is no ``.srv`` file, ValueError for a bad name.
    """
    match = SERVICE_TYPENAME.match(type_name)
    if match is None:
        raise ValueError(f'service type name not understood: {type_name!r} (expected pkg/srv/Type)')
    package, name = match.groups()
    path = os.path.join(package_share_directory(package), 'srv', name + '.srv')
    try:
        with open(path, 'rb') as f:
            text = f.read()
    except OSError as exc:
        raise DefinitionNotFoundError(f'no .srv file for {type_name} at {path}') from exc
    parts = SERVICE_SEPARATOR.split(text, maxsplit=1)
    if len(parts) != 2:
        raise ValueError(f'{path}: no "---" line between request and response')
    request, response = parts[0], parts[1].lstrip(b'\r\n')
    out = []
    for suffix, part in (('Request', request), ('Response', response)):
        # dependencies written without a package resolve in `package` (a pseudo msg name does it)
        data = _full_text(f'{package}/msg/{name}_{suffix}', idl=False, root_text=part)
        out.append(MessageDefinition(f'{package}/srv/{name}_{suffix}', ENCODING_MSG, data))
    return out[0], out[1]
