"""The simulation's clock source: ``/clock`` at a rate factor, in lock-step with the loop.

All behaviour is in :mod:`vehicle_sim_node.sim_clock`. The node publishes
``rosgraph_msgs/Clock`` on ``/clock`` from a thread paced by the machine's monotonic clock (it
is the one node that runs on the wall clock), and hears the participants' progress on
``sim/progress`` (``std_msgs/Header``: ``frame_id`` the participant, ``stamp`` done up to).
Every other node of the simulated graph runs with ``use_sim_time:=true``.

While the clock waits, the current time is re-published every ``clock.republish_s`` (or, once
every participant has been heard from, every two usual step times when that is longer: see
:meth:`LockStepClock.republish_after`), so a node that starts late, or lost a (best-effort)
``/clock`` sample, gets it.
"""

from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from road2track_ros import check_ranges, declare_all, qos
from road2track_ros.clock import CLOCK, SIM_PROGRESS, parse_progress, to_ns, uses_sim_time
from road2track_ros.node_main import run_node
from vehicle_sim_node.sim_clock import (
    CLOCK_PARAMS,
    ClockConfigError,
    ClockSettings,
    LockStepClock,
    Participant,
)

#: After this long waiting at one step [wall s], the clock says whom it waits for.
STALL_WARN_S = 10.0

PARAMS = list(CLOCK_PARAMS)  # vehicle_sim_node.sim_clock: ClockSettings checks them


class ClockNode(Node):
    """Publish ``/clock`` (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('sim_clock')
        v = declare_all(self, PARAMS)
        self.add_on_set_parameters_callback(
            lambda changes: check_ranges({p.name: p for p in PARAMS}, changes))
        if uses_sim_time(self):
            raise ClockConfigError('use_sim_time: the clock source runs on the wall clock '
                                   '(it publishes /clock); do not set use_sim_time for it')
        start = v['clock.start_s']
        self.core = LockStepClock(ClockSettings(
            speed=v['clock.speed'], step_s=v['clock.step_s'],
            start_s=time.time() if start < 0 else start,
            participants=tuple(Participant.parse(p) for p in v['lockstep.participants'])))
        self._republish_s = v['clock.republish_s']
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._pub = self.create_publisher(Clock, CLOCK, qos.STATUS)
        self.create_subscription(Header, SIM_PROGRESS, self._on_progress, qos.STREAM)
        self._thread = threading.Thread(target=self._loop, name='sim-clock', daemon=True)
        self._thread.start()
        s = self.core.settings
        who = ', '.join(p.name + (f' (lag {p.lag_s:g} s)' if p.lag_s else '')
                        for p in s.participants) or 'nobody'
        pace = 'unlimited' if s.speed == 0 else f'{s.speed:g}x'
        self.get_logger().info(f'/clock from {self.core.now_s:.3f} s in steps of {s.step_s:g} '
                               f's at {pace} speed, lock-step with {who}')

    def _on_progress(self, msg: Header) -> None:
        with self._cond:
            self.core.report(parse_progress(msg.frame_id)[0], to_ns(msg.stamp))
            self._cond.notify()

    def _publish(self) -> None:
        m = Clock()
        m.clock.sec, m.clock.nanosec = divmod(self.core.now_ns, 1_000_000_000)
        try:
            self._pub.publish(m)
        except Exception:  # noqa: BLE001 - only while the context is shutting down
            if self.context.ok():
                raise

    def _loop(self) -> None:
        core = self.core
        self._publish()
        last_pub = time.monotonic()
        stalled = False
        stalled_since, told = 0.0, False
        while not self._stop.is_set():
            delay = core.wall_delay()  # the rate factor first, then the participants
            if delay > 0:
                self._stop.wait(delay)
                continue
            with self._cond:
                if core.waiting_for():
                    if not stalled:
                        stalled, stalled_since, told = True, time.monotonic(), False
                        core.note_stall()
                    elif not told and time.monotonic() - stalled_since >= STALL_WARN_S:
                        told = True
                        self._warn_stall()
                    every = core.republish_after(self._republish_s)
                    self._cond.wait(max(0.0, every - (time.monotonic() - last_pub)))
                    if core.waiting_for() and time.monotonic() - last_pub >= every:
                        self._publish()
                        last_pub = time.monotonic()
                    continue
                core.try_advance()
            stalled = False
            self._publish()
            last_pub = time.monotonic()

    def _warn_stall(self) -> None:
        """Say once per step, after :data:`STALL_WARN_S`, whom the clock is waiting for."""
        core = self.core
        heard = ', '.join(f'{n} at {core.progress_ns[n] / 1e9:.3f} s'
                          for n in sorted(core.progress_ns)) or 'nobody'
        self.get_logger().warn(
            f'/clock waits at {core.now_s:.3f} s for {", ".join(core.waiting_for())} '
            f'(no progress this far after {STALL_WARN_S:g} s; heard: {heard})')

    def close(self) -> None:
        """Stop publishing (called by run_node on shutdown)."""
        self._stop.set()
        with self._cond:
            self._cond.notify()
        self._thread.join(2)
        self.get_logger().info(
            f'/clock stopped at {self.core.now_s:.3f} s after {self.core.steps} steps '
            f'({self.core.stalls} waited for a participant), '
            f'{self.core.speed_achieved():.2f}x real time')


def main(args: list[str] | None = None) -> int:
    """Run the node (``ros2 run vehicle_sim_node clock_node``)."""
    return run_node(ClockNode, args, node_name='sim_clock')


if __name__ == '__main__':
    raise SystemExit(main())
