"""The planner node in its own process: plan over DDS (late joiner), start, targets, abort."""

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from road2track_core.io import save_plan
from road2track_core.plan import TrackPlan

pytestmark = pytest.mark.ros

CLIENT = textwrap.dedent('''
    import sys, time, rclpy
    from nav_msgs.msg import Path
    from std_srvs.srv import Trigger
    from road2track_interfaces.msg import Abort, Plan, PlanTarget
    from road2track_ros import names, qos
    rclpy.init()
    node = rclpy.create_node('test_planner_client')
    plans, paths, targets = [], [], []
    node.create_subscription(Plan, names.PLAN, plans.append, qos.LATCHED)
    node.create_subscription(Path, names.PLAN_PATH, paths.append, qos.LATCHED)
    node.create_subscription(PlanTarget, names.PLAN_TARGET, targets.append, qos.STREAM)
    abort = node.create_publisher(Abort, names.ABORT, qos.EVENTS)
    start = node.create_client(Trigger, names.PLANNER_START)

    def spin_until(cond, timeout):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return cond()

    if not spin_until(lambda: plans and paths, 30):
        print('NOPLAN'); sys.exit(3)
    p = plans[0]
    print('PLAN', p.plan_id, p.sha256, len(p.points), p.ts_s, len(paths[0].poses))
    assert start.wait_for_service(timeout_sec=20)
    fut = start.call_async(Trigger.Request())
    spin_until(lambda: fut.done(), 10)
    print('START', fut.result().success)
    spin_until(lambda: len(targets) >= 8, 10)
    fut2 = start.call_async(Trigger.Request())
    spin_until(lambda: fut2.done(), 10)
    print('START_AGAIN', fut2.result().success)
    abort.publish(Abort(source=Abort.SOURCE_STOP_KEY, reason='test'))
    spin_until(lambda: False, 1.5)   # let the abort land and in-flight targets arrive
    n_at_abort = len(targets)
    spin_until(lambda: False, 1.5)
    print('TARGETS', n_at_abort, len(targets), ' '.join(str(t.index) for t in targets))
    print('XS', ' '.join(repr(t.point.x_m) for t in targets[:5]))
''')


def _plan(n=200):
    t = np.arange(n) * 0.1
    return TrackPlan(t_s=t, x_m=20 + 3 * t, y_m=np.full(n, 35.0), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 3.0), ax_mps2=np.zeros(n), ay_mps2=np.zeros(n),
                     curvature_1pm=np.zeros(n), stop=np.zeros(n, bool), ts_s=0.1,
                     plan_id='node-test')


def test_node_publishes_plan_streams_targets_and_stops_on_abort(tmp_path):
    plan = _plan()
    path = save_plan(plan, tmp_path / 'plan.mcap')
    exe = [sys.executable, '-m', 'mpc_planner_node.node', '--ros-args', '-p',
           f'plan_file:={path}', '-p', 'path.decimation:=10']
    node = subprocess.Popen(exe, env=os.environ, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(1.0)  # the client joins late: the plan must still arrive (transient local)
        out = subprocess.run([sys.executable, '-c', CLIENT], env=os.environ,
                             capture_output=True, text=True, timeout=120)
    finally:
        node.terminate()
        try:
            log = node.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            node.kill()
            log = node.communicate()[0]
    lines = {ln.split()[0]: ln.split()[1:] for ln in out.stdout.splitlines() if ln.strip()}
    assert 'PLAN' in lines, f'{out.stdout}\n{out.stderr}\n{log}'
    pid, sha, n_points, ts, n_poses = lines['PLAN']
    assert (pid, sha, int(n_points), float(ts)) == ('node-test', plan.sha256, 200, 0.1)
    assert int(n_poses) == 21  # every 10th point and the last one
    assert lines['START'] == ['True']
    assert lines['START_AGAIN'] == ['False']  # refused while running
    n_at_abort, n_total = int(lines['TARGETS'][0]), int(lines['TARGETS'][1])
    assert n_at_abort >= 8
    assert n_total == n_at_abort, 'targets kept coming after the abort'
    idx = [int(i) for i in lines['TARGETS'][2:]]
    assert idx[0] == 0 and idx == sorted(idx) and idx[-1] < 199
    xs = [float(x) for x in lines['XS']]
    assert xs == [float(plan.x_m[i]) for i in idx[:5]]


def test_node_refuses_a_wrong_hash(tmp_path):
    path = save_plan(_plan(20), tmp_path / 'plan.mcap')
    out = subprocess.run([sys.executable, '-m', 'mpc_planner_node.node', '--ros-args', '-p',
                          f'plan_file:={path}', '-p', 'expected_sha256:=' + 'ab' * 32],
                         env=os.environ, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'expected_sha256' in out.stderr


def test_node_without_plan_file_is_a_config_error():
    out = subprocess.run([sys.executable, '-m', 'mpc_planner_node.node'], env=os.environ,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'plan_file' in out.stderr
