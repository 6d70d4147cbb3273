"""Small helpers for tests, benchmarks and demos: synthetic plans inside the track."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
import math
import time

import numpy as np

from road2track_core.plan import FLOAT_FIELDS, TrackPlan


def circle_plan(n: int = 600, ts_s: float = 0.1, v_mps: float = 3.0, cx_m: float = 60.0,
                cy_m: float = 40.0, radius_m: float = 20.0, plan_id: str = 'circle',
                stop_at: tuple[int, int] | None = None) -> TrackPlan:
    """Return a counter-clockwise circle plan starting at its lowest point heading +X.

    :param stop_at: ``(first, last)`` indices of a standstill (speed 0, ``stop`` true).
    """
    t = np.arange(n) * ts_s
    v = np.full(n, float(v_mps))
    if stop_at is not None:
        a, b = stop_at
        v[a:b + 1] = 0.0
    s = np.concatenate([[0.0], np.cumsum(v[:-1] * ts_s)])
    th = s / radius_m - math.pi / 2
    cols = {
        't_s': t, 'x_m': cx_m + radius_m * np.cos(th), 'y_m': cy_m + radius_m * np.sin(th),
        'psi_rad': th + math.pi / 2, 'v_mps': v, 'ax_mps2': np.zeros(n),
        'ay_mps2': v ** 2 / radius_m, 'curvature_1pm': np.full(n, 1.0 / radius_m)}
    stop = v == 0.0
    plan = TrackPlan(**cols, stop=stop, ts_s=ts_s, plan_id=plan_id)
    return replace(plan, declared_sha256=plan.sha256)


def with_changes(plan: TrackPlan, **cols: np.ndarray) -> TrackPlan:
    """Return a copy of ``plan`` with some columns replaced and a matching declared SHA-256."""
    new = replace(plan, **{k: v for k, v in cols.items() if k in FLOAT_FIELDS + ('stop',)})
    return replace(new, declared_sha256=new.sha256)


class FakePoint:
    """A ``PlanPoint`` look-alike (for :func:`plan_from_msg` without ROS)."""

    def __init__(self, **kw: float) -> None:
        self.__dict__.update(kw)


class FakePlanMsg:
    """A ``Plan`` message look-alike built from a :class:`TrackPlan`."""

    def __init__(self, plan: TrackPlan, sha256: str | None = None) -> None:
        self.plan_id = plan.plan_id
        self.sha256 = plan.sha256 if sha256 is None else sha256
        self.ts_s = plan.ts_s
        self.points = [FakePoint(**plan.point(i)) for i in range(len(plan))]


def wait_until(pred: Callable[[], object], timeout: float, poll_s: float = 0.02) -> bool:
    """Poll ``pred`` until it is true or ``timeout`` [s] of wall time passed; return its value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return bool(pred())
