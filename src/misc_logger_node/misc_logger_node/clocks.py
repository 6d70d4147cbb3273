"""The MISC session's clocks: the sources, and the watch that keeps run time sound (no rclpy).

Run time and prompts follow a **monotonic** clock, stamps the wall clock. :class:`ClockWatch`
holds the monotonic reading steady when a broken source goes back, and reports a wall-clock
step (NTP, daylight saving, a manual set) or a stall (ticks too far apart) as a notice.
"""

from collections.abc import Callable
import time
from typing import Any, Protocol

from road2track_core import EventLevel


class Clock(Protocol):
    """Where the session gets its time from."""

    def monotonic(self) -> float:
        """Return seconds on a clock that never jumps (run time, prompts)."""

    def time(self) -> float:
        """Return wall-clock seconds since the epoch (stamps, file names)."""


class SystemClock:
    """The machine's clocks (``time.monotonic`` and ``time.time``)."""

    def monotonic(self) -> float:
        """Return ``time.monotonic()``."""
        return time.monotonic()

    def time(self) -> float:
        """Return ``time.time()``."""
        return time.time()


class NodeClock:
    """One injected clock for both readings: the ROS node's clock in simulated time.

    With ``use_sim_time`` the node hands the session its ROS clock (``/clock``): run time,
    prompts and stamps then all follow simulated time, which never jumps back.

    :param now: zero-argument clock [s].
    """

    def __init__(self, now: Callable[[], float]) -> None:
        self._now = now

    def monotonic(self) -> float:
        """Return the injected clock."""
        return self._now()

    def time(self) -> float:
        """Return the injected clock."""
        return self._now()


class FakeClock:
    """A clock for tests and simulations: advances only when told to."""

    def __init__(self, wall_start: float = 1.8e9, mono_start: float = 1000.0) -> None:
        self._mono = float(mono_start)
        self._wall = float(wall_start)

    def monotonic(self) -> float:
        """Return the fake monotonic time."""
        return self._mono

    def time(self) -> float:
        """Return the fake wall time."""
        return self._wall

    def advance(self, dt_s: float) -> None:
        """Move both clocks forward by ``dt_s``."""
        if dt_s < 0:
            raise ValueError(f'advance: expected dt_s >= 0, got {dt_s}')
        self._mono += dt_s
        self._wall += dt_s

    def jump_wall(self, dt_s: float) -> None:
        """Step only the wall clock (an NTP correction, a manual clock set)."""
        self._wall += dt_s

    def step_monotonic(self, dt_s: float) -> None:
        """Step only the monotonic clock (negative: a broken clock source)."""
        self._mono += dt_s


class ClockWatch:
    """A monotonic reading that never goes back, and notices of clock trouble.

    :param clock: the time source.
    :param jump_threshold_s: a wall-clock step larger than this is reported [s].
    :param stall_threshold_s: readings further apart than this (while running) are a stall [s].
    :param notice: ``notice(level, text)`` reports a problem (the session's notice).
    """

    def __init__(self, clock: Clock, jump_threshold_s: float, stall_threshold_s: float,
                 notice: Callable[[EventLevel, str], Any]) -> None:
        self.clock = clock
        self.jump_threshold_s = jump_threshold_s
        self.stall_threshold_s = stall_threshold_s
        self._notice = notice
        self._last_mono: float | None = None
        self._mono_went_back = False
        self._wall_offset: float | None = None

    def mono(self) -> float:
        """Return a monotonic time that never goes back (reports a clock that does)."""
        m = self.clock.monotonic()
        if self._last_mono is not None and m < self._last_mono:
            if not self._mono_went_back:
                self._mono_went_back = True
                self._notice(EventLevel.WARNING,
                             f'monotonic clock went back by {self._last_mono - m:.3f} s; '
                             'holding run time until it catches up')
            return self._last_mono
        self._mono_went_back = False
        self._last_mono = m
        return m

    def check(self, running: Callable[[], bool]) -> None:
        """Report a wall-clock step, or a stall while ``running()`` (ticks too far apart)."""
        last = self._last_mono
        m = self.mono()
        wall = self.clock.time()
        offset = wall - m
        if self._wall_offset is not None:
            jump = offset - self._wall_offset
            if abs(jump) > self.jump_threshold_s:
                self._notice(EventLevel.WARNING,
                             f'wall clock jumped by {jump:+.1f} s; run time and prompts '
                             'follow the monotonic clock, stamps the wall clock')
                self._wall_offset = offset
        else:
            self._wall_offset = offset
        if running() and last is not None and m - last > self.stall_threshold_s:
            self._notice(EventLevel.WARNING, f'no update for {m - last:.1f} s (process stalled or '
                                             'machine suspended); late prompts follow')
