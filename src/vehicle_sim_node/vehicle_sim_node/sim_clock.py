"""Simulated time for the closed loop (no ROS): a rate factor and a lock-step.

:class:`LockStepClock` advances simulated time in steps of ``step_s``. It advances from ``t``
to ``t + step_s`` only when

- every participant has reported that it processed simulated time up to at least
  ``t - lag_s`` (its allowed lag; 0 for the simulated vehicle and the CAN bridge, so neither
  ever falls more than one step behind), and
- at least ``step_s / speed`` of wall time has passed since the last step (``speed`` 0: no
  wall-time limit, as fast as the slowest participant).

So the drive does not depend on the machine's speed: a slow machine pauses the clock, it never
makes a node miss a step. ``clock_node`` publishes :attr:`LockStepClock.now_ns` on ``/clock``.

While it waits, the node re-publishes the current time (a late joiner, a lost best-effort
sample) after :meth:`LockStepClock.republish_after`: the configured period, or twice the
participants' usual step time when that is longer. On a slow machine (the qemu guest: a step
takes ~0.7 s of wall time) a fixed 0.25 s period re-published every step two or three times,
and every repeat costs each participant a callback and a repeated report.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
import math
import statistics
import time

from road2track_core import Param, check_fields
from vehicle_sim_node.errors import ClockConfigError, Error  # noqa: F401 - the package's tree

#: ``sim_clock``'s parameters: the one place of their names, defaults, ranges and descriptions
#: (the node declares them; :class:`ClockSettings` checks the rows with a ``field``, whose
#: defaults are the dataclass's: ``test_sim_clock.py`` checks it).
CLOCK_PARAMS = (
    Param('clock.speed', 1.0, 'rate factor: simulated s per wall s (1 real time, 8 eight '
          'times faster, 0.25 slower; 0 as fast as the participants allow)', True, 0.0, 1000.0,
          field='speed'),
    Param('clock.step_s', 0.02, 'simulated time per /clock step [s] (the vehicle bus period)',
          True, 1e-4, 1.0, field='step_s'),
    Param('clock.start_s', -1.0, 'simulated time at start [s since the epoch]; -1: the '
          "machine's time at start", True),
    Param('clock.republish_s', 0.25, 'while waiting, re-publish the current time this often '
          '[wall s]', True, 0.01, 10.0),
    Param('lockstep.participants', ['vehicle_sim_node', 'can_bridge_node', 'mpc_planner:0.3'],
          'nodes the clock waits for: name (at most one step behind) or name:lag_s', True),
)


@dataclass(frozen=True)
class Participant:
    """A node the clock waits for.

    :param name: the name it reports under (its node name).
    :param lag_s: how far behind the clock it may be [s] (0: at most one step).
    """

    name: str
    lag_s: float = 0.0

    @classmethod
    def parse(cls, text: str) -> Participant:
        """Parse ``name`` or ``name:lag_s`` (e.g. ``mpc_planner:0.3``).

        :raises ClockConfigError: empty name or a lag that is not a number >= 0.
        """
        name, _, lag = text.strip().partition(':')
        if not name:
            raise ClockConfigError(f'lockstep participant: expected name or name:lag_s, '
                                   f'got {text!r}')
        try:
            lag_s = float(lag) if lag else 0.0
        except ValueError:
            lag_s = math.nan
        if not (math.isfinite(lag_s) and lag_s >= 0):
            raise ClockConfigError(f'lockstep participant {name}: expected a lag >= 0 s after '
                                   f'the colon, got {lag!r}')
        return cls(name, lag_s)


@dataclass(frozen=True)
class ClockSettings:
    """How simulated time runs.

    :param speed: rate factor (simulated s per wall s); 0: as fast as the participants allow.
    :param step_s: simulated time per ``/clock`` step [s] (the vehicle bus period).
    :param start_s: simulated time of the first step [s since the epoch].
    :param participants: the nodes the clock waits for.
    """

    speed: float = 1.0
    step_s: float = 0.02
    start_s: float = 0.0
    participants: tuple[Participant, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        check_fields(self, CLOCK_PARAMS, ClockConfigError)  # speed, step_s
        # clock.start_s's -1 (now) is the node's to resolve: here a time >= 0
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ClockConfigError(f'clock.start_s: expected >= 0 s, got {self.start_s}')
        names = [p.name for p in self.participants]
        if len(set(names)) != len(names):
            raise ClockConfigError(f'lockstep participants: a name appears twice in {names}')


#: steps whose wall time :meth:`LockStepClock.republish_after` looks at
RECENT_STEPS = 9


class LockStepClock:
    """See the module docstring.

    :param settings: the clock's settings.
    :param wall: the wall clock that paces the steps (``time.monotonic``).
    """

    def __init__(self, settings: ClockSettings,
                 wall: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings
        self._wall = wall
        self._step_ns = int(round(settings.step_s * 1e9))
        self.now_ns = int(round(settings.start_s * 1e9))
        self.start_ns = self.now_ns
        self._lag_ns = {p.name: int(round(p.lag_s * 1e9)) for p in settings.participants}
        #: participant -> last simulated time it reported done [ns] (absent: not heard yet)
        self.progress_ns: dict[str, int] = {}
        self.steps = 0
        #: steps at which the clock had to wait for a participant
        self.stalls = 0
        self._last_step_wall: float | None = None
        self._started_wall: float | None = None
        self._started_ns = self.now_ns
        #: wall time the participants took for the recent steps, /clock to the last report [s]
        self._step_walls: deque[float] = deque(maxlen=RECENT_STEPS)
        self._step_done = True

    @property
    def now_s(self) -> float:
        """The simulated time [s]."""
        return self.now_ns * 1e-9

    def report(self, name: str, t_ns: int) -> None:
        """Record that ``name`` has processed simulated time up to ``t_ns`` (never goes back)."""
        if name in self._lag_ns:
            self.progress_ns[name] = max(t_ns, self.progress_ns.get(name, t_ns))
            if not self._step_done and not self.waiting_for():
                # the participants' wall time for this step (from its /clock to the last report)
                self._step_done = True
                self._step_walls.append(self._wall() - self._last_step_wall)

    def waiting_for(self) -> list[str]:
        """Return the participants the next step waits for (not heard from, or behind)."""
        return [n for n, lag in self._lag_ns.items()
                if self.progress_ns.get(n, -1) < self.now_ns - lag]

    def wall_delay(self) -> float:
        """Return the wall time until the rate factor allows the next step [s] (0: now)."""
        if self.settings.speed == 0 or self._last_step_wall is None:
            return 0.0
        due = self._last_step_wall + self.settings.step_s / self.settings.speed
        return max(0.0, due - self._wall())

    def try_advance(self) -> bool:
        """Advance one step if every participant and the rate factor allow it.

        :returns: True if the clock advanced.
        """
        if self.waiting_for() or self.wall_delay() > 0:
            return False
        now = self._wall()
        self._last_step_wall = now
        self._step_done = False
        self.now_ns += self._step_ns
        self.steps += 1
        if self._started_wall is None:
            self._started_wall, self._started_ns = now, self.now_ns
        return True

    def republish_after(self, period_s: float) -> float:
        """Return how long to wait before re-publishing the same time [wall s].

        ``period_s`` until every participant has been heard from (start-up, a late joiner);
        then the longer of ``period_s`` and twice the median wall time of the recent steps, so
        a participant that is merely slow is not sent the same time again and again.
        """
        if len(self.progress_ns) < len(self._lag_ns) or not self._step_walls:
            return period_s
        return max(period_s, 2.0 * statistics.median(self._step_walls))

    def note_stall(self) -> None:
        """Count a step at which the clock waited for a participant."""
        self.stalls += 1

    def speed_achieved(self) -> float:
        """Return simulated seconds per wall second after the first step (0 before it)."""
        if self._started_wall is None:
            return 0.0
        wall = self._wall() - self._started_wall
        return (self.now_ns - self._started_ns) * 1e-9 / wall if wall > 0 else 0.0
