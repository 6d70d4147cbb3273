"""The simulated vehicle: path following on the bicycle model, stops, frame checks, bus frames."""

import math

import numpy as np
import pytest

from road2track_core.can.codec import suite_codec
from road2track_core.testing import circle_plan
from vehicle_sim_node.sim import SIM_PARAMS, ConfigError, SimSettings, VehicleSim

C = suite_codec()


class Feeder:
    """Plays the bridge: sends the plan's points and a command frame at 20 Hz."""

    def __init__(self, sim, plan):
        self.sim, self.plan, self.k = sim, plan, 0
        self.counters = {}
        self.stop = False
        self.engage = True
        self.mute = False

    def send(self, name, sig):
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) % 16
        m = C.message(name)
        self.sim.on_frame(m.frame_id, C.encode(name, sig, counter=c))

    def points(self, lo, hi):
        p = self.plan
        for i in range(lo, min(hi, len(p))):
            self.send('R2T_PathPos', {'PointIndex': i, 'PosX': p.x_m[i], 'PosY': p.y_m[i]})
            self.send('R2T_PathVel', {'PointIndex': i,
                                      'Heading': math.remainder(p.psi_rad[i], 2 * math.pi),
                                      'Speed': p.v_mps[i], 'StopPoint': int(p.stop[i])})

    def run(self, seconds):
        out = []
        for _ in range(int(seconds * 50)):
            self.k += 1
            if self.k % 3 == 0 and not self.mute:
                self.send('R2T_Command', {'EngageRequest': int(self.engage and not self.stop),
                                          'StopRequest': int(self.stop)})
            self.sim.step()
            out.append(self.sim.x.copy())
        return np.array(out)


def make(plan, **kw):
    sim = VehicleSim(SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0]),
                                 psi0_rad=float(plan.psi_rad[0]), **kw))
    f = Feeder(sim, plan)
    f.points(0, len(plan))
    return sim, f


def test_follows_a_circle_at_plan_speed_on_the_bicycle_model():
    plan = circle_plan(n=500, v_mps=4.0, radius_m=15.0)
    sim, f = make(plan)
    xs = f.run(30.0)
    v = xs[300:, 2]
    assert v.min() > 3.5 and abs(v.mean() - 4.0) < 0.1
    assert sim.max_cross_track_m < 0.8        # nearest point, incl. the start transient
    r = xs[300:, 5]
    assert np.mean(r) == pytest.approx(4.0 / 15.0, rel=0.08)      # yaw rate v / R
    assert np.all(np.abs(xs[300:, 3]) < 0.5)                        # vy: the dynamic model
    assert sim.meas_ay == pytest.approx(16.0 / 15.0, rel=0.1)       # a_y = v^2 / R
    d = np.hypot(xs[:, 0] - 60.0, xs[:, 1] - 40.0)
    assert np.all(np.abs(d[300:] - 15.0) < 0.5)


def test_keeps_minimum_speed_and_holds_the_plans_standstill_for_its_duration():
    plan = circle_plan(n=600, v_mps=0.6, stop_at=(200, 260))    # 0.6 m/s in the plan
    sim, f = make(plan)
    xs = f.run(9.0)
    v = xs[250:, 2]                                               # after the start
    assert v.min() >= 0.98 and v.max() < 1.05                     # paper: >= 1 m/s driving
    xs = np.vstack([xs, f.run(40.0)])
    stopped = xs[:, 2] < 0.01
    first = int(np.argmax(stopped[450:])) + 450
    last = first + int(np.argmax(~stopped[first:]))
    hold_s = (last - first) / 50
    assert hold_s == pytest.approx(61 * 0.1, abs=0.3)             # 61 stop points x 0.1 s
    stop_xy = plan.x_m[200], plan.y_m[200]
    assert math.hypot(xs[first, 0] - stop_xy[0], xs[first, 1] - stop_xy[1]) < 0.3
    after = xs[last + 150:last + 550, 2]                          # 3 s to 11 s after the hold
    assert after.min() >= 0.98                                    # pulled away, >= 1 m/s again
    assert sim.holds == 1 and sim.follow_index > 261


def test_stop_request_brings_the_vehicle_to_standstill_and_it_stays():
    plan = circle_plan(n=600, v_mps=5.0)
    sim, f = make(plan)
    f.run(8.0)
    assert sim.x[2] > 4.5
    f.stop = True
    xs = f.run(4.0)
    assert xs[-1, 2] < 0.01
    stopped = np.argmax(xs[:, 2] < 0.01)
    decel = np.diff(xs[:stopped, 2]) * 50
    assert decel.min() > -4.2                                     # within the actuator bound
    xs = f.run(2.0)
    assert np.all(xs[:, 2] < 0.01)                                # no creeping off


def test_stale_command_stops_the_vehicle_by_itself():
    plan = circle_plan(n=600, v_mps=3.0)
    sim, f = make(plan)
    f.run(6.0)
    f.mute = True                                                 # the bridge went quiet
    xs = f.run(3.0)
    assert not sim.engaged and xs[-1, 2] < 0.05


def test_end_of_streamed_path_stops_with_follower_fault():
    plan = circle_plan(n=600, v_mps=3.0)
    sim = VehicleSim(SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0])))
    f = Feeder(sim, plan)
    f.points(0, 60)                                               # only 6 s of path
    f.run(14.0)
    assert sim.x[2] < 0.05 and sim.fault
    speed = [C.decode(fid, d)[1] for fid, d in sim.frames() if fid == 0x302][0]
    assert speed['FollowerFault'] == 1 and speed['Standstill'] == 1


def test_bad_frames_from_the_suite_are_counted_and_ignored():
    plan = circle_plan(n=100)
    sim = VehicleSim(SimSettings())
    good = C.encode('R2T_Command', {'EngageRequest': 1}, counter=1)
    sim.on_frame(0x200, bytes([good[0] ^ 1]) + good[1:])
    sim.on_frame(0x200, good[:4])
    sim.on_frame(0x7AB, bytes(8))
    assert not sim.engage_request
    assert sim.rx_counts['crc_errors'] == 1 and sim.rx_counts['dlc_errors'] == 1
    assert sim.rx_counts['ignored'] == 1
    assert plan is not None


def test_settings_are_validated():
    with pytest.raises(ConfigError, match='rate_hz'):
        SimSettings(rate_hz=0)
    with pytest.raises(ConfigError, match='ax_min_mps2'):
        SimSettings(ax_min_mps2=1.0)
    with pytest.raises(ConfigError, match=r'min_speed_mps .*>= 0\.1'):
        SimSettings(min_speed_mps=0.05)     # the node's row, not only > 0
    with pytest.raises(ConfigError, match=r'noise_pos_m .*<= 5'):
        SimSettings(noise_pos_m=6.0)


def test_rows_defaults_are_the_settings_defaults():
    d = SimSettings()
    for row in SIM_PARAMS:
        if row.field is not None:
            assert getattr(d, row.field) == row.default, row.name


def _plan_with_a_creeping_point_before_its_standstill():
    """A circle plan that brakes to 0.086 m/s at point 199, then stands (200-260), then goes.

    The planner's braking profile ends like this (the demo's seed-1 plan at 89 s): the last
    point before the stop block is slower than the follower's minimum speed but not a
    standstill point, and on the bus it has the block's position.
    """
    from dataclasses import replace

    from road2track_core.plan import TrackPlan

    n, ts, r = 600, 0.1, 20.0
    v = np.full(n, 3.0)
    v[170:200] = np.linspace(3.0, 0.086, 30)
    v[200:261] = 0.0
    s = np.concatenate([[0.0], np.cumsum(v[:-1] * ts)])
    s[199] = s[200]  # 8.6 mm apart in the plan: one position on the bus (5 mm resolution)
    th = s / r - math.pi / 2
    plan = TrackPlan(t_s=np.arange(n) * ts, x_m=60.0 + r * np.cos(th), y_m=40.0 + r * np.sin(th),
                     psi_rad=th + math.pi / 2, v_mps=v, ax_mps2=np.zeros(n), ay_mps2=v ** 2 / r,
                     curvature_1pm=np.full(n, 1.0 / r), stop=v == 0.0, ts_s=ts, plan_id='creep')
    return replace(plan, declared_sha256=plan.sha256)


def test_a_slow_last_point_before_the_standstill_does_not_strand_the_car():
    plan = _plan_with_a_creeping_point_before_its_standstill()
    sim, f = make(plan)
    xs = f.run(60.0)
    stopped = xs[:, 2] < 0.01
    first = int(np.argmax(stopped[100:])) + 100
    last = first + int(np.argmax(~stopped[first:]))
    assert last > first, 'the car never pulled away from the standstill'
    assert (last - first) / 50 == pytest.approx(61 * 0.1, abs=0.5)  # the plan's hold
    stop_xy = plan.x_m[200], plan.y_m[200]
    assert math.hypot(xs[first, 0] - stop_xy[0], xs[first, 1] - stop_xy[1]) < 0.5
    assert sim.holds == 1 and sim.follow_index > 300
    assert xs[last + 250:, 2].min() >= 0.98  # driving on after the hold
