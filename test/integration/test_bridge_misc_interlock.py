"""The bridge drives a participant run only while the MISC logger beats (no ROS, lock-step).

The bridge core and the simulated vehicle on a python-can virtual bus, in simulated time (the
vehicle steps every 20 ms, the bridge ticks at 20 Hz); the MISC logger is its heartbeat, given
to the core as the node gives it (``BridgeCore.on_misc_heartbeat``) every 0.2 s.
"""

import itertools

import can
import pytest

from can_bridge_node.bridge import STOP_REASONS, BridgeCore, BridgeSettings
from road2track_core.can.codec import suite_codec
from road2track_core.testing import circle_plan
from vehicle_sim_node.sim import SimSettings, VehicleSim

_ids = itertools.count()
C = suite_codec()


class Drive:
    """Bridge core + simulated vehicle; ``beating`` says whether the logger beats."""

    def __init__(self, required=True, timeout_s=2.0):
        ch = f'misc-interlock-{next(_ids)}'
        self.car = can.Bus(interface='virtual', channel=ch, ignore_config=True)
        self.bus = can.Bus(interface='virtual', channel=ch, ignore_config=True)
        self.stops, self.events = [], []
        self.core = BridgeCore(
            BridgeSettings(allow_unverified_plan=True, require_planner_target=False,
                           require_misc_logger=required, misc_timeout_s=timeout_s),
            on_stop=lambda reason, text: self.stops.append((reason, text)),
            on_event=lambda lvl, text: self.events.append(text))
        self.core.sent_log = []
        self.core.misc.clock = lambda: self.k * 0.02   # the heartbeats' time: the simulated one
        self.core.attach(self.bus)
        self.plan = circle_plan(n=600, v_mps=3.0)
        self.sim = VehicleSim(SimSettings(x0_m=float(self.plan.x_m[0]),
                                          y0_m=float(self.plan.y_m[0]),
                                          psi0_rad=float(self.plan.psi_rad[0])))
        assert self.core.offer_plan(self.plan)[0]
        self.k = 0
        self.beating = False

    def run(self, seconds):
        for _ in range(int(round(seconds * 50))):
            self.k += 1
            t = self.k * 0.02
            for m in iter(lambda: self.car.recv(0.0), None):
                self.sim.on_frame(m.arbitration_id, m.data)
            self.sim.step()
            for fid, data in self.sim.frames():
                self.car.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False,
                                          timestamp=t))
            self.core.poll(t)
            if self.beating and self.k % 10 == 0:
                self.core.on_misc_heartbeat('P07-s1-test-track-x', 'running')
            if self.k % 2 == 0 and self.k % 5 in (0, 2):
                self.core.tick(t)
        return self

    def commands(self):
        fid = C.message('R2T_Command').frame_id
        return [C.decode(f, d)[1] for f, d in self.core.sent_log if f == fid]

    def misc_status(self):
        return {s.name: s for s in self.core.diagnostics()}['can_bridge: misc logger']

    def close(self):
        self.core.close()
        self.car.shutdown()


@pytest.fixture()
def drive():
    made = []

    def make(**kw):
        made.append(Drive(**kw))
        return made[-1]

    yield make
    for d in made:
        d.close()


def test_no_logger_no_drive_then_its_heartbeat_engages(drive):
    d = drive().run(10.0)
    assert not d.core.engaged and d.core.state == 'ready'
    assert not any(c['EngageRequest'] for c in d.commands())
    assert abs(d.sim.x[2]) < 0.05                             # the car stood still
    st = d.misc_status()
    assert st.values['alive'] == 'False' and 'no MISC logger heard' in st.message
    assert d.stops == []                                      # waiting is no stop
    d.beating = True
    d.run(8.0)
    assert d.core.engaged and d.core.state == 'streaming'
    assert d.sim.x[2] > 2.0                                   # driving
    assert d.misc_status().values['alive'] == 'True' and d.misc_status().level == 0


def test_the_logger_dying_mid_run_stops_the_vehicle(drive):
    d = drive()
    d.beating = True
    d.run(10.0)
    assert d.core.engaged and d.sim.x[2] > 2.0
    d.beating = False                      # kill -9 of the logger: no heartbeat from now on
    d.run(1.5)
    assert d.core.engaged                  # within the 2 s timeout: still driving
    d.run(1.0)
    assert not d.core.engaged and d.core.stop_reason == 'abort'
    assert [r for r, _ in d.stops] == ['abort'] and 'MISC logger' in d.stops[0][1]
    cmd = d.commands()[-1]
    assert cmd['StopRequest'] == 1 and cmd['StopReason'] == STOP_REASONS['abort']
    d.run(6.0)
    assert d.sim.x[2] < 0.05                                  # the car stopped
    st = d.misc_status()
    assert st.level == 2 and st.values['losses'] == '1'
    # the logger coming back does not restart the run: only the operator's rearm does
    d.beating = True
    d.run(3.0)
    assert not d.core.engaged and d.core.stop_reason == 'abort'
    d.core.rearm()
    d.run(3.0)
    assert d.core.engaged
    # lost again, then rearmed while it is still silent: no drive, and the log says so once,
    # not once per streaming cycle
    d.beating = False
    d.run(3.0)
    assert d.core.stop_reason == 'abort'
    d.core.rearm()
    before = len(d.events)
    d.run(6.0)
    assert not d.core.engaged and d.core.stop_reason == 'none'
    assert len([e for e in d.events[before:] if 'MISC' in e]) <= 1, d.events[before:]


def test_without_the_interlock_the_core_drives_with_no_logger(drive):
    d = drive(required=False).run(10.0)
    assert d.core.engaged and d.sim.x[2] > 2.0
    assert d.misc_status().level == 1      # reported: nothing applies the stop rule
