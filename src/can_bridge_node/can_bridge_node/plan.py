"""The bridge's plan inputs: a received ``Plan`` message and the plan file to expect.

The plan type and its hash are :mod:`road2track_core.plan` (:class:`TrackPlan`, the same type
the planner writes).  A message becomes a plan with its ``sha256`` field kept as
``declared_sha256``; :meth:`BridgeCore.offer_plan` refuses it unless its points hash to that
(and to the expected SHA-256), and unless its ``area_sha256`` names the bridge's test area
(:func:`area_sha256_of_msg`).  Every function raises the bridge's :class:`ConfigError`.
"""

from __future__ import annotations

import os
from typing import Any

from can_bridge_node.errors import ConfigError
from road2track_core import PlanError, TrackPlan, parse_sha256, plan_from_points
from road2track_core.io import load_plan


def plan_from_msg(msg: Any) -> TrackPlan:
    """Build a :class:`TrackPlan` from a ``road2track_interfaces/Plan`` message (or look-alike).

    :raises ConfigError: no points, non-finite values or a broken time grid.
    """
    try:
        return plan_from_points(msg.points, ts_s=msg.ts_s, plan_id=str(msg.plan_id),
                                declared_sha256=str(msg.sha256), source='topic plan')
    except PlanError as e:
        raise ConfigError(f'plan message refused: {e}') from e


def area_sha256_of_msg(msg: Any) -> str:
    """Return the ``area_sha256`` field of a ``Plan`` message ('' if it has none).

    '' (older recordings and look-alikes have no such field) means the paper's rectangle.

    :raises ConfigError: the field is not a SHA-256.
    """
    return normalize_sha256(str(getattr(msg, 'area_sha256', '') or ''), 'plan area_sha256')


def load_expected_plan(path: str | os.PathLike) -> TrackPlan:
    """Return the plan file at ``path`` (plan MCAP or CSV), its area included if it has one.

    :raises ConfigError: the file cannot be loaded or fails its own hash checks.
    """
    try:
        return load_plan(path)
    except (OSError, ValueError, LookupError) as e:
        raise ConfigError(f'plan.expected_file {path}: cannot load: {e}') from e


def expected_sha256_of_file(path: str | os.PathLike) -> str:
    """Return the SHA-256 of the plan file at ``path`` (plan MCAP or CSV).

    :raises ConfigError: the file cannot be loaded or fails its own hash check.
    """
    return load_expected_plan(path).sha256


def normalize_sha256(value: str, where: str) -> str:
    """Return ``value`` as 64 lower-case hex digits, or '' for ''.

    :raises ConfigError: anything else.
    """
    try:
        return parse_sha256(value, where)
    except PlanError as e:
        raise ConfigError(str(e)) from e
