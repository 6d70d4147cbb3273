"""The plan as the bridge streams it: arrays from a ``Plan`` message, identity and hash.

The plan's SHA-256 is the planner's (``mpc_planner_node.plan_io.TrackPlan.sha256``, over the
canonical point data).  :func:`content_sha256` recomputes it from the points with plan_io, so a
message whose ``sha256`` field does not match its own points is caught too; the check is
mandatory: without plan_io the bridge does not start (:func:`require_plan_hash`) and no plan is
accepted.  :func:`expected_sha256_of_file` loads a plan file to get the hash to expect.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import re
from typing import Any

import numpy as np

from can_bridge_node.errors import ConfigError

_HEX64 = re.compile(r'^[0-9a-f]{64}$')


@dataclass(frozen=True)
class PlanData:
    """A plan's points as arrays (track frame, SI), with its id and SHA-256."""

    plan_id: str
    sha256: str
    ts_s: float
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    v_mps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    curvature_1pm: np.ndarray
    stop: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def hash32(self) -> int:
        """The first 32 bits of the SHA-256 (sent in the heartbeat frame)."""
        return int(self.sha256[:8], 16) if _HEX64.match(self.sha256) else 0


def normalize_sha256(value: str, where: str) -> str:
    """Return ``value`` as 64 lower-case hex digits, or '' for ''.

    :raises ConfigError: anything else.
    """
    v = (value or '').strip().lower()
    if v and not _HEX64.match(v):
        raise ConfigError(f'{where}: expected 64 hex digits (a SHA-256), got {value!r}')
    return v


def plan_from_msg(msg: Any) -> PlanData:
    """Build :class:`PlanData` from a ``road2track_interfaces/Plan`` message (or look-alike).

    :raises ConfigError: no points, or non-finite values.
    """
    pts = list(msg.points)
    if not pts:
        raise ConfigError(f'plan {msg.plan_id!r} has no points')

    def arr(name: str, dtype: Any = float) -> np.ndarray:
        return np.array([getattr(p, name) for p in pts], dtype=dtype)

    cols = {k: arr(k) for k in ('t_s', 'x_m', 'y_m', 'psi_rad', 'v_mps', 'ax_mps2', 'ay_mps2',
                                'curvature_1pm')}
    for k, a in cols.items():
        if not np.all(np.isfinite(a)):
            raise ConfigError(f'plan {msg.plan_id!r}: {k} has non-finite values')
    return PlanData(plan_id=str(msg.plan_id), sha256=str(msg.sha256).strip().lower(),
                    ts_s=float(msg.ts_s), stop=arr('stop', bool), **cols)


def _points_sha256() -> Any:
    try:
        from mpc_planner_node.plan_io import points_sha256
    except ImportError as e:
        raise ConfigError(f'the plan hash cannot be checked: mpc_planner_node.plan_io does not '
                          f'import ({e}); the bridge accepts no plan without that check') from e
    return points_sha256


def require_plan_hash() -> None:
    """Check that plans can be hashed (call at configure / start).

    :raises ConfigError: ``mpc_planner_node.plan_io`` cannot be imported.
    """
    _points_sha256()


def content_sha256(plan: PlanData) -> str:
    """Recompute the plan's SHA-256 from its points with ``mpc_planner_node.plan_io``.

    :returns: the hex digest (lower case); never None.
    :raises ConfigError: plan_io cannot be imported (the plan must then be rejected).
    """
    points_sha256 = _points_sha256()
    return str(points_sha256(plan.t_s, plan.x_m, plan.y_m, plan.psi_rad, plan.v_mps,
                             plan.ax_mps2, plan.ay_mps2, plan.curvature_1pm, plan.stop)).lower()


def plan_from_track(tp: Any) -> PlanData:
    """Build :class:`PlanData` from a ``mpc_planner_node.plan_io.TrackPlan``."""
    return PlanData(plan_id=str(tp.plan_id), sha256=str(tp.sha256).lower(), ts_s=float(tp.ts_s),
                    t_s=np.asarray(tp.t_s, float), x_m=np.asarray(tp.x_m, float),
                    y_m=np.asarray(tp.y_m, float), psi_rad=np.asarray(tp.psi_rad, float),
                    v_mps=np.asarray(tp.v_mps, float), ax_mps2=np.asarray(tp.ax_mps2, float),
                    ay_mps2=np.asarray(tp.ay_mps2, float),
                    curvature_1pm=np.asarray(tp.curvature_1pm, float),
                    stop=np.asarray(tp.stop, bool))


def expected_sha256_of_file(path: str | os.PathLike) -> str:
    """Return the SHA-256 of the plan file at ``path`` (plan MCAP or CSV), via plan_io.

    :raises ConfigError: plan_io is not installed, or the file cannot be loaded.
    """
    try:
        from mpc_planner_node.plan_io import load_plan
    except ImportError as e:
        raise ConfigError('plan.expected_file needs mpc_planner_node.plan_io, which is not '
                          'installed; give plan.expected_sha256 instead') from e
    try:
        return str(load_plan(path).sha256).lower()
    except Exception as e:  # plan_io raises its own errors for bad files
        raise ConfigError(f'plan.expected_file {path}: cannot load: {e}') from e
