"""The relay over real DDS: vehicle domain -> experimenter domain, and nothing back."""

import os
import shutil
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from road2track_interfaces.msg import (
    Abort,
    MiscRating,
    MsdvAxis,
    MsdvState,
    Plan,
    PlanPoint,
    SessionInfo,
)
from road2track_interfaces.srv import SubmitMisc
from road2track_ros import qos

pytestmark = pytest.mark.ros

VEHICLE = int(os.environ['ROS_DOMAIN_ID'])
EXPERIMENTER = (VEHICLE + 50) % 100 + 1


def _context(domain):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    return ctx


def _spin_until(executor, cond, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not cond():
        executor.spin_once(timeout_sec=0.05)
    return cond()


@pytest.fixture
def graph():
    """A vehicle-side node and an experimenter-side node in this process, one executor each."""
    v_ctx, e_ctx = _context(VEHICLE), _context(EXPERIMENTER)
    v, e = Node('vehicle_probe', context=v_ctx), Node('laptop_probe', context=e_ctx)
    v_ex, e_ex = SingleThreadedExecutor(context=v_ctx), SingleThreadedExecutor(context=e_ctx)
    v_ex.add_node(v)
    e_ex.add_node(e)
    yield v, e, v_ex, e_ex
    v.destroy_node()
    e.destroy_node()
    rclpy.try_shutdown(context=v_ctx)
    rclpy.try_shutdown(context=e_ctx)


def _start_relay(*params):
    exe = shutil.which('experimenter_relay_node', path=os.path.dirname(sys.executable))
    assert exe, 'experimenter_relay_node is not installed (run scripts/setup.sh)'
    cmd = [exe, '--ros-args', '-p', f'experimenter.domain_id:={EXPERIMENTER}']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc):
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _spin_both(v_ex, e_ex, cond, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not cond():
        v_ex.spin_once(timeout_sec=0.02)
        e_ex.spin_once(timeout_sec=0.02)
    return cond()


def test_status_relayed_one_way_and_rogue_commands_change_nothing(graph):
    v, e, v_ex, e_ex = graph
    relay = _start_relay()
    try:
        msdv_pub = v.create_publisher(MsdvState, 'msdv/state', qos.STATUS)
        laptop_got = []
        e.create_subscription(MsdvState, 'msdv/state', laptop_got.append, qos.STATUS)

        sent = MsdvState(duration_s=61.0, msdv_total=3.25, samples=3050, rejected_samples=2,
                         axes=[MsdvAxis(axis='x', weighting='wf', k=1.0, msdv=1.5, rms=0.19),
                               MsdvAxis(axis='y', weighting='wf', k=1.0, msdv=2.88, rms=0.37)])

        def publish_until_seen():
            msdv_pub.publish(sent)
            return bool(laptop_got)

        assert _spin_both(v_ex, e_ex, publish_until_seen, 30), 'relay forwarded nothing'
        got = laptop_got[-1]
        assert got.duration_s == sent.duration_s and got.msdv_total == sent.msdv_total
        assert [(a.axis, a.msdv, a.rms) for a in got.axes] == [
            (a.axis, a.msdv, a.rms) for a in sent.axes]
        assert got.samples == 3050 and got.rejected_samples == 2

        # A rogue on the experimenter domain tries to command the vehicle graph.
        vehicle_saw = []
        for topic, ty in (('plan', Plan), ('abort', Abort), ('misc/rating', MiscRating),
                          ('misc/input', MiscRating)):
            v.create_subscription(ty, topic, vehicle_saw.append, qos.EVENTS)
        rogue_plan = e.create_publisher(Plan, 'plan', qos.LATCHED)
        rogue_abort = e.create_publisher(Abort, 'abort', qos.EVENTS)
        rogue_misc = e.create_publisher(MiscRating, 'misc/input', qos.EVENTS)
        rogue_rating = e.create_publisher(MiscRating, 'misc/rating', qos.EVENTS)
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            rogue_plan.publish(Plan(plan_id='rogue', points=[PlanPoint(x_m=500.0, v_mps=30.0)]))
            rogue_abort.publish(Abort(reason='rogue'))
            rogue_misc.publish(MiscRating(value=6))
            rogue_rating.publish(MiscRating(value=6, session=SessionInfo(participant_id='P01')))
            v_ex.spin_once(timeout_sec=0.05)
            e_ex.spin_once(timeout_sec=0.05)
        assert vehicle_saw == [], f'the vehicle graph received {vehicle_saw[:3]}'
    finally:
        out = _stop(relay)
    assert 'MISC input disabled' in out


def test_misc_input_forwarded_only_as_range_checked_rating(graph):
    v, e, v_ex, e_ex = graph
    submitted = []

    def on_submit(req, resp):
        submitted.append((req.value, req.source))
        resp.accepted = True
        return resp

    v.create_service(SubmitMisc, 'misc/submit', on_submit)
    relay = _start_relay('misc_input.enabled:=true')
    try:
        pub = e.create_publisher(MiscRating, 'misc/input', qos.EVENTS)

        def publish_until_forwarded():
            pub.publish(MiscRating(value=4))
            return bool(submitted)

        assert _spin_both(v_ex, e_ex, publish_until_forwarded, 30), 'MISC input not forwarded'
        assert submitted[0] == (4, MiscRating.SOURCE_SERVICE)
        for _ in range(20):
            pub.publish(MiscRating(value=11))
            _spin_both(v_ex, e_ex, lambda: False, 0.05)
        assert {value for value, _ in submitted} == {4}, 'out-of-range MISC input forwarded'
    finally:
        out = _stop(relay)
    assert 'rejected experimenter input' in out and '0..10' in out


def test_same_domain_refused_with_exit_2():
    exe = shutil.which('experimenter_relay_node', path=os.path.dirname(sys.executable))
    proc = subprocess.run([exe, '--ros-args', '-p', f'experimenter.domain_id:={VEHICLE}'],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert 'must differ' in proc.stderr


def _children(pid):
    out = subprocess.run(['ps', '-o', 'pid=', '--ppid', str(pid)], capture_output=True,
                         text=True).stdout
    return [int(c) for c in out.split()]


def _udp_binds(pid):
    out = subprocess.run(['ss', '-H', '-u', '-a', '-n', '-p'], capture_output=True,
                         text=True).stdout
    return {line.split()[3].rsplit(':', 1)[0] for line in out.splitlines()
            if f'pid={pid},' in line}


@pytest.mark.skipif(shutil.which('ss') is None or shutil.which('ps') is None,
                    reason='needs ss (iproute2) and ps (procps)')
def test_vehicle_side_on_loopback_only_network_side_in_its_own_process():
    relay = _start_relay()
    try:
        deadline = time.monotonic() + 30
        kids = []
        while time.monotonic() < deadline and not (
                kids and _udp_binds(relay.pid) and any(_udp_binds(k) for k in kids)):
            time.sleep(0.5)
            kids = _children(relay.pid)
        assert len(kids) == 1, f'expected one experimenter-side process, got {kids}'
        assert _udp_binds(relay.pid) == {'127.0.0.1'}, _udp_binds(relay.pid)
        assert '0.0.0.0' in _udp_binds(kids[0]), _udp_binds(kids[0])
        # the relay does not go on without its experimenter side
        os.kill(kids[0], 9)
        out, _ = relay.communicate(timeout=20)
        assert relay.returncode == 1, out
        assert 'the experimenter side' in out and 'ended' in out
    finally:
        if relay.poll() is None:
            _stop(relay)
