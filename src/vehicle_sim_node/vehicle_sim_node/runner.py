"""Run a :class:`~vehicle_sim_node.sim.VehicleSim` on a CAN bus (no ROS).

Real time (the car's case, the default): a thread steps the vehicle every ``1 / rate_hz`` s of
the machine's monotonic clock.  When the host takes the CPU away, the thread catches up (steps
back to back) so that the vehicle's time stays the wall clock's:

- each catch-up step reads only the frames that had arrived by its own time (their bus time
  stamps), so a command the bridge sent during the stall reaches the vehicle at the step it
  arrived in, not at the first step after it (the follower's command timeout counts vehicle
  time);
- the frames a catch-up step sends carry that step's time (a remote bus keeps it,
  ``road2track_core.can.remote``), so the bridge stamps the vehicle's states with the time
  they describe;
- only after more than :data:`RESYNC_S` (a suspended process) does it start again from the
  present and count the time as lost (``lost_s``; the drive is then stretched in time).

Simulated time: :meth:`SimRunner.open` opens the bus only, and the caller (the node, on each
``/clock`` step) calls :meth:`SimRunner.step_once`.
"""

from __future__ import annotations

from collections import deque
import threading
import time
from typing import Any

import can

from road2track_core.can import BusSettings, TransportError, close_bus, open_bus
from vehicle_sim_node.sim import SimSettings, VehicleSim

#: the real-time loop catches up after running this late at most [s]; later, it goes on from now
RESYNC_S = 2.0


class SimRunner:
    """A background thread: read the suite's frames, step the vehicle, send the bus frames.

    :param bus: where to connect (the same bus as the bridge).
    :param settings: simulator settings.
    """

    def __init__(self, bus: BusSettings, settings: SimSettings | None = None) -> None:
        self.bus_settings = bus
        self.sim = VehicleSim(settings)
        self.lock = threading.Lock()
        self.steps = 0
        self.overruns = 0
        #: real time the vehicle lost to stalls longer than RESYNC_S [s]
        self.lost_s = 0.0
        #: the latest a real-time step ran [s]
        self.max_late_s = 0.0
        self.tx_errors = 0
        self.last_error = ''
        self.silent = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bus: can.BusABC | None = None
        self._held: deque[can.Message] = deque()

    def start(self) -> SimRunner:
        """Open the bus and start the thread.

        :raises TransportError: the bus cannot be opened.
        """
        self.open()
        self._thread = threading.Thread(target=self._loop, name='vehicle-sim', daemon=True)
        self._thread.start()
        return self

    def open(self) -> SimRunner:
        """Open the bus without a thread (simulated time: the caller steps).

        :raises TransportError: the bus cannot be opened.
        """
        self._bus = open_bus(self.bus_settings)
        return self

    def step_once(self, until: float | None = None) -> int:
        """Read the suite's frames, step the vehicle once, send its frames.

        :param until: the step's own time on the bus's clock (``time.time()``) when it runs
            late (a catch-up): frames stamped after it wait for the step they arrived in.
        :returns: number of frames sent.
        """
        try:
            self._read(until)
        except Exception as e:  # noqa: BLE001 - bus gone: keep simulating, try to reopen
            self.last_error = f'{type(e).__name__}: {e}'
            self._reopen()
        with self.lock:
            self.sim.step()
            frames = [] if self.silent else self.sim.frames()
            self.steps += 1
        sent = 0
        # the frames carry the step's time (a remote bus keeps it: road2track_core.can.remote)
        stamp = time.time() if until is None else until
        for fid, data in frames:
            try:
                self._bus.send(can.Message(arbitration_id=fid, data=data, timestamp=stamp,
                                           is_extended_id=False), timeout=0.01)
                sent += 1
            except Exception as e:  # noqa: BLE001
                self.tx_errors += 1
                self.last_error = f'{type(e).__name__}: {e}'
                self._reopen()
                break
        return sent

    def _read(self, until: float | None) -> None:
        """Hand the vehicle every frame received by ``until`` (None: every frame)."""
        held, bus = self._held, self._bus
        while True:
            msg = held.popleft() if held else bus.recv(0.0)
            if msg is None:
                return
            if until is not None and msg.timestamp > until:
                held.appendleft(msg)  # it arrived after this step's time
                return
            if not msg.is_error_frame:
                with self.lock:
                    self.sim.on_frame(msg.arbitration_id, msg.data)

    def close(self) -> None:
        """Stop the thread and close the bus (safe twice)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(3)
            self._thread = None
        close_bus(self._bus)
        self._bus = None

    def __enter__(self) -> SimRunner:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _loop(self) -> None:
        dt = self.sim.dt
        next_t = time.monotonic()
        while not self._stop.is_set():
            late = time.monotonic() - next_t  # this step's lateness (a stall, even in a wait)
            if late > RESYNC_S:  # suspended: go on from now, the time is lost
                self.lost_s += late
                next_t, late = time.monotonic(), 0.0
            if late > dt:
                self.overruns += 1
                self.max_late_s = max(self.max_late_s, late)
            # a late step reads what had arrived by its own time; on time, everything (then a
            # bus clock ahead of this machine's, a remote server's, cannot hold frames back)
            self.step_once(time.time() - late if late > dt else None)
            next_t += dt
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)

    def _reopen(self) -> None:
        close_bus(self._bus)
        while not self._stop.is_set():
            try:
                self._bus = open_bus(self.bus_settings)
                return
            except TransportError as e:
                self.last_error = str(e)
                self._stop.wait(0.2)
