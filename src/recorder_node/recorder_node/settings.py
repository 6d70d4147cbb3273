"""The recorder's settings: where and how it writes, and which topics it records (no rclpy).

:data:`SETTINGS_PARAMS` is the one place of the recorder's parameter names, defaults, ranges and
descriptions (the node declares them, :class:`RecorderSettings` checks them).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import datetime as _dt
import os
from pathlib import Path
import re

from recorder_node.errors import ConfigError
from road2track_core import Param, check_fields


def default_output_path(folder: str | os.PathLike = 'recordings') -> Path:
    """Return the bag directory ``folder/road2track_YYYYmmdd_HHMMSS`` for the UTC time now."""
    stamp = _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')
    return Path(folder) / f'road2track_{stamp}'


def is_bag_output(path: str | os.PathLike) -> bool:
    """Return True if ``path`` names a rosbag2 bag directory (not a loose ``.mcap`` file)."""
    return Path(path).suffix.lower() != '.mcap'


def split_path(path: str | os.PathLike, index: int) -> Path:
    """Return the name of split file ``index`` of ``path``: ``run.mcap`` -> ``run_003.mcap``."""
    p = Path(path)
    suffix = p.suffix or '.mcap'
    return p.with_name(f'{p.stem if p.suffix else p.name}_{index:03d}{suffix}')


#: The recorder's parameters that set :class:`RecorderSettings` fields: the one place of their
#: names, defaults, ranges and descriptions (the node declares them, the settings check them).
SETTINGS_PARAMS = (
    Param('storage.compression', 'zstd', 'Chunk compression: zstd, lz4 or none.',
          read_only=True, field='compression'),
    Param('storage.chunk_interval_s', 0.5, 'The open chunk is written and fsync-ed at least '
          'this often; the most a crash or power loss can lose [s].', read_only=True,
          min_value=0.05, max_value=1.0, field='chunk_interval_s'),
    Param('storage.chunk_size_bytes', 4 * 1024 * 1024, 'A chunk is also written when it grows '
          'beyond this [bytes].', read_only=True, min_value=4096, max_value=1 << 30,
          field='chunk_size_bytes'),
    Param('storage.fsync', True, 'fsync every chunk (only a throw-away disk may turn it off).',
          read_only=True, field='fsync'),
    Param('storage.max_bag_size_bytes', 0, 'Split to a new file beyond this size [bytes] '
          '(0 = never, else at least 65536).', read_only=True, min_value=0, max_value=1 << 50,
          field='max_file_bytes'),
    Param('storage.max_bag_duration_s', 0.0, 'Split to a new file after this long [s] '
          '(0 = never, else at least 1).', read_only=True, min_value=0.0, max_value=1e7,
          field='max_file_duration_s'),
    Param('queue.warn_messages', 20_000, 'Report back-pressure when this many messages wait '
          'to be written [messages].', read_only=True, min_value=1, max_value=100_000_000,
          field='queue_warn_messages'),
    Param('queue.max_messages', 2_000_000, 'Beyond this many waiting messages new ones are '
          'dropped (counted and reported) rather than exhausting the memory [messages] (at '
          'least queue.warn_messages).', read_only=True, min_value=1, max_value=100_000_000,
          field='queue_max_messages'),
)


@dataclass(frozen=True)
class RecorderSettings:
    """How and where the recorder writes.

    :param output: bag directory to write (``run`` -> ``run/metadata.yaml``,
        ``run/run_0.mcap``, ``run/run_1.mcap``, ...), or, ending in ``.mcap``, a loose MCAP
        file (with splitting ``run.mcap`` becomes ``run_000.mcap``, ``run_001.mcap``, ...).
    :param compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
    :param chunk_interval_s: the open chunk is closed and ``fsync``-ed at least this often [s];
        the most a crash can lose (0.05-1.0).
    :param chunk_size_bytes: a chunk is also closed when it grows beyond this [bytes].
    :param fsync: ``fsync`` after every chunk (turn off only on a throw-away disk).
    :param max_file_bytes: split to a new file beyond this size [bytes]; 0 = never.
    :param max_file_duration_s: split to a new file after this much recording time [s];
        0 = never.
    :param queue_warn_messages: report back-pressure when this many messages wait.
    :param queue_max_messages: beyond this many waiting messages new ones are dropped (and
        counted, and reported) instead of exhausting the memory.
    :param disk_retry_s: after a full disk, try a new file this often [s].
    :param metadata_interval_s: a bag's ``metadata.yaml`` is rewritten after a flush at most
        this often [s] (and whenever a file starts or ends).
    """

    output: str
    compression: str = 'zstd'
    chunk_interval_s: float = 0.5
    chunk_size_bytes: int = 4 * 1024 * 1024
    fsync: bool = True
    max_file_bytes: int = 0
    max_file_duration_s: float = 0.0
    queue_warn_messages: int = 20_000
    queue_max_messages: int = 2_000_000
    disk_retry_s: float = 5.0
    metadata_interval_s: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, SETTINGS_PARAMS, ConfigError)  # the ranges; relations follow
        if not str(self.output):
            raise ConfigError('output: expected a bag directory or an MCAP file path, got an '
                              'empty string')
        if is_bag_output(self.output) and Path(self.output).exists() and any(
                Path(self.output).iterdir()):
            raise ConfigError(f'output: the bag directory {self.output} exists and is not '
                              'empty; pick a new one')
        if not is_bag_output(self.output):
            for p in (Path(self.output), split_path(self.output, 0)):
                if p.exists() or p.is_symlink():
                    raise ConfigError(f'output: {p} exists; pick a new file name (a recording '
                                      'never overwrites a file)')
        if self.metadata_interval_s <= 0:
            raise ConfigError(
                f'metadata_interval_s: expected > 0 s, got {self.metadata_interval_s}')
        if self.compression not in ('zstd', 'lz4', 'none'):
            raise ConfigError(
                f'compression: expected zstd, lz4 or none, got {self.compression!r}')
        if 0 < self.max_file_bytes < 64 * 1024:
            raise ConfigError('max_file_bytes: expected 0 (no split) or >= 65536 bytes, got '
                              f'{self.max_file_bytes}')
        if 0 < self.max_file_duration_s < 1.0:
            raise ConfigError('max_file_duration_s: expected 0 (no split) or >= 1 s, got '
                              f'{self.max_file_duration_s}')
        if self.queue_max_messages < self.queue_warn_messages:
            raise ConfigError(
                f'queue_max_messages: expected >= queue_warn_messages '
                f'({self.queue_warn_messages}), got {self.queue_max_messages}')
        if self.disk_retry_s <= 0:
            raise ConfigError(f'disk_retry_s: expected > 0 s, got {self.disk_retry_s}')

    @property
    def splitting(self) -> bool:
        """True if the recording is split into numbered files."""
        return self.max_file_bytes > 0 or self.max_file_duration_s > 0

    @property
    def is_bag(self) -> bool:
        """True if the output is a rosbag2 bag directory."""
        return is_bag_output(self.output)


def topic_matches(topic: str, include: Iterable[str], exclude: Iterable[str]) -> bool:
    """Return True if ``topic`` is to be recorded.

    ``include`` (empty = every topic) and ``exclude`` hold topic names, compared with and
    without the leading ``/``, or regular expressions in ``re:<pattern>`` form.
    """
    def match(pattern: str) -> bool:
        if pattern.startswith('re:'):
            return re.fullmatch(pattern[3:], topic) is not None
        return pattern.lstrip('/') == topic.lstrip('/')

    include = list(include)
    if include and not any(match(p) for p in include):
        return False
    return not any(match(p) for p in exclude)
