"""Message definitions of the suite's MCAP files: ``ros2msg`` schema text and type hashes.

Definitions are embedded exactly as rosbag2 writes them: the type's own ``.msg`` text, then one
block per nested type, each headed by a line of 80 ``=`` and ``MSG: pkg/Type``.  They are read
from the installed interfaces on ``AMENT_PREFIX_PATH`` (no rclpy).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re

from road2track_core.errors import Error

PRIMITIVES = {
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
}
SEPARATOR = '=' * 80


class SchemaError(Error, LookupError):
    """A message type or its definition cannot be found."""


def normalize_type(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``."""
    parts = type_name.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3:
        return type_name
    raise SchemaError(f'expected a message type like "pkg/msg/Type", got {type_name!r}')


def _share_dirs() -> list[Path]:
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share')
    return dirs


def _msg_text(full_type: str) -> str:
    pkg, kind, name = full_type.split('/')
    for share in _share_dirs():
        path = share / pkg / kind / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    raise SchemaError(
        f'no definition of {full_type} on AMENT_PREFIX_PATH '
        f'(looked for share/{pkg}/{kind}/{name}.msg); run scripts/setup.sh')


_TYPE_HASHES: dict[str, str] = {}


def installed_type_hash(type_name: str) -> str:
    """Return the type hash (``RIHS01_<64 hex>``) of an installed message type, '' if unknown.

    Read from the type description rosidl installs beside the definition
    (``share/<pkg>/msg/<Type>.json``, its ``type_hashes``): the hash rclpy reports for an
    endpoint of that type (``TopicEndpointInfo.topic_type_hash``) and rosbag2 records.
    """
    full = normalize_type(type_name)
    if full not in _TYPE_HASHES:
        pkg, kind, name = full.split('/')
        found = ''
        for share in _share_dirs():
            path = share / pkg / kind / f'{name}.json'
            try:
                hashes = json.loads(path.read_text()).get('type_hashes', [])
            except (OSError, ValueError, AttributeError):
                continue
            found = next((h.get('hash_string', '') for h in hashes
                          if isinstance(h, dict) and h.get('type_name') == full), '')
            break
        _TYPE_HASHES[full] = found
    return _TYPE_HASHES[full]


def _field_types(text: str, own_pkg: str) -> list[str]:
    out = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or '=' in tokens[1] or '=' in tokens[0]:
            continue  # constant
        base = re.sub(r'\[.*\]$', '', tokens[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES or base.startswith(('string<', 'wstring<')):
            continue
        if base == 'Header':
            out.append('std_msgs/msg/Header')
        elif '/' in base:
            out.append(normalize_type(base))
        else:
            out.append(f'{own_pkg}/msg/{base}')
    return out


def message_definition(type_name: str) -> str:
    """Return the ``ros2msg`` schema text of ``type_name`` with every nested definition."""
    root = normalize_type(type_name)
    root_text = _msg_text(root)
    seen: list[str] = []
    texts: dict[str, str] = {}

    def visit(full: str, text: str) -> None:
        for dep in _field_types(text, full.split('/')[0]):
            if dep not in texts:
                texts[dep] = _msg_text(dep)
                seen.append(dep)
                visit(dep, texts[dep])

    visit(root, root_text)
    blocks = [root_text.rstrip('\n')]
    for dep in seen:
        pkg, _, name = dep.split('/')
        blocks.append(f'{SEPARATOR}\nMSG: {pkg}/{name}\n{texts[dep].rstrip(chr(10))}')
    return '\n'.join(blocks) + '\n'
