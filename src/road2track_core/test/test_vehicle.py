import subprocess
import sys

import numpy as np
import pytest

from road2track_core.errors import VehicleParamError
from road2track_core.vehicle import (
    VEHICLE_PARAMS,
    VehicleParams,
    bicycle_rhs,
    lateral_acceleration,
    min_stable_substeps,
    rk4_step,
)


def test_defaults_are_an_e_golf():
    p = VehicleParams()
    assert p.wheelbase_m == pytest.approx(2.63)
    assert 1500 < p.m_kg < 1700


@pytest.mark.parametrize('field', ['m_kg', 'izz_kgm2', 'lf_m', 'lr_m', 'cf_npr', 'cr_npr'])
def test_bad_params_name_the_field(field):
    with pytest.raises(VehicleParamError, match=field):
        VehicleParams(**{field: -1.0})
    with pytest.raises(VehicleParamError, match='unknown'):
        VehicleParams.from_dict({'mass': 1})


def test_the_params_check_their_rows_and_keep_floats():
    fields = VehicleParams.__dataclass_fields__
    assert [row.field for row in VEHICLE_PARAMS] == list(fields)
    assert all(fields[row.field].default == row.default for row in VEHICLE_PARAMS)
    with pytest.raises(VehicleParamError, match=r'^m_kg \(parameter vehicle\.m_kg\): expected '
                                                r'>= 1, got -1 \(range 1 to 1000000\)$'):
        VehicleParams(m_kg=-1.0)
    with pytest.raises(VehicleParamError, match=r"^lf_m .*: expected float, got '1'$"):
        VehicleParams(lf_m='1')
    with pytest.raises(VehicleParamError, match='cf_npr .*: expected a finite number, got nan'):
        VehicleParams(cf_npr=float('nan'))
    assert type(VehicleParams(m_kg=1500).m_kg) is float


def test_straight_line_kinematics():
    p = VehicleParams()
    x = np.array([0.0, 0.0, 5.0, 0, np.pi / 2, 0, 0, 1.0])
    y = rk4_step(x, np.zeros(2), p, 1.0, substeps=100)
    # constant acceleration 1 m/s^2 northwards for 1 s: 5.5 m, speed 6 m/s
    assert y[0] == pytest.approx(0.0, abs=1e-9)
    assert y[1] == pytest.approx(5.5, rel=1e-9)
    assert y[2] == pytest.approx(6.0, rel=1e-9)


def test_steady_state_cornering_matches_ay_formula():
    p = VehicleParams()
    v, delta = 5.0, 0.05
    x = np.array([0.0, 0.0, v, 0, 0, 0, delta, 0.0])
    for _ in range(100):  # 10 s to settle
        x = rk4_step(x, np.zeros(2), p, 0.1)
        x[2] = v  # hold the speed (the tyre drag slows the car otherwise)
    ay_true = x[2] * x[5]  # vx * r in steady state (vy constant)
    # understeer makes the true ay slightly below the kinematic vx^2 delta / L
    assert ay_true == pytest.approx(lateral_acceleration(x, p), rel=0.1)
    assert ay_true > 0  # left turn for positive steering (REP 103)


def test_numpy_and_casadi_agree():
    ca = pytest.importorskip('casadi')
    p = VehicleParams()
    rng = np.random.default_rng(1)
    xs = ca.SX.sym('x', 8)
    us = ca.SX.sym('u', 2)
    f = ca.Function('f', [xs, us], [bicycle_rhs(xs, us, p, lib=ca)])
    g = ca.Function('g', [xs, us], [rk4_step(xs, us, p, 0.1)])
    for _ in range(5):
        x = rng.normal(size=8)
        x[2] = 1 + abs(x[2]) * 5
        u = rng.normal(size=2)
        np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), bicycle_rhs(x, u, p), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(g(x, u)).ravel(), rk4_step(x, u, p, 0.1),
                                   rtol=1e-10)


def test_vectorised_numpy():
    p = VehicleParams()
    x = np.tile(np.array([1.0, 2, 3, 0.1, 0.2, 0.05, 0.02, 0.3])[:, None], (1, 4))
    out = bicycle_rhs(x, np.zeros((2, 4)), p)
    assert out.shape == (8, 4)
    np.testing.assert_allclose(out[:, 0], bicycle_rhs(x[:, 0], np.zeros(2), p))


def test_ten_substeps_are_stable_at_one_mps():
    p = VehicleParams()
    assert min_stable_substeps(p, 0.95, 0.1) <= 10
    x = np.array([50.0, 35, 1.0, 0.3, 0, 0.5, 0.3, 0])
    for _ in range(50):
        x = rk4_step(x, np.zeros(2), p, 0.1)
        x[2] = 1.0
    assert np.all(np.isfinite(x)) and abs(x[3]) < 1.0


def test_bad_integration_settings():
    with pytest.raises(VehicleParamError, match='substeps'):
        rk4_step(np.ones(8), np.zeros(2), VehicleParams(), 0.1, substeps=0)


def test_importing_the_model_imports_no_casadi_and_no_ros():
    code = ('import sys, road2track_core.vehicle as v, numpy as np\n'
            'v.rk4_step(np.array([0, 0, 5.0, 0, 0, 0, 0.01, 0]), np.zeros(2), v.VehicleParams(),'
            ' 0.1)\n'
            'print(",".join(m for m in ("casadi", "rclpy") if m in sys.modules))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'imported: {out.stdout.strip()}'
