"""rosbag2 bags of MCAP files: ``metadata.yaml`` and path resolution (no rclpy).

A bag is a directory holding ``metadata.yaml`` (rosbag2's bag information, version 9 as ROS 2
Jazzy writes it, storage ``mcap``) and its MCAP files ``<bag>_0.mcap``, ``<bag>_1.mcap``, ...
(splits). ``ros2 bag info``/``play``, rosbags' rosbag2 ``Reader`` and the suite's readers all
open it. The suite's recorder keeps ``metadata.yaml`` current while it records (see
:mod:`recorder_node.recorder`); :func:`metadata_from_files` rebuilds it from the files (after a
crash, like ``ros2 bag reindex``).

:func:`mcap_files` turns what a user passes (a bag directory, its ``metadata.yaml``, or a loose
``.mcap`` file as the suite wrote before it wrote bags) into the MCAP files to read.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import os
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Schema
import yaml

from road2track_core import yamlio
from road2track_core.errors import ConfigError, Error  # noqa: F401 - Error: the tree's base
from road2track_core.io.files import fsync_dir
from road2track_core.io.mcap_repair import stream_reader

#: rosbag2's bag information file.
METADATA = 'metadata.yaml'
#: rosbag2 bag information version written (Jazzy's).
VERSION = 9


class BagError(ConfigError):
    """A path is no bag and no MCAP file, or its metadata.yaml is unreadable."""


def is_bag(path: str | os.PathLike) -> bool:
    """Return True if ``path`` is a bag directory (it holds ``metadata.yaml``)."""
    return (Path(path) / METADATA).is_file()


def file_name(bag_dir: str | os.PathLike, index: int) -> str:
    """Return the name of MCAP file ``index`` of a bag, as rosbag2 names them."""
    return f'{Path(bag_dir).name}_{index}.mcap'


def read_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` of a bag.

    :raises BagError: no readable ``metadata.yaml`` with that record.
    """
    path = Path(bag_dir) / METADATA
    try:  # strict: a key given twice is refused with its line, not read as the last one
        info = yamlio.load_file(path)['rosbag2_bagfile_information']
    except yamlio.YamlError as e:
        raise BagError(f'not a rosbag2 metadata file: {e}') from e
    except (KeyError, TypeError) as e:
        raise BagError(f'{path}: not a rosbag2 metadata file ({type(e).__name__}: {e})') from e
    if not isinstance(info, dict) or 'relative_file_paths' not in info:
        raise BagError(f'{path}: no relative_file_paths in rosbag2_bagfile_information')
    return info


def mcap_files(path: str | os.PathLike) -> list[Path]:
    """Return the MCAP files of a bag directory (in order), its metadata.yaml, or ``[path]``.

    A directory without ``metadata.yaml`` (a bag whose recorder was killed before its first
    metadata write) gives its ``*.mcap`` files in name order.

    :raises BagError: no such file or directory, a directory without MCAP files, or a file
        that metadata.yaml lists and that is missing.
    """
    p = Path(path)
    if p.is_file() and p.name == METADATA:
        p = p.parent
    if p.is_dir():
        if is_bag(p):
            info = read_metadata(p)
            if info.get('storage_identifier', 'mcap') != 'mcap':
                raise BagError(f'{p}: storage {info["storage_identifier"]!r}; only mcap bags '
                               'are read (ros2 bag convert them)')
            files = [p / Path(f).name for f in info['relative_file_paths']]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagError(f'{p}: metadata.yaml lists missing files {missing}')
            return files
        files = sorted(p.glob('*.mcap'), key=split_key)
        if not files:
            raise BagError(f'{p}: a directory without metadata.yaml and without .mcap files')
        return files
    if p.is_file():
        return [p]
    raise BagError(f'{p}: no such bag directory or MCAP file')


def split_key(p: Path) -> tuple[str, str, int]:
    """Return the sort key of MCAP files in split order (``run_10`` after ``run_9``).

    Folder, stem, split index; a file without an index sorts before the split files.
    """
    stem, _, index = p.stem.rpartition('_')
    return (str(p.parent), stem, int(index)) if index.isdigit() else (str(p.parent), p.stem, -1)


def expand(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """Return the MCAP files of every path (bag directories expanded, in order)."""
    out: list[Path] = []
    for p in paths:
        out += mcap_files(p)
    return out


def common_type_hash(hashes: Iterable[str]) -> tuple[str, bool]:
    """Return the type hash of a topic from its publishers' hashes, as rosbag2 does.

    rosbag2 (Jazzy, ``type_description_hash_for_topic``) takes the hash all publishers agree
    on, ignoring those without one; publishers that disagree give '' (the bag cannot say
    which type it holds).

    :param hashes: ``RIHS01_...`` strings; '', ``INVALID`` or a version 0 hash is none.
    :returns: ``(hash, conflict)``: '' if there is none, or there is a conflict.
    """
    found = {h for h in hashes if h and h.startswith('RIHS') and not h.startswith('RIHS00')}
    if len(found) > 1:
        return '', True
    return (found.pop() if found else ''), False


def topic_entry(name: str, type_name: str, qos_yaml: str, count: int,
                type_hash: str = '') -> dict[str, Any]:
    """Return one ``topics_with_message_count`` entry (QoS in version 9 form, a list).

    :param type_hash: ``type_description_hash`` (``RIHS01_...``; '' unknown).
    """
    qos = yamlio.loads(qos_yaml, f'offered QoS of {name}') if qos_yaml else []
    return {'topic_metadata': {'name': name, 'type': type_name, 'serialization_format': 'cdr',
                               'offered_qos_profiles': qos or [],
                               'type_description_hash': type_hash},
            'message_count': int(count)}


def bag_information(files: Iterable[Mapping[str, Any]], topics: Iterable[Mapping[str, Any]],
                    custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Return ``{'rosbag2_bagfile_information': ...}`` for a bag.

    :param files: per file ``{'path', 'start_ns', 'end_ns', 'message_count'}`` (``path``
        relative to the bag; ``start_ns`` None for a file without messages).
    :param topics: entries of :func:`topic_entry`.
    """
    files = list(files)
    starts = [f['start_ns'] for f in files if f.get('start_ns') is not None]
    ends = [f['end_ns'] for f in files if f.get('end_ns') is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {'rosbag2_bagfile_information': {
        'version': VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(end - start)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(f['message_count'] for f in files)),
        'topics_with_message_count': list(topics),
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [str(f['path']) for f in files],
        'files': [{'path': str(f['path']),
                   'starting_time': {'nanoseconds_since_epoch': int(f.get('start_ns') or 0)},
                   'duration': {'nanoseconds': int((f.get('end_ns') or 0)
                                                   - (f.get('start_ns') or 0))},
                   'message_count': int(f['message_count'])} for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': 'jazzy',
    }}


def write_metadata(bag_dir: str | os.PathLike, information: Mapping[str, Any],
                   fsync: bool = True) -> Path:
    """Write ``metadata.yaml`` atomically (a temporary file renamed over the old one).

    A crash at any moment leaves either the previous or the new complete file.
    """
    path = Path(bag_dir) / METADATA
    tmp = path.with_name(f'.{METADATA}.tmp')
    with open(tmp, 'w') as f:
        yaml.safe_dump(dict(information), f, sort_keys=False, default_flow_style=False)
        if fsync:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, path)
    if fsync:
        fsync_dir(path.parent)
    return path


def metadata_from_files(bag_dir: str | os.PathLike,
                        files: Iterable[str | os.PathLike] | None = None) -> dict[str, Any]:
    """Return the bag information of MCAP files, read from the files themselves.

    Complete files are read from their summary; a file cut short (no summary) is read to
    where it ends. ``files`` default: the ``*.mcap`` files of ``bag_dir`` in split order.
    """
    bag_dir = Path(bag_dir)
    paths = [Path(f) for f in files] if files is not None else sorted(
        bag_dir.glob('*.mcap'), key=split_key)
    per_file, counts, topic_meta = [], {}, {}
    for p in paths:
        n, start, end = 0, None, None
        for topic, type_name, qos_yaml, type_hash, log_ns in _scan(p):
            if topic not in topic_meta:
                topic_meta[topic] = (type_name, qos_yaml, type_hash)
            if log_ns is None:
                continue
            counts[topic] = counts.get(topic, 0) + 1
            n += 1
            start = log_ns if start is None else min(start, log_ns)
            end = log_ns if end is None else max(end, log_ns)
        per_file.append({'path': p.name if p.parent == bag_dir else os.path.relpath(p, bag_dir),
                         'start_ns': start, 'end_ns': end, 'message_count': n})
    topics = [topic_entry(t, ty, q, counts.get(t, 0), h)
              for t, (ty, q, h) in topic_meta.items()]
    return bag_information(per_file, topics)


def _scan(path: Path) -> Iterable[tuple[str, str, str, str, int | None]]:
    """Yield channel records and messages of an MCAP file, to where it ends.

    ``(topic, type, qos_yaml, type_hash, None)`` per channel, ``(topic, '', '', '',
    log_time_ns)`` per message; a file cut short yields what it holds.
    """
    schemas: dict[int, str] = {}
    channels: dict[int, str] = {}
    with open(path, 'rb') as f:
        try:
            for record in stream_reader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = record.topic
                    yield (record.topic, schemas.get(record.schema_id, ''),
                           record.metadata.get('offered_qos_profiles', ''),
                           record.metadata.get('topic_type_hash', ''), None)
                elif isinstance(record, Message) and record.channel_id in channels:
                    yield channels[record.channel_id], '', '', '', record.log_time
        except Exception:  # noqa: BLE001 - a file cut short ends where it ends
            return
