"""The bridge's plan check: a message's points must hash to its ``sha256`` field, always."""

import subprocess
import sys

import pytest

from can_bridge_node.bridge import BridgeCore, BridgeSettings
from can_bridge_node.errors import ConfigError
from can_bridge_node.plan import expected_sha256_of_file, normalize_sha256, plan_from_msg
from road2track_core.io import save_plan_csv
from road2track_core.plan import points_sha256
from road2track_core.testing import FakePlanMsg, circle_plan, with_changes


@pytest.fixture
def core():
    c = BridgeCore(BridgeSettings(allow_unverified_plan=True))
    yield c
    c.close()


def test_message_plan_keeps_its_declared_hash_and_hashes_its_points():
    plan = circle_plan()
    got = plan_from_msg(FakePlanMsg(plan))
    assert got.declared_sha256 == plan.sha256 == got.sha256
    assert got.sha256 == points_sha256(
        plan.t_s, plan.x_m, plan.y_m, plan.psi_rad, plan.v_mps, plan.ax_mps2, plan.ay_mps2,
        plan.curvature_1pm, plan.stop)
    assert with_changes(plan, x_m=plan.x_m + 0.01).sha256 != plan.sha256


def test_a_sha256_field_that_lies_about_the_points_is_rejected(core):
    plan = circle_plan()
    forged = plan_from_msg(FakePlanMsg(with_changes(plan, x_m=plan.x_m + 0.5),
                                       sha256=plan.sha256))
    ok, why = core.offer_plan(forged)
    assert not ok and 'does not match its points' in why
    assert core.plan is None and core.counts['plans_rejected'] == 1


def test_an_empty_sha256_field_is_rejected(core):
    ok, why = core.offer_plan(plan_from_msg(FakePlanMsg(circle_plan(), sha256='')))
    assert not ok and 'does not match its points' in why


def test_the_same_points_with_a_forged_field_are_not_the_loaded_plan(core):
    plan = circle_plan()
    assert core.offer_plan(plan_from_msg(FakePlanMsg(plan)))[0]
    ok, why = core.offer_plan(plan_from_msg(FakePlanMsg(plan, sha256='ab' * 32)))
    assert not ok and 'does not match its points' in why
    assert core.plan.sha256 == plan.sha256


def test_message_without_points_or_with_nan_is_a_config_error():
    plan = circle_plan(n=5)
    msg = FakePlanMsg(plan)
    msg.points = []
    with pytest.raises(ConfigError, match='plan message refused: .*no points'):
        plan_from_msg(msg)
    msg = FakePlanMsg(plan)
    msg.points[1].v_mps = float('nan')
    with pytest.raises(ConfigError, match='v_mps: non-finite value at index 1'):
        plan_from_msg(msg)


def test_expected_hash_and_file(tmp_path):
    plan = circle_plan()
    assert normalize_sha256(' ' + plan.sha256.upper(), 'x') == plan.sha256
    with pytest.raises(ConfigError, match='plan.expected_sha256: expected 64 hex digits'):
        normalize_sha256('abc', 'plan.expected_sha256')
    path = save_plan_csv(plan, tmp_path / 'plan.csv')
    assert expected_sha256_of_file(path) == plan.sha256
    path.write_text(path.read_text().replace(repr(float(plan.x_m[3])),
                                             repr(float(plan.x_m[3]) + 1.0)))
    with pytest.raises(ConfigError, match='cannot load: .* altered or corrupted'):
        expected_sha256_of_file(path)
    with pytest.raises(ConfigError, match='cannot load: no such plan file'):
        expected_sha256_of_file(tmp_path / 'nope.mcap')


def test_the_bridge_and_the_plan_import_no_solver_plotting_or_ros():
    code = ('import sys, road2track_core.plan, can_bridge_node.bridge\n'
            'print(",".join(m for m in ("casadi", "matplotlib", "rclpy") if m in sys.modules))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'imported: {out.stdout.strip()}'
