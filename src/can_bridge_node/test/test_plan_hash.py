"""The bridge's plan-hash self-check is mandatory: without plan_io no start and no plan."""

import sys

import pytest

from can_bridge_node.bridge import BridgeCore, BridgeSettings
from can_bridge_node.errors import ConfigError
from can_bridge_node.plan import content_sha256
from can_bridge_node.testing import circle_plan, with_changes
from mpc_planner_node.plan_io import points_sha256


def _block_plan_io(monkeypatch):
    # None in sys.modules makes `from mpc_planner_node.plan_io import ...` raise ImportError
    monkeypatch.setitem(sys.modules, 'mpc_planner_node.plan_io', None)


def test_content_hash_is_the_planners_and_differs_for_other_points():
    plan = circle_plan()
    assert content_sha256(plan) == plan.sha256
    assert content_sha256(plan) == points_sha256(
        plan.t_s, plan.x_m, plan.y_m, plan.psi_rad, plan.v_mps, plan.ax_mps2, plan.ay_mps2,
        plan.curvature_1pm, plan.stop).lower()
    assert content_sha256(with_changes(plan, x_m=plan.x_m + 0.01)) != plan.sha256


def test_without_plan_io_content_hash_raises_instead_of_none(monkeypatch):
    _block_plan_io(monkeypatch)
    with pytest.raises(ConfigError, match='mpc_planner_node.plan_io does not import'):
        content_sha256(circle_plan())


def test_without_plan_io_the_bridge_does_not_configure(monkeypatch):
    _block_plan_io(monkeypatch)
    with pytest.raises(ConfigError, match='plan hash cannot be checked'):
        BridgeCore(BridgeSettings(allow_unverified_plan=True))


def test_plan_io_lost_after_start_rejects_every_plan(monkeypatch):
    plan = circle_plan()
    core = BridgeCore(BridgeSettings(allow_unverified_plan=True, expected_sha256=plan.sha256))
    try:
        _block_plan_io(monkeypatch)
        ok, why = core.offer_plan(plan)
        assert not ok and 'plan hash cannot be checked' in why
        assert core.plan is None and core.counts['plans_rejected'] == 1
        monkeypatch.undo()
        assert core.offer_plan(plan)[0]  # the same plan once the check works again
        assert core.plan is plan
    finally:
        core.close()


@pytest.mark.ros
def test_bridge_process_refuses_to_start_without_plan_io(tmp_path):
    import os
    import subprocess

    shadow = tmp_path / 'mpc_planner_node'
    shadow.mkdir()
    (shadow / '__init__.py').write_text('')
    (shadow / 'plan_io.py').write_text("raise ImportError('plan_io removed for this test')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run(
        [sys.executable, '-m', 'can_bridge_node.node', '--ros-args', '-p',
         'bus.interface:=virtual', '-p', 'plan.allow_unverified:=true'],
        capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'plan hash cannot be checked' in proc.stderr
