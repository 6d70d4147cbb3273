"""Strict, bounded YAML reading: the one loader of every YAML file the suite reads.

PyYAML's ``safe_load`` keeps the last of two equal keys without a word: a planner config with
two ``bounds:`` sections loses the first one's ``vx_max_mps``, a CAN mapping that names
``ax_mps2`` twice decodes every ``ax`` as the second entry says. Every reader of the suite (the
planner config, the CAN mapping, ROS parameter files, rosbag2 ``metadata.yaml``, launch-file
values) uses :func:`load_file` or :func:`loads` instead, which

- refuse a key given twice in one mapping, naming the file and both lines (keys brought in by
  a YAML merge ``<<: *base`` may be overridden, as YAML defines);
- check the file's size before reading it (:data:`MAX_BYTES`), and count the composed nodes
  with aliases expanded before anything is built (:data:`MAX_NODES`, at most
  :data:`MAX_DEPTH` levels), so an alias bomb costs bounded time and memory;
- read UTF-8 only (a byte-order mark is accepted) and name the file in every error;
- read ``1e9`` and ``1.0e9`` as numbers, as YAML 1.2 does (PyYAML's YAML 1.1 reads strings).

Plain Python, no rclpy: a notebook can use it.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
from typing import Any

import yaml

from road2track_core.errors import Error

#: Largest YAML file read [bytes] (a mapping or a params file is a few kB).
MAX_BYTES = 4 * 1024 * 1024
#: Most nodes a document may expand to (aliases counted as often as they are used).
MAX_NODES = 200_000
#: Deepest nesting of a document.
MAX_DEPTH = 100

_MERGE_TAG = 'tag:yaml.org,2002:merge'


class YamlError(Error, ValueError):
    """A YAML file or text cannot be read, is malformed, too large, or has a duplicate key."""


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        """Build a mapping; :raises YamlError: a key occurs twice (not through a merge)."""
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: SafeLoader reports it
                    continue
                if first is not None:
                    raise YamlError(
                        f'{self.name}:{key_node.start_mark.line + 1}: duplicate key {key!r} '
                        f'(first at line {first + 1}); a YAML mapping takes each key once, '
                        f'and the first value would be dropped silently')
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                             StrictLoader.construct_mapping)
# YAML 1.2 floats with an exponent but no sign or dot (``1e9``, ``1.0e9``, ``5e-3``): YAML 1.1,
# and so PyYAML, read them as strings, and a value "1.0e9" was refused as "expected a number".
StrictLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


def _count_nodes(root: yaml.Node, where: str, max_nodes: int) -> None:
    """Count the nodes of a composed document with aliases expanded; refuse too many."""
    n = 0
    stack: list[tuple[yaml.Node, int]] = [(root, 0)]
    while stack:
        node, depth = stack.pop()
        n += 1
        if n > max_nodes or depth > MAX_DEPTH:
            raise YamlError(f'{where}: the YAML expands to more than {max_nodes} nodes or '
                            f'{MAX_DEPTH} levels (aliases of aliases?); refusing to build it')
        if isinstance(node, yaml.SequenceNode):
            stack.extend((c, depth + 1) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                stack.append((k, depth + 1))
                stack.append((v, depth + 1))


def loads(text: str, where: str = '<text>', max_nodes: int = MAX_NODES) -> Any:
    """Return the one YAML document in ``text`` (None if it is empty).

    :param where: the file (or what the text is) named in errors, with the line.
    :raises YamlError: malformed YAML, more than one document, a duplicate key, too many nodes.
    """
    loader = StrictLoader(text)
    loader.name = where
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _count_nodes(node, where, max_nodes)
        return loader.construct_document(node)
    except YamlError:
        raise
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = f':{mark.line + 1}' if mark is not None else ''
        what = ' '.join(str(p) for p in (e.context, e.problem) if p)
        raise YamlError(f'{where}{line}: not valid YAML: {what}') from e
    except yaml.YAMLError as e:
        raise YamlError(f'{where}: not valid YAML: {str(e)[:300]}') from e
    except RecursionError as e:
        raise YamlError(f'{where}: YAML nested too deeply') from e
    finally:
        loader.dispose()


def load_file(path: str | os.PathLike, what: str | None = None, max_bytes: int = MAX_BYTES,
              max_nodes: int = MAX_NODES) -> Any:
    """Read the one YAML document of the file ``path`` strictly (see the module docstring).

    :param what: how errors name the file (default: its path), e.g. ``'mapping x.yaml'``.
    :raises YamlError: missing, unreadable, too large, not UTF-8, not YAML, a duplicate key.
    """
    p = Path(path)
    where = what or str(p)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise YamlError(f'{where}: not a file')
        if size > max_bytes:
            raise YamlError(f'{where}: {size} bytes is too large for a YAML file of the suite '
                            f'(at most {max_bytes})')
        raw = p.read_bytes()
    except FileNotFoundError as e:
        raise YamlError(f'{where}: no such file') from e
    except OSError as e:
        raise YamlError(f'{where}: cannot read: {e.strerror or e}') from e
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError as e:
        raise YamlError(f'{where}: not UTF-8 text ({e.reason} at byte {e.start}); expected '
                        f'a YAML file') from e
    return loads(text, where, max_nodes)
