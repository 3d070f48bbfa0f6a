"""A tiny block-style YAML emitter with yaml-cpp's layout (as in rosbag2's metadata.yaml).

Why not PyYAML's dump: it emits anchors/aliases for shared objects and indents sequences
differently from yaml-cpp. This writes maps in insertion order, sequences indented two spaces
under their key, ``~`` for None, ``""`` for empty strings, and double-quoted (JSON-escaped,
valid YAML) strings whenever a plain scalar could be misread.
"""
from __future__ import annotations

import json
import re

import yaml

_PLAIN = re.compile(r'^[A-Za-z0-9_/.][A-Za-z0-9_/.+-]*$')


def scalar(value) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if text == '':
        return '""'
    if _PLAIN.match(text) and yaml.safe_load(text) == text:
        return text
    return json.dumps(text, ensure_ascii=True)


def _lines(value, indent: int) -> list[str]:
    pad = ' ' * indent
    if isinstance(value, dict):
        out = []
        for key, item in value.items():
            if isinstance(item, dict) and item:
                out.append(f'{pad}{scalar(key)}:')
                out.extend(_lines(item, indent + 2))
            elif isinstance(item, list) and item:
                out.append(f'{pad}{scalar(key)}:')
                out.extend(_lines(item, indent + 2))
            else:
                out.append(f'{pad}{scalar(key)}: {_inline(item)}')
        return out
    if isinstance(value, list):
        out = []
        for item in value:
            if (isinstance(item, (dict, list))) and item:
                inner = _lines(item, indent + 2)
                out.append(f'{pad}- {inner[0][indent + 2:]}')
                out.extend(inner[1:])
            else:
                out.append(f'{pad}- {_inline(item)}')
        return out
    return [pad + scalar(value)]


def _inline(value) -> str:
    if isinstance(value, dict):
        return '{}'
    if isinstance(value, list):
        return '[]'
    return scalar(value)


def emit_block(value, indent: int = 0) -> str:
    """Block YAML for nested dicts/lists/scalars, ending with a newline."""
    return '\n'.join(_lines(value, indent)) + '\n'
