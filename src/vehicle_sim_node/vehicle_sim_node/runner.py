"""Run a :class:`~vehicle_sim_node.sim.VehicleSim` on a CAN bus (no ROS).

Real time (the car's case, the default): a thread steps the vehicle every ``1 / rate_hz`` s of
the machine's monotonic clock. Simulated time: :meth:`SimRunner.open` opens the bus only, and
the caller (the node, on each ``/clock`` step) calls :meth:`SimRunner.step_once`.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import can

from road2track_core.can.errors import TransportError
from road2track_core.can.transport import BusSettings, close_bus, open_bus
from vehicle_sim_node.sim import SimSettings, VehicleSim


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
        self.tx_errors = 0
        self.last_error = ''
        self.silent = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bus: can.BusABC | None = None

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

    def step_once(self) -> int:
        """Read the suite's frames, step the vehicle once, send its frames.

        :returns: number of frames sent.
        """
        bus = self._bus
        try:
            while True:
                msg = bus.recv(0.0)
                if msg is None:
                    break
                if not msg.is_error_frame:
                    with self.lock:
                        self.sim.on_frame(msg.arbitration_id, msg.data)
        except Exception as e:  # noqa: BLE001 - bus gone: keep simulating, try to reopen
            self.last_error = f'{type(e).__name__}: {e}'
            self._reopen()
        with self.lock:
            self.sim.step()
            frames = [] if self.silent else self.sim.frames()
            self.steps += 1
        sent = 0
        for fid, data in frames:
            try:
                self._bus.send(can.Message(arbitration_id=fid, data=data,
                                           is_extended_id=False), timeout=0.01)
                sent += 1
            except Exception as e:  # noqa: BLE001
                self.tx_errors += 1
                self.last_error = f'{type(e).__name__}: {e}'
                self._reopen()
                break
        return sent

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
            self.step_once()
            next_t += dt
            delay = next_t - time.monotonic()
            if delay < 0:
                self.overruns += 1
                if delay < -0.5:  # far behind (e.g. suspended): resynchronise
                    next_t = time.monotonic()
                continue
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
