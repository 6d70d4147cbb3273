"""The paper's single-track (bicycle) vehicle model with linear tyres.

State ``x = [X, Y, vx, vy, psi, r, delta, ax]`` (track-frame position [m], body velocities [m/s],
heading [rad], yaw rate [rad/s], road-wheel steering angle [rad], longitudinal acceleration
[m/s^2]); input ``u = [ddelta, dax]`` (steering rate [rad/s], longitudinal jerk [m/s^3]).

Equations (paper, section "Vehicle model")::

    dX/dt  = vx cos(psi) - vy sin(psi)
    dY/dt  = vx sin(psi) + vy cos(psi)
    dvx/dt = ax - Fyf sin(delta) / m + vy r
    dvy/dt = (Fyf cos(delta) + Fyr) / m - vx r
    dpsi/dt = r
    dr/dt  = (lf Fyf cos(delta) - lr Fyr) / Izz
    ddelta/dt = ddelta,  dax/dt = dax
    Fyf = Cf tan(alpha_f),  alpha_f = delta - (vy + lf r) / vx
    Fyr = Cr tan(alpha_r),  alpha_r = -(vy - lr r) / vx

and the steady-state lateral acceleration ``ay = vx^2 delta / (lf + lr)`` that the planner tracks.

Every function takes ``lib`` (``numpy`` or ``casadi``) so the same code builds the CasADi MPC
(``mpc_planner_node.ocp``) and runs the numeric vehicle simulator (``vehicle_sim_node``).  With
numpy, ``x`` may be ``(8,)`` or ``(8, n)``.  Importing this module does not import casadi:
``lib`` is the caller's, and :func:`rk4_step` picks casadi only when handed a CasADi value.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
import sys
from typing import Any

import numpy as np

from road2track_core.errors import VehicleParamError
from road2track_core.params import Param, check_fields

#: Names of the state and input entries, in order.
STATE_NAMES = ('X', 'Y', 'vx', 'vy', 'psi', 'r', 'delta', 'ax')
INPUT_NAMES = ('ddelta', 'dax')
NX = len(STATE_NAMES)
NU = len(INPUT_NAMES)
IX, IY, IVX, IVY, IPSI, IR, IDELTA, IAX = range(NX)
IDDELTA, IDAX = range(NU)


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters of the bicycle model, SI units.

    Defaults are a VW e-Golf (2017-2020) with a driver: kerb mass ~1540 kg + 75 kg driver,
    wheelbase 2.63 m with ~60 % of the weight on the front axle (so the centre of gravity is
    ~1.05 m behind the front axle), yaw inertia ~2500 kg m^2 and a linear cornering stiffness of
    ~90 kN/rad per axle (two tyres).  The paper gives no vehicle parameters.

    :param m_kg: mass [kg].
    :param izz_kgm2: yaw moment of inertia [kg m^2].
    :param lf_m: centre of gravity to front axle [m].
    :param lr_m: centre of gravity to rear axle [m].
    :param cf_npr: front axle cornering stiffness [N/rad].
    :param cr_npr: rear axle cornering stiffness [N/rad].
    :raises VehicleParamError: a value is not a finite positive number.
    """

    m_kg: float = 1615.0
    izz_kgm2: float = 2500.0
    lf_m: float = 1.05
    lr_m: float = 1.58
    cf_npr: float = 90000.0
    cr_npr: float = 90000.0

    def __post_init__(self) -> None:
        check_fields(self, VEHICLE_PARAMS, VehicleParamError)
        for name, value in asdict(self).items():
            object.__setattr__(self, name, float(value))

    @property
    def wheelbase_m(self) -> float:
        """Wheelbase ``lf + lr`` [m]."""
        return self.lf_m + self.lr_m

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> VehicleParams:
        """Build from a mapping (e.g. the ``vehicle`` section of the planner YAML).

        :raises VehicleParamError: an unknown key or a bad value.
        """
        data = dict(data or {})
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise VehicleParamError(
                f'vehicle: unknown key(s) {unknown}; expected some of {sorted(known)}')
        return cls(**data)


#: The bicycle model's parameters as rows (``vehicle.<field>``): a node with a vehicle model
#: declares them (the simulated vehicle), :class:`VehicleParams` checks its fields against
#: them. The limits only keep out what no vehicle has (a mass <= 0, a 100 m axle distance).
VEHICLE_PARAMS = tuple(
    Param(f'vehicle.{name}', default, f'bicycle model: {name.rsplit("_", 1)[0]} '
          f'[{name.rsplit("_", 1)[1]}] (default VW e-Golf)', True, low, high, field=name)
    for name, default, low, high in (
        ('m_kg', 1615.0, 1.0, 1e6), ('izz_kgm2', 2500.0, 1.0, 1e8), ('lf_m', 1.05, 0.01, 100.0),
        ('lr_m', 1.58, 0.01, 100.0), ('cf_npr', 90000.0, 1.0, 1e8),
        ('cr_npr', 90000.0, 1.0, 1e8)))


def _is_casadi(lib: Any) -> bool:
    return hasattr(lib, 'vertcat')


def _lib_of(*values: Any) -> Any:
    for v in values:
        if type(v).__module__.startswith('casadi'):  # casadi is loaded: a value is its own
            return sys.modules['casadi']
    return np


def _stack(lib: Any, items: list) -> Any:
    if _is_casadi(lib):
        return lib.vertcat(*items)
    return np.stack(np.broadcast_arrays(*items))


def tyre_forces(x: Any, p: VehicleParams, lib: Any = np) -> tuple[Any, Any]:
    """Return the front and rear lateral tyre forces ``(Fyf, Fyr)`` [N] of state ``x``."""
    vx, vy, r, delta = x[IVX], x[IVY], x[IR], x[IDELTA]
    alpha_f = delta - (vy + p.lf_m * r) / vx
    alpha_r = -(vy - p.lr_m * r) / vx
    return p.cf_npr * lib.tan(alpha_f), p.cr_npr * lib.tan(alpha_r)


def bicycle_rhs(x: Any, u: Any, p: VehicleParams, lib: Any = np) -> Any:
    """Return ``dx/dt`` of the bicycle model (module docstring) for state ``x``, input ``u``.

    :param x: state ``[X, Y, vx, vy, psi, r, delta, ax]``; ``vx`` must not be 0 (the slip angles
        divide by it; the planner keeps ``vx >= 1 m/s``).
    :param u: input ``[ddelta, dax]``.
    :param p: vehicle parameters.
    :param lib: ``numpy`` or ``casadi``.
    """
    vx, vy, psi, r, delta, ax = x[IVX], x[IVY], x[IPSI], x[IR], x[IDELTA], x[IAX]
    fyf, fyr = tyre_forces(x, p, lib)
    cd, sd = lib.cos(delta), lib.sin(delta)
    cp, sp = lib.cos(psi), lib.sin(psi)
    return _stack(lib, [
        vx * cp - vy * sp,
        vx * sp + vy * cp,
        ax - fyf * sd / p.m_kg + vy * r,
        (fyf * cd + fyr) / p.m_kg - vx * r,
        r,
        (p.lf_m * fyf * cd - p.lr_m * fyr) / p.izz_kgm2,
        u[IDDELTA] + 0 * vx,
        u[IDAX] + 0 * vx,
    ])


def lateral_acceleration(x: Any, p: VehicleParams) -> Any:
    """Return the steady-state lateral acceleration ``vx^2 delta / (lf + lr)`` [m/s^2]."""
    return x[IVX] ** 2 * x[IDELTA] / p.wheelbase_m


def rk4_step(x: Any, u: Any, p: VehicleParams, dt: float, substeps: int = 10,
             lib: Any = None) -> Any:
    """Integrate the model over ``dt`` with ``substeps`` classic Runge-Kutta 4 steps, ``u`` held.

    The lateral dynamics are stiff at low speed (eigenvalues ~ -(Cf + Cr) / (m vx)), so the
    sub-step must stay below ~2.7 / |lambda|: 10 sub-steps per 0.1 s are enough down to ~1 m/s
    with the default parameters (:func:`min_stable_substeps` computes it).

    :param lib: ``numpy`` or ``casadi``; by default casadi if ``x`` or ``u`` is a CasADi type.
    :raises VehicleParamError: ``substeps`` < 1 or ``dt`` <= 0.
    """
    if int(substeps) < 1:
        raise VehicleParamError(f'substeps: expected an integer >= 1, got {substeps!r}')
    if not dt > 0:
        raise VehicleParamError(f'dt: expected > 0 s, got {dt!r}')
    h = dt / int(substeps)
    if lib is None:
        lib = _lib_of(x, u)
    if not _is_casadi(lib):
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
    for _ in range(int(substeps)):
        k1 = bicycle_rhs(x, u, p, lib)
        k2 = bicycle_rhs(x + h / 2 * k1, u, p, lib)
        k3 = bicycle_rhs(x + h / 2 * k2, u, p, lib)
        k4 = bicycle_rhs(x + h * k3, u, p, lib)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def lateral_eigenvalues(p: VehicleParams, vx: float) -> np.ndarray:
    """Return the eigenvalues [1/s] of the linear lateral dynamics (vy, r) at speed ``vx``."""
    cf, cr, m, izz, lf, lr = p.cf_npr, p.cr_npr, p.m_kg, p.izz_kgm2, p.lf_m, p.lr_m
    a = np.array([
        [-(cf + cr) / (m * vx), (-(cf * lf - cr * lr)) / (m * vx) - vx],
        [-(cf * lf - cr * lr) / (izz * vx), -(cf * lf**2 + cr * lr**2) / (izz * vx)],
    ])
    return np.linalg.eigvals(a)


def min_stable_substeps(p: VehicleParams, vx_min: float, dt: float) -> int:
    """Return the fewest RK4 sub-steps per ``dt`` that keep the lateral dynamics stable.

    Uses the real-axis RK4 stability limit |lambda h| <= 2.785 with a 10 % margin.
    """
    lam = np.max(np.abs(lateral_eigenvalues(p, vx_min)))
    return max(1, math.ceil(lam * dt / (2.785 * 0.9)))
