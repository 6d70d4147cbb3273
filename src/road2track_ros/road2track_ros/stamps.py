"""Conversions between seconds (float) and ``builtin_interfaces/Time``."""

from builtin_interfaces.msg import Time


def to_stamp(seconds: float) -> Time:
    """Return a ``Time`` for ``seconds`` since the epoch (or since any origin)."""
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_stamp(stamp: Time) -> float:
    """Return ``stamp`` as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9
