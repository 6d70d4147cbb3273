"""The recorder's split policy: the name of each file, and when the next one starts (no rclpy)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from recorder_node.settings import RecorderSettings, split_path
from road2track_core.io import bag

#: Messages between two looks at the file size while writing a batch (a size split is due)
SPLIT_CHECK = 128


class SplitPolicy:
    """Where file ``index`` of a recording goes, and whether the open file is full.

    :param settings: the recorder's (``output``, ``max_file_bytes``, ``max_file_duration_s``).
    :param clock_ns: the wall clock the file duration is measured with.
    """

    def __init__(self, settings: RecorderSettings, clock_ns: Callable[[], int]) -> None:
        self.settings = settings
        self._clock_ns = clock_ns

    def path_for(self, index: int) -> Path:
        """Return the path of file ``index``: a bag's ``<bag>_<i>.mcap``, or a numbered split."""
        s = self.settings
        if s.is_bag:
            return Path(s.output) / bag.file_name(s.output, index)
        if s.splitting:
            return split_path(s.output, index)
        if index == 0:
            return Path(s.output)
        # a retry after a full disk without splitting: a numbered continuation file
        return split_path(s.output, index)

    def due(self, bytes_written: int, started_ns: int) -> bool:
        """Return True if the open file (``bytes_written``, opened at ``started_ns``) is full."""
        s = self.settings
        if not s.splitting:
            return False
        too_big = s.max_file_bytes and bytes_written >= s.max_file_bytes
        too_long = (s.max_file_duration_s
                    and self._clock_ns() - started_ns >= s.max_file_duration_s * 1e9)
        return bool(too_big or too_long)

    @property
    def batch_limit_bytes(self) -> int:
        """File size at which a batch stops early for a split (0: never); see SPLIT_CHECK."""
        return self.settings.max_file_bytes if self.settings.splitting else 0
