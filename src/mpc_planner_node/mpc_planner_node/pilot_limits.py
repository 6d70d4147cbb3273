"""A corrected plan within the vehicle's limits and the planner's guarantees (re-plans).

:func:`mpc_planner_node.pilot.plan_with_pilots` plans the corrected road through
:func:`plan_within_limits`: a plan over the CAN bridge's acceleration limits is made again
with less headroom, and one that breaks a guarantee (the track margin) with less boost, near
the points off the margin first, then everywhere.  Plain Python (no ROS).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from mpc_planner_node.pipeline import plan_references
from mpc_planner_node.planner import margin_points

if TYPE_CHECKING:
    from mpc_planner_node.pilot import Correction, PilotSettings
    from mpc_planner_node.reference import Reference

#: Re-plans when a corrected plan overshoots the acceleration limits or breaks a guarantee.
LIMIT_REPLANS = 2
#: A plan that left the track margin is made again with half the boost first only in the
#: frames from this long before its first point off the margin to its last [s]: the boost
#: that put the car there came in the seconds before (:func:`_halve_boost_near`).
MARGIN_LOOKBACK_S = 45.0


def _ay_cap(configured: float | None, s: PilotSettings) -> float:
    """The dose gains' ``a_y`` cap of a corrected plan: the headroom of the limit, or lower."""
    cap = s.headroom * s.max_abs_ay_mps2
    return cap if configured is None else min(cap, configured)


def plan_within_limits(ref: Reference, corr: Correction, cfg: Any, plan_id: str | None,
                        progress: Any) -> tuple[Any, dict[str, int]]:
    """Plan the corrected road; re-plan (at most :data:`LIMIT_REPLANS` times) over a limit.

    The plan overshoots its reference a little (edges, the speed floor): where it overshoots
    a limit the headroom is lowered by what it overshot; a plan that breaks one of the
    planner's guarantees is made again with the gains halved in the log (``sqrt``: half the
    boost): first, when it only left the track margin, in the frames before and at the points
    off the margin (:func:`_halve_boost_near`), then everywhere.  The plan kept is the best:
    without violations if any is, then nearest the limits.

    The dose gains of the planner boost ``a_y`` no higher than the same headroom of the limit
    (``reference.dose_ay_max_mps2``): they act on the pre-compensated road and would undo it.

    :returns: the plan's output and ``{'plans': made, 'chosen': which}``.
    """
    best = None
    local_done = False
    for retry in range(LIMIT_REPLANS + 1):
        s = corr.settings
        capped = dataclasses.replace(cfg, reference=dataclasses.replace(
            cfg.reference, dose_ay_max_mps2=_ay_cap(cfg.reference.dose_ay_max_mps2, s)))
        out = plan_references([corr.apply(ref)], capped, align='time', plan_id=plan_id,
                              progress=progress)
        plan = out.result.plan
        over = max(float(np.max(np.abs(plan.ax_mps2))) / s.max_abs_ax_mps2,
                   float(np.max(np.abs(plan.ay_mps2))) / s.max_abs_ay_mps2)
        bad = bool(out.report.get('violations'))  # e.g. off the track: boost less
        if best is None or (bad, over) < (best[0], best[1]):
            best = (bad, over, out, s, {a: g.copy() for a, g in corr.gains.items()}, retry)
        if over <= 1.0 and not bad:
            break
        if over > 1.0:
            corr.settings = dataclasses.replace(s, headroom=max(0.1, s.headroom / over * 0.97))
        if bad:
            off = None if local_done else _off_margin_times(out, cfg)
            if off is not None:
                _halve_boost_near(corr, off)
                local_done = True
            else:
                corr.gains = {a: np.sqrt(g) for a, g in corr.gains.items()}
    _, _, out, corr.settings, corr.gains, chosen = best
    return out, {'plans': retry + 1, 'chosen': chosen + 1}


def _off_margin_times(out: Any, cfg: Any) -> np.ndarray | None:
    """Return the times [s] of the plan's points inside the track margin.

    None when it has no violation, or another kind as well: that halves the boost everywhere.
    """
    violations = out.report.get('violations') or []
    if not violations or not all('margin' in v for v in violations):
        return None
    plan = out.result.plan
    bad = margin_points(plan, cfg)
    return plan.t_s[bad] if bad.size else None


def _halve_boost_near(corr: Correction, times_s: np.ndarray) -> None:
    """Halve the boost (the gains' square root) in the frames near ``times_s``.

    The frames are those that overlap the stretch from :data:`MARGIN_LOOKBACK_S` before the
    first of ``times_s`` to its last.  Before, a plan off the margin was made again with half
    the boost over the whole drive: whether a pilot run led there depended on a hair (the
    bundled drive with the sloppier follower), and such a run's ride kept 10 % less MSDV_y.
    """
    hop_s = corr.frames.nperseg // 2 / corr.frames.fs_hz
    half_s = corr.frames.nperseg / corr.frames.fs_hz / 2
    lo, hi = float(times_s.min()) - MARGIN_LOOKBACK_S, float(times_s.max())
    for a, g in corr.gains.items():
        centres = np.arange(g.shape[1]) * hop_s
        near = (centres + half_s > lo) & (centres - half_s < hi)
        g = g.copy()
        g[:, near] = np.sqrt(g[:, near])
        corr.gains[a] = g
