"""Is the MISC logger alive? The bridge's interlock with the participant's stop rule (no ROS).

The MISC logger (``misc_logger_node``) owns the stop rule of a participant run: a rating of
MISC >= 6, or the participant's stop key, ends the run with an ``abort``, which the bridge turns
into a stop request.  A logger that never started, died or hangs cannot send that abort, so the
bridge must not drive while it is silent: the logger publishes a heartbeat on
``misc/heartbeat`` (``road2track_interfaces/SessionInfo``, every 0.2 s from a timer on the
executor of its session loop) and :class:`MiscWatch` says whether
the last one is recent enough (``engage.misc_timeout_s``).

Why a heartbeat and not node presence in the ROS graph: a node stays in the graph while its
process hangs (a blocked file write, a stalled executor: no rating is processed, no abort sent),
and after a ``kill -9`` or a power cut of its terminal it stays there until the DDS participant
lease runs out (Fast DDS: 20 s).  A heartbeat comes from the loop that applies the stop rule, so
its silence means exactly "nobody applies the stop rule"; and it is recorded with the run (the
bag shows the logger was alive).

Liveness is a matter of wall-clock time, in simulated time too: the logger beats on a steady
timer and :class:`MiscWatch` measures on the monotonic clock, so a paused or fast ``/clock``
neither kills the logger nor hides a stalled one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time

from road2track_core import Level, Param, Status

#: ``engage.require_misc_logger``: the interlock on or off (sets ``require_misc_logger``).
REQUIRE_PARAM = Param(
    'engage.require_misc_logger', True, 'engage only while the MISC logger (the participant '
    'stop rule, MISC >= 6) beats on misc/heartbeat; its silence after engaging stops the '
    'vehicle (false: simulations and bus tests without a logger, never a participant run)',
    True, field='require_misc_logger')
#: ``engage.misc_timeout_s``: heartbeat silence that counts as the logger lost.
TIMEOUT_PARAM = Param(
    'engage.misc_timeout_s', 2.0, 'misc/heartbeat silence that counts as the MISC logger '
    'lost [s] (it beats every 0.2 s)', True, 0.5, 30.0, field='misc_timeout_s')


@dataclass
class MiscWatch:
    """The last heartbeat of the MISC logger and what it means for engaging.

    :param required: without a live logger the vehicle is not engaged (and is stopped).
    :param timeout_s: a heartbeat older than this is no live logger [s].
    :param clock: the time [s] of heartbeats and checks: monotonic (a simulation's may differ).
    """

    required: bool
    timeout_s: float
    clock: Callable[[], float] = field(default=time.monotonic, repr=False)
    last_s: float = -math.inf
    run_id: str = ''
    run_state: str = ''
    beats: int = 0
    losses: int = 0
    #: what :meth:`check` found last ('' = fine) and whether the logger was alive then
    problem: str = ''
    was_alive: bool = False

    def beat(self, run_id: str = '', run_state: str = '') -> bool:
        """Take one heartbeat; return True if the logger was not alive before it."""
        now = self.clock()
        was_alive = self.alive(now)
        self.last_s, self.run_id, self.run_state = now, run_id, run_state
        self.beats += 1
        return not was_alive

    def alive(self, now: float) -> bool:
        """True if the last heartbeat is at most ``timeout_s`` old."""
        return now - self.last_s <= self.timeout_s

    def check(self) -> str:
        """Return why the vehicle may not be driven ('' if it may); kept as :attr:`problem`."""
        now = self.clock()
        self.was_alive = self.alive(now)
        if not self.required or self.was_alive:
            problem = ''
        elif self.beats == 0:
            problem = 'no MISC logger heard on misc/heartbeat yet (start misc_logger_node)'
        else:
            problem = (f'the MISC logger is silent: no misc/heartbeat for '
                       f'{now - self.last_s:.1f} s (> {self.timeout_s:g} s)')
        if problem and not self.problem and self.beats:
            self.losses += 1
        self.problem = problem
        return problem

    def status(self, engaged_before: bool) -> Status:
        """``can_bridge: misc logger`` from the last :meth:`check`.

        :param engaged_before: the vehicle was engaged in this run (a loss then stopped it).
        """
        if not self.required:
            lvl, text = Level.WARN, ('not required (engage.require_misc_logger false): nothing '
                                     'stops the vehicle on MISC >= 6')
        elif self.problem:
            lvl = Level.ERROR if engaged_before or self.beats else Level.WARN
            text = f'{self.problem}; the vehicle is not driven'
        else:
            lvl, text = Level.OK, f'alive: run {self.run_id or "?"} ({self.run_state or "-"})'
        return Status('can_bridge: misc logger', lvl, text, {
            'required': str(self.required), 'alive': str(self.was_alive),
            'run_id': self.run_id, 'run_state': self.run_state, 'heartbeats': str(self.beats),
            'losses': str(self.losses), 'timeout_s': f'{self.timeout_s:g}'})
