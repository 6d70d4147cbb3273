"""The bag's ``metadata.yaml``, kept current while recording (no rclpy).

One entry per MCAP file of the bag (name, first and last log time, messages); the file is
rewritten atomically (:func:`road2track_core.io.bag.write_metadata`) with what has reached the
disk, so a ``kill -9`` leaves a bag whose ``metadata.yaml`` names every file.
"""

from __future__ import annotations

import time
from typing import Any

from recorder_node.settings import RecorderSettings
from road2track_core.io import bag


class BagIndex:
    """The files and counts of a bag, and when its ``metadata.yaml`` was last written.

    Inactive (nothing written) unless the output is a bag directory.
    """

    def __init__(self, settings: RecorderSettings) -> None:
        self.settings = settings
        #: per file: name, first / last log time, messages
        self.files: list[dict[str, Any]] = []
        self._written_at_open = 0
        self._batch_times: tuple[int, int] | None = None
        self._last_written = 0.0

    @property
    def active(self) -> bool:
        """True if there is a bag ``metadata.yaml`` to keep (a bag output with a file)."""
        return self.settings.is_bag and bool(self.files)

    def file_opened(self, name: str, written: int) -> None:
        """Note a new file ``name``, opened when ``written`` messages had been written."""
        self._written_at_open = written
        if self.settings.is_bag:
            self.files.append({'path': name, 'start_ns': None, 'end_ns': None,
                               'message_count': 0})

    def note_batch(self, lo: int, hi: int) -> None:
        """Note that messages with log times ``lo``..``hi`` [ns] were written."""
        bt = self._batch_times
        self._batch_times = (lo, hi) if bt is None else (min(bt[0], lo), max(bt[1], hi))

    def due(self, now: float) -> bool:
        """True if ``metadata_interval_s`` passed since the last write (monotonic ``now``)."""
        return now - self._last_written >= self.settings.metadata_interval_s

    def write(self, written: int, counts: dict[str, int], channels: dict[str, tuple[str, str]],
              type_hashes: dict[str, str]) -> str:
        """Rewrite ``metadata.yaml``: ``written`` messages on the disk, ``counts`` per topic.

        :param channels: ``{topic: (type, offered QoS YAML)}``.
        :returns: '' or the error met (the recording goes on; the last file stays valid).
        """
        current = self.files[-1]  # the file being written (or just finished)
        current['message_count'] = written - self._written_at_open
        if self._batch_times is not None:
            lo, hi = self._batch_times
            current['start_ns'] = lo if current['start_ns'] is None else min(
                current['start_ns'], lo)
            current['end_ns'] = hi if current['end_ns'] is None else max(current['end_ns'], hi)
            self._batch_times = None
        topics = [bag.topic_entry(t, ty, q, counts.get(t, 0), type_hashes.get(t, ''))
                  for t, (ty, q) in channels.items()]
        error = ''
        try:
            bag.write_metadata(self.settings.output, bag.bag_information(self.files, topics),
                               fsync=self.settings.fsync)
        except OSError as e:
            error = f'cannot write {self.settings.output}/metadata.yaml: {e}'
        self._last_written = time.monotonic()
        return error
