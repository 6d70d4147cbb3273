"""Crash safety of the recorder's files: created exclusively, started and ended ``fsync``-ed.

A file starts with its metadata records written and ``fsync``-ed (with its folder), so it
exists on the disk before the first message; it ends with the end record, its summary and
index, and an ``fsync``. Between, the recorder flushes every chunk (:meth:`Writer.flush`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import os
from pathlib import Path

from recorder_node.settings import RecorderSettings
from road2track_core.io import Writer
from road2track_core.io.files import fsync_dir


def open_file(path: Path, settings: RecorderSettings,
              take_records: Callable[[], Mapping[str, Mapping[str, str]]]) -> Writer:
    """Create ``path`` (never over an existing file) with its metadata records, on the disk.

    :param take_records: called once the file exists; returns ``{name: record}`` to start it
        with.

    :raises OSError: it cannot be created or written (``FileExistsError``, a full disk).
    """
    writer = Writer(path, chunk_size=settings.chunk_size_bytes,
                    compression=settings.compression, exclusive=True)
    for name, data in take_records().items():
        writer.add_metadata(name, data)
    writer.flush(fsync=settings.fsync)
    fsync_dir(path.parent)
    return writer


def finish_file(writer: Writer, end_name: str, end_record: Mapping[str, str],
                fsync: bool) -> None:
    """Write the end record ``end_name``, finish ``writer``'s file (index) and ``fsync`` it.

    :raises OSError: it cannot be written (a full disk).
    """
    writer.add_metadata(end_name, dict(end_record))
    writer.close()
    if fsync:
        with open(writer.path, 'rb') as f:
            os.fsync(f.fileno())


class Unflushed:
    """The messages written into the open chunk since the last flush: not on the disk yet.

    A failed write loses them (the recorder then counts them as dropped); a flush or a
    finished file puts them on the disk (:meth:`clear`).
    """

    def __init__(self) -> None:
        self.count = 0
        self.per_topic: dict[str, int] = {}

    def add(self, per_topic: Mapping[str, int]) -> None:
        """Count ``{topic: messages}`` just written."""
        for topic, n in per_topic.items():
            self.per_topic[topic] = self.per_topic.get(topic, 0) + n
        self.count += sum(per_topic.values())

    def clear(self) -> None:
        """They reached the disk (or were counted as lost)."""
        self.count = 0
        self.per_topic = {}

    def on_disk(self, totals: Mapping[str, int]) -> dict[str, int]:
        """Return ``totals`` ``{topic: messages written}`` less those not on the disk yet."""
        counts = dict(totals)
        for topic, n in self.per_topic.items():
            counts[topic] = counts.get(topic, 0) - n
        return counts
