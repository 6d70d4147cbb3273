"""The bridge in simulated time: lock-step behind the simulated vehicle (no rclpy import).

With ``use_sim_time`` the bridge does not run its receive thread. On every step the simulated
vehicle reports on ``sim/progress`` (it has read the bridge's frames, stepped and sent its own),
the bridge handles the frames waiting on the bus with :meth:`BridgeCore.poll`, streams with
:meth:`BridgeCore.tick` when a cycle of ``stream.rate_hz`` is due (both at that step's time),
and reports the step itself; ``clock_node`` advances ``/clock`` only then. Every time the core
sees is simulated time, so timeouts, streaming and stamps follow ``/clock``.

On the car the bus is the wall clock: :func:`check_sim_time_bus` refuses simulated time on a
SocketCAN interface that is not virtual (vcan) unless allowed explicitly.
"""

from __future__ import annotations

import os
import time
from typing import Any

from can_bridge_node.bridge import BridgeCore
from can_bridge_node.errors import ConfigError
from road2track_core.can import BusSettings, open_bus


def is_virtual_interface(channel: str, sys_net: str = '/sys/class/net') -> bool:
    """True if the network interface ``channel`` is a virtual one (vcan), per sysfs."""
    path = os.path.join(sys_net, channel)
    return os.path.exists(path) and '/devices/virtual/' in os.path.realpath(path)


def check_sim_time_bus(bus: BusSettings, allow_socketcan: bool,
                       sys_net: str = '/sys/class/net') -> None:
    """Refuse simulated time on a real SocketCAN bus (the car's bus runs on the wall clock).

    :raises ConfigError: ``bus.interface`` socketcan on a channel that is not a virtual
        interface, and ``allow_socketcan`` is false.
    """
    if bus.interface != 'socketcan' or allow_socketcan:
        return
    if not is_virtual_interface(bus.channel, sys_net):
        raise ConfigError(
            f'use_sim_time: refused on the SocketCAN interface {bus.channel} (not a virtual '
            'vcan interface): the vehicle bus runs on the wall clock; set '
            'clock.allow_sim_time_on_socketcan:=true to override')


#: Wall time between two looks at the bus while a step's frames are in transit [s]: a step
#: carries 25 bus periods of frames, so a millisecond more per step is nothing, a faster poll
#: only burns the CPU the other nodes need.
FRAME_POLL_S = 0.001


class SimTimeDriver:
    """Drive a :class:`BridgeCore` from the simulated vehicle's progress.

    :param core: the bridge core (not started: this driver attaches the bus).
    :param report: ``(t_ns)`` publishes the bridge's own progress.
    :param after: the participant whose progress triggers a step (the simulated vehicle).
    :param frame_wait_s: wall time to wait for the vehicle's frames of a step to arrive.
    """

    def __init__(self, core: BridgeCore, report: Any, after: str = 'vehicle_sim_node',
                 frame_wait_s: float = 0.2) -> None:
        self.core = core
        self.after = after
        self.active = False
        self.now_s: float | None = None
        self.steps = 0
        #: frames handled in all
        self.received = 0
        self._report = report
        self._frame_wait_s = frame_wait_s
        self._period_ns = int(round(1e9 / core.settings.stream.rate_hz))
        self._next_tick_ns: int | None = None
        self._done_ns: int | None = None

    def attach(self) -> None:
        """Open the bus and hand it to the core (no receive thread).

        :raises TransportError: the bus cannot be opened.
        """
        self.core.attach(open_bus(self.core.settings.bus))

    def on_progress(self, name: str, sent: int | None, t_ns: int) -> None:
        """Handle one step at ``t_ns`` when ``name`` is the vehicle, then report it.

        A ``/clock`` step may span several vehicle steps (``clock.step_s`` larger than the bus
        period): the states decoded in it are then stamped evenly over the step, the last one
        at ``t_ns``, and every streaming cycle due in it runs at its own time.

        :param sent: frames the vehicle has sent in all (None: unknown); the step's frames
            are handled once that many have arrived (or after ``frame_wait_s``).
        """
        if name != self.after:
            return
        if self._done_ns is not None and t_ns <= self._done_ns:
            self._report(self._done_ns)  # a repeat (the clock re-publishes while it waits)
            return
        now = t_ns * 1e-9
        prev = self.now_s
        if prev is None:  # supervision starts now, as after a (re)connect: no silence yet
            self.core.decoder.reset_timeouts(now)
            self.core.decoder.last_rx_time = max(self.core.decoder.last_rx_time, now)
        self.now_s = now
        batch = self._collect(now, first=prev is None, sent=sent)
        span = (now - prev) if prev is not None else 1e-3 * len(batch)
        for i, st in enumerate(batch, 1):
            st.stamp_s = now - span * (len(batch) - i) / len(batch)
            self.core.on_state(st)
        if self.active:
            self._stream_until(t_ns)
        self.steps += 1
        self._done_ns = t_ns
        self._report(t_ns)

    def _collect(self, now: float, first: bool, sent: int | None) -> list:
        """Handle the step's frames at ``now``; return the states decoded (not yet delivered).

        :param first: the first step (frames sent before the bridge listened never arrive:
            take what comes within ``frame_wait_s``, then count from the vehicle's total).
        """
        deliver, batch = self.core.on_state, []
        self.core.on_state = batch.append
        try:
            self.received += self.core.poll(now)
            if first and sent is not None:
                end = time.monotonic() + self._frame_wait_s
                while time.monotonic() < end:
                    time.sleep(0.005)
                    self.core.poll(now)
                self.received = sent
            want = self.received + 1 if sent is None else sent
            deadline = time.monotonic() + self._frame_wait_s
            while self.received < want and time.monotonic() < deadline:  # frames in transit
                time.sleep(FRAME_POLL_S)
                self.received += self.core.poll(now)
        finally:
            self.core.on_state = deliver
        return batch

    def _stream_until(self, t_ns: int) -> None:
        """Run every streaming cycle due up to ``t_ns``, each at its own time."""
        if self._next_tick_ns is None or t_ns - self._next_tick_ns > 1_000_000_000:
            self._next_tick_ns = t_ns
        while self._next_tick_ns <= t_ns:
            self.core.tick(self._next_tick_ns * 1e-9)
            self._next_tick_ns += self._period_ns
