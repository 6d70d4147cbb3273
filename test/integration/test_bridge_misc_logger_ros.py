"""The bridge node drives a participant run only while a real MISC logger node is alive.

Over DDS, with the shipped defaults of the bridge (``engage.require_misc_logger`` true): the
bridge, the simulated vehicle on a python-can-remote bus and this test as the planner (the
verified plan, then ``plan/target``). With no MISC logger the vehicle is never engaged; once
``misc_logger_node`` runs (headless: no terminal UI) it drives; a ``kill -9`` of the logger
stops it (a stop request on the bus and an abort from the bridge on ``abort``).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip('rclpy')

BIN = Path(sys.executable).parent


def _relaxed_mapping(tmp_path):
    """The suite's mapping with 1 s message timeouts (a shared CI machine stalls processes)."""
    import yaml

    from can_bridge_node.mapping import bundled
    from road2track_core.can.codec import data_path

    doc = yaml.safe_load(bundled('mapping_road2track.yaml').read_text())
    for m in doc['messages'].values():
        m['timeout_s'] = 1.0
    doc['dbc'] = str(data_path('road2track.dbc'))
    p = tmp_path / 'mapping.yaml'
    p.write_text(yaml.safe_dump(doc))
    return p


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.stdout.read() if proc.stdout else ''


class Graph:
    """This test's node: the planner's topics out, the bridge's and the vehicle's in."""

    def __init__(self, plan):
        from diagnostic_msgs.msg import DiagnosticArray

        from road2track_interfaces.msg import (
            Abort,
            CanFrame,
            Plan,
            PlanPoint,
            PlanTarget,
            VehicleState,
        )
        from road2track_ros import names, qos

        self.plan = plan
        self.node = rclpy.create_node('misc_gate_test')
        self.states, self.tx, self.aborts, self.diag = [], [], [], {}
        n = self.node
        n.create_subscription(VehicleState, names.VEHICLE_STATE, self.states.append, qos.STREAM)
        n.create_subscription(CanFrame, names.CAN_TX, self.tx.append, qos.STREAM)
        n.create_subscription(Abort, names.ABORT, self.aborts.append, qos.EVENTS)
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag, qos.STATUS)
        self.pub_target = n.create_publisher(PlanTarget, names.PLAN_TARGET, qos.STREAM)
        msg = Plan(plan_id=plan.plan_id, sha256=plan.sha256, ts_s=plan.ts_s)
        msg.header.frame_id = 'track'
        msg.points = [PlanPoint(**plan.point(i)) for i in range(len(plan))]
        n.create_publisher(Plan, names.PLAN, qos.LATCHED).publish(msg)
        self.t0 = None
        n.create_timer(0.1, self._target)
        self.target_cls = PlanTarget

    def _on_diag(self, msg):
        for s in msg.status:
            self.diag[s.name] = {kv.key: kv.value for kv in s.values}

    def _target(self):
        if self.t0 is None:
            return
        i = min(int((time.monotonic() - self.t0) / self.plan.ts_s), len(self.plan) - 1)
        self.pub_target.publish(self.target_cls(plan_id=self.plan.plan_id, index=i))

    def spin(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def speed(self):
        return self.states[-1].speed_mps if self.states else float('nan')

    def engage_requests(self):
        from road2track_core.can.codec import suite_codec

        c = suite_codec()
        return [c.decode(f.id, bytes(f.data))[1]['EngageRequest'] for f in self.tx
                if f.id == c.message('R2T_Command').frame_id]


def test_no_misc_logger_no_drive_and_its_death_stops_the_vehicle(tmp_path):
    from road2track_core.can.transport import start_remote_server
    from road2track_core.testing import circle_plan
    from road2track_interfaces.msg import Abort

    plan = circle_plan(n=1200, v_mps=3.0, plan_id='misc-gate')
    srv = start_remote_server(port=0)
    out = {k: open(tmp_path / f'{k}.log', 'w+') for k in ('bridge', 'sim', 'misc')}  # noqa: SIM115
    bridge = subprocess.Popen(
        [str(BIN / 'can_bridge_node'), '--ros-args', '-p', f'bus.remote_url:={srv.url}',
         '-p', f'plan.expected_sha256:={plan.sha256}', '-p', 'publish.diagnostics_rate_hz:=4.0',
         '-p', f'mapping.file:={_relaxed_mapping(tmp_path)}',
         '-p', 'supervision.bus_silence_s:=1.0', '-p', 'engage.target_timeout_s:=1.0'],
        env=os.environ, stdout=out['bridge'], stderr=subprocess.STDOUT)
    sim = subprocess.Popen(
        [str(BIN / 'vehicle_sim_node'), '--ros-args', '-p', f'bus.remote_url:={srv.url}',
         '-p', f'sim.x0_m:={plan.x_m[0]}', '-p', f'sim.y0_m:={plan.y_m[0]}'],
        env=os.environ, stdout=out['sim'], stderr=subprocess.STDOUT)
    misc = None
    rclpy.init()
    g = Graph(plan)

    def logs():
        return '\n'.join(f'--- {k}\n' + (f.seek(0) or f.read())[-2500:] for k, f in out.items())

    try:
        assert g.spin(60, lambda: len(g.states) > 50), logs()
        g.t0 = time.monotonic()            # the planner starts streaming targets
        g.spin(8.0)
        assert g.diag['can_bridge: plan stream']['state'] == 'ready', (g.diag, logs())
        assert g.diag['can_bridge: misc logger']['alive'] == 'False'
        assert g.engage_requests() and not any(g.engage_requests())
        assert abs(g.speed()) < 0.05                      # no logger: the car stands still
        misc = subprocess.Popen(
            [str(BIN / 'misc_logger_node'), '--ros-args', '-p', 'session.participant_id:=P07',
             '-p', 'session.condition:=test-track', '-p', 'ui.mode:=none',
             '-p', 'beep.mode:=none', '-p', f'output.dir:={tmp_path / "misc"}'],
            env=os.environ, stdout=out['misc'], stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL)
        assert g.spin(60, lambda: g.speed() > 2.0), (g.diag, logs())
        assert g.diag['can_bridge: misc logger']['alive'] == 'True'
        g.spin(2.0)
        assert g.diag['can_bridge: plan stream']['state'] == 'streaming'
        misc.send_signal(signal.SIGKILL)                  # the logger dies mid-run
        misc.wait(10)
        assert g.spin(15, lambda: any(a.source == Abort.SOURCE_BRIDGE for a in g.aborts)), logs()
        (a,) = [a for a in g.aborts if a.source == Abort.SOURCE_BRIDGE]
        assert 'MISC logger' in a.reason
        assert g.spin(15, lambda: abs(g.speed()) < 0.05), logs()   # stopped
        assert g.diag['can_bridge: plan stream']['stop_reason'] == 'abort'
    finally:
        g.node.destroy_node()
        rclpy.try_shutdown()
        for p in (bridge, sim) + ((misc,) if misc else ()):
            _stop(p)
        srv.close()
        for f in out.values():
            f.close()
    assert bridge.returncode == 0
