"""Simulated time: the lock-step clock (pure) and the closed loop on /clock (ROS)."""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from vehicle_sim_node.sim_clock import (
    CLOCK_PARAMS,
    ClockConfigError,
    ClockSettings,
    LockStepClock,
    Participant,
)


class Wall:
    """A wall clock the test moves."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def clock(speed=1.0, step=0.02, parts=('sim', 'bridge', 'planner:0.3'), wall=None):
    return LockStepClock(ClockSettings(speed=speed, step_s=step, start_s=10.0,
                                       participants=tuple(Participant.parse(p) for p in parts)),
                         wall or Wall())


def test_the_clock_waits_for_the_slowest_participant():
    c = clock(speed=0)
    assert c.waiting_for() == ['sim', 'bridge', 'planner'] and not c.try_advance()
    c.report('sim', c.now_ns)
    c.report('planner', c.now_ns)
    assert c.waiting_for() == ['bridge'] and not c.try_advance()
    c.report('bridge', c.now_ns)
    assert c.try_advance() and c.now_ns == 10_020_000_000
    # one step: sim and bridge must report the new time, the planner may lag 0.3 s
    c.report('sim', c.now_ns)
    assert c.waiting_for() == ['bridge']
    c.report('bridge', c.now_ns)
    for _ in range(15):
        assert c.try_advance(), c.waiting_for()
        c.report('sim', c.now_ns)
        c.report('bridge', c.now_ns)
    assert c.waiting_for() == ['planner']  # 0.3 s behind now
    c.report('planner', c.now_ns - 100_000_000)
    assert c.try_advance()
    c.report('planner', 0)  # progress never goes back
    assert c.progress_ns['planner'] == c.now_ns - 120_000_000
    c.report('stranger', 0)  # not a participant: ignored
    assert 'stranger' not in c.progress_ns


@pytest.mark.parametrize('speed', [8.0, 0.25])
def test_the_rate_factor_paces_the_steps(speed):
    wall = Wall()
    c = clock(speed=speed, step=0.02, parts=(), wall=wall)
    assert c.try_advance()  # the first step at once
    per_step = 0.02 / speed
    assert c.wall_delay() == pytest.approx(per_step)
    wall.t += per_step * 0.5
    assert not c.try_advance() and c.wall_delay() == pytest.approx(per_step * 0.5)
    for _ in range(100):
        wall.t += c.wall_delay()
        assert c.try_advance()
    assert c.speed_achieved() == pytest.approx(speed)
    assert c.steps == 101


def test_a_slow_participant_pauses_the_clock_not_the_drive():
    wall = Wall()
    c = clock(speed=8.0, parts=('sim',), wall=wall)
    c.report('sim', c.now_ns)
    assert c.try_advance()
    wall.t += 5.0  # the participant needs 5 s of wall time for this step
    assert not c.try_advance()
    c.report('sim', c.now_ns)
    assert c.try_advance() and c.wall_delay() > 0  # no burst to catch up
    assert c.now_ns - c.start_ns == 40_000_000


def test_the_republish_period_follows_slow_participants_not_start_up():
    """Re-publish at the configured period until everyone is heard from; then not before twice
    the participants' usual step time, so a slow machine is not sent every step again."""
    wall = Wall()
    c = clock(speed=0, parts=('sim', 'bridge'), wall=wall)
    assert c.republish_after(0.25) == 0.25          # nobody heard from yet
    wall.t += 30.0                                  # start-up: slow, but not a step time
    c.report('sim', c.now_ns)
    assert c.republish_after(0.25) == 0.25          # the bridge not heard from yet
    c.report('bridge', c.now_ns)
    for step_s in (0.7, 0.8, 0.6, 5.0, 0.7):        # one slow outlier among usual steps
        assert c.try_advance()
        wall.t += step_s / 2
        c.report('sim', c.now_ns)
        wall.t += step_s / 2
        c.report('bridge', c.now_ns)
        c.report('bridge', c.now_ns)                # a repeat does not count twice
    assert c.republish_after(0.25) == pytest.approx(2 * 0.7)
    fast = clock(speed=0, parts=('sim',), wall=wall)  # a fast machine keeps the period
    fast.report('sim', fast.now_ns)
    for _ in range(5):
        assert fast.try_advance()
        wall.t += 0.003
        fast.report('sim', fast.now_ns)
    assert fast.republish_after(0.25) == 0.25


@pytest.mark.parametrize('bad, what', [
    (dict(speed=-1.0), 'clock.speed'), (dict(speed=float('nan')), 'clock.speed'),
    (dict(step_s=0.0), 'clock.step_s'), (dict(start_s=-5.0), 'clock.start_s'),
    (dict(participants=(Participant('a'), Participant('a', 1.0))), 'twice'),
])
def test_bad_clock_settings(bad, what):
    with pytest.raises(ClockConfigError, match=what):
        ClockSettings(**bad)


def test_clock_rows_defaults_are_the_settings_defaults():
    d = ClockSettings()
    fields = [row for row in CLOCK_PARAMS if row.field is not None]
    assert {row.field for row in fields} == {'speed', 'step_s'}
    for row in fields:
        assert getattr(d, row.field) == row.default, row.name
    with pytest.raises(ClockConfigError, match=r'step_s .*clock\.step_s.*0\.0001 to 1'):
        ClockSettings(step_s=2.0)


@pytest.mark.parametrize('text', ['', ':1', 'planner:x', 'planner:-1', 'planner:inf'])
def test_bad_participant(text):
    with pytest.raises(ClockConfigError, match='participant'):
        Participant.parse(text)


def test_participant_parse():
    assert Participant.parse(' mpc_planner:0.3 ') == Participant('mpc_planner', 0.3)
    assert Participant.parse('can_bridge_node') == Participant('can_bridge_node', 0.0)


# --- ROS: clock_node, simulated vehicle and bridge in lock-step ------------------------------

BIN = Path(sys.executable).parent


def _exe(name):
    path = shutil.which(name, path=str(BIN)) or shutil.which(name)
    if path is None:
        pytest.skip(f'{name} not installed (run scripts/setup.sh)')
    return path


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_clock_node_refuses_use_sim_time():
    p = subprocess.run([_exe('clock_node'), '--ros-args', '-p', 'use_sim_time:=true'],
                       env=os.environ, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert 'use_sim_time' in p.stderr + p.stdout


@pytest.mark.ros
def test_a_clock_that_waits_says_for_whom(tmp_path):
    """A participant that never reports: after STALL_WARN_S the clock names it, once.

    A demo in CI stalled at its first step ("0 steps, 1 waited for a participant") with no
    word of which one; now its log says."""
    import time

    from vehicle_sim_node.clock_node import STALL_WARN_S

    log = tmp_path / 'clock.log'
    with open(log, 'w') as f:
        proc = subprocess.Popen([_exe('clock_node'), '--ros-args', '-p', 'clock.speed:=0.0',
                                 '-p', 'lockstep.participants:=[ghost_node]'],
                                stdout=f, stderr=subprocess.STDOUT, env=os.environ)
    try:
        end = time.monotonic() + STALL_WARN_S + 30
        while 'waits at' not in log.read_text():
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        _stop([proc])
    text = log.read_text()
    assert text.count('waits at') == 1, text
    assert 'for ghost_node (no progress this far' in text and 'heard: nobody' in text, text


def test_vehicle_and_bridge_in_lock_step_on_clock():
    """Every vehicle step reaches vehicle/state once, 20 ms of /clock apart, at any rate."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header

    from road2track_core.can.transport import start_remote_server
    from road2track_interfaces.msg import VehicleState
    from road2track_ros import names, qos
    from road2track_ros.clock import SIM_PROGRESS, parse_progress, to_ns

    srv = start_remote_server(port=0)
    url = srv.url
    start_s = 1_000_000.0
    procs = [
        subprocess.Popen([_exe('clock_node'), '--ros-args', '-p', 'clock.speed:=0.0',
                          '-p', 'clock.step_s:=0.1', '-p', f'clock.start_s:={start_s}',
                          '-p', "lockstep.participants:=['vehicle_sim_node', "
                                "'can_bridge_node']"], env=os.environ),
        subprocess.Popen([_exe('vehicle_sim_node'), '--ros-args', '-p', 'use_sim_time:=true',
                          '-p', f'bus.remote_url:={url}'], env=os.environ),
        subprocess.Popen([_exe('can_bridge_node'), '--ros-args', '-p', 'use_sim_time:=true',
                          '-p', f'bus.remote_url:={url}', '-p', 'plan.allow_unverified:=true',
                          '-p', 'publish.frames:=false'], env=os.environ),
    ]
    rclpy.init()
    node = rclpy.create_node('lockstep_probe')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    stamps, clocks, bridge = [], [], []
    node.create_subscription(VehicleState, names.VEHICLE_STATE,
                             lambda m: stamps.append(to_ns(m.header.stamp)), qos.STREAM)
    node.create_subscription(Clock, '/clock', lambda m: clocks.append(to_ns(m.clock)),
                             qos.STATUS)
    node.create_subscription(
        Header, SIM_PROGRESS,
        lambda m: bridge.append(to_ns(m.stamp))
        if parse_progress(m.frame_id)[0] == 'can_bridge_node' else None, qos.STREAM)
    try:
        # until the probe has seen 300 states and 60 clock steps: its /clock subscription may
        # match late (one loaded CI run saw 4 clock values by the 300th state)
        end = time.monotonic() + 90
        while time.monotonic() < end and (len(stamps) < 300 or len(set(clocks)) < 60):
            ex.spin_once(timeout_sec=0.1)
            assert all(p.poll() is None for p in procs), [p.poll() for p in procs]
        assert len(stamps) >= 300, f'only {len(stamps)} vehicle states in 90 s'
    finally:
        _stop(procs)
        node.destroy_node()
        rclpy.try_shutdown()
        srv.close()
    s = np.array(stamps, dtype=np.int64)
    c = np.array(clocks, dtype=np.int64)
    # sim time, on the clock's range (from start_s), not the wall clock (1.8e9 s); the probe
    # may match the bridge late, when the unlimited clock has run on for a minute or more
    assert start_s * 1e9 <= s[0] and s[-1] <= c.max() + 1_000_000_000, (s[0], s[-1], c.max())
    d = np.diff(s[10:])  # the first step's frames may be sent before the bridge listened
    assert np.all(np.abs(d - 20_000_000) <= 1000), np.unique(d)
    # the clock never ran ahead of the bridge by more than one step
    b = np.array(bridge, dtype=np.int64)
    assert c.max() - b.max() <= 100_000_000
    assert len(np.unique(c)) >= 60
