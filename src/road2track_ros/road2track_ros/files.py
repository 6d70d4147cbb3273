"""Durable file helpers shared by the recorder and the MISC logger (no rclpy)."""

import os
from pathlib import Path


def fsync_dir(folder: str | os.PathLike) -> None:
    """Make new directory entries in ``folder`` durable (POSIX); ignore where unsupported."""
    try:
        fd = os.open(Path(folder), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
