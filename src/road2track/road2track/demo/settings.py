"""What the demo is asked to do and what it returns: :class:`DemoSettings`, :class:`DemoResult`.

Plain Python: the settings check their own values (and a ``--sim-params`` file) before any
node starts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
from typing import Any

import yaml

from road2track.errors import ConfigError, Error
from road2track_core import PlanError
from road2track_core.io import load_plan
from road2track_core.io.files import check_output_folder, check_own_folder

#: Participant id of the demo (on-road drive and simulated test-track run).
PARTICIPANT = 'P00'


#: The recording of the closed-loop drive, in the demo's folder.
RUN_NAME = 'run'  # a rosbag2 bag directory: run/metadata.yaml, run/run_0.mcap


class DemoError(Error, RuntimeError):
    """The demo could not finish (a component missing or failing); the message says which."""


class InputError(Error, ConfigError):
    """A file the demo was given is not what it needs (the message names it): exit status 2."""


@dataclass(frozen=True)
class DemoSettings:
    """What the demo does.

    :param out_dir: folder for every file of the run.
    :param duration_s: length of the on-road drive to recreate [s] (20-1800).
    :param seed: seed of the synthetic on-road drive.
    :param drive: a real on-road recording (bag or MCAP with ``vehicle/state``, or a CSV in the
        planner's format ``t, ax, ay[, v, yaw_rate]``) instead of the synthetic drive; its
        first ``duration_s`` are used.
    :param profile: susceptibility profile of the scripted participant.
    :param extra_time_s: the drive may last this much longer than the plan before the demo
        gives up [s] (stops take longer on the track).
    :param start_timeout_s: time allowed for the nodes to come up [s].
    :param speed: None: real time on the wall clock (as on the car); a factor (also < 1, 0 as
        fast as the nodes allow): simulated time, ``/clock`` from ``clock_node`` in lock-step
        with the vehicle, the bridge and the planner, every node with ``use_sim_time``.
    :param plan_cache: a folder of plans made before (:func:`cached_plan`): the plan of this
        on-road drive is taken from there if the planner's code is the same, else made and
        kept there. None: always plan.
    :param plan: drive this plan file instead of planning (the on-road drive of the table is
        ``drive``, else the plan's own reference, found beside the plan file).
    :param sim_params: a ROS parameter file for the simulated vehicle: its ``follower.*`` and
        ``vehicle.*`` parameters (:func:`load_sim_params`), e.g. a follower like the car's.
    :param area: the test area (``road2track plan --area``: GeoJSON, a WGS84 Polygon whose
        holes are no-go zones, or a local metric YAML polygon): the plan is made on it and the
        simulated vehicle and the bridge's geofence use it. None: the paper's 175 m x 70 m
        rectangle, or with ``plan`` the plan's own area. With ``plan``, it must be the area the
        plan was made on (same SHA-256).
    :param area_frame: the metric frame of a GeoJSON ``area`` (``enu``, the default, or
        ``utm``), as ``road2track plan --area-frame``.

    ``duration_s`` None: the plan's length with ``plan``, the whole drive with ``drive``, else
    :data:`DEFAULT_DURATION_S`.
    """

    out_dir: Path
    duration_s: float | None = None
    seed: int = 1
    drive: Path | None = None
    profile: str = 'medium'
    extra_time_s: float = 60.0
    start_timeout_s: float = 60.0
    speed: float | None = None
    plan_cache: Path | None = None
    plan: Path | None = None
    sim_params: Path | None = None
    area: Path | None = None
    area_frame: str | None = None

    def __post_init__(self) -> None:
        if self.duration_s is not None and not 20.0 <= self.duration_s <= 1800.0:
            raise ValueError(f'duration_s: expected 20-1800 s, got {self.duration_s}')
        if self.drive is not None and not Path(self.drive).exists():
            raise FileNotFoundError(f'drive: no such recording: {self.drive}')
        if self.plan is not None and not Path(self.plan).is_file():
            raise FileNotFoundError(f'--plan: no such plan file: {self.plan}')
        if self.sim_params is not None:
            load_sim_params(Path(self.sim_params))
        check_area(self)
        if self.speed is not None and not (math.isfinite(self.speed)
                                           and 0 <= self.speed <= 1000):
            raise ValueError(f'speed: expected a rate factor 0-1000 (0: as fast as possible), '
                             f'got {self.speed}')
        if self.extra_time_s < 0 or self.start_timeout_s <= 0:
            raise ValueError('extra_time_s must be >= 0 and start_timeout_s > 0, got '
                             f'{self.extra_time_s}, {self.start_timeout_s}')

        # a folder that holds a user's files is refused (FileCheckError, a ValueError)
        check_output_folder('-o', self.out_dir)
        check_own_folder('-o', self.out_dir, 'demo')


#: The metric frames of a GeoJSON area (``road2track plan --area-frame``).
AREA_FRAMES = ('enu', 'utm')


def _one_line(e: BaseException, path: Path) -> str:
    """Return the first line of ``e``'s message without a leading ``path:`` or ``track:``."""
    text = (str(e).splitlines() or [type(e).__name__])[0]
    for prefix in ('track.area: ', 'track: ', f'{path}: ', 'area file not found: '):
        text = text.removeprefix(prefix)
    return text


def planner_config(settings: DemoSettings) -> Any:
    """Return the planner configuration of ``settings.area`` (None without an area).

    The same as ``road2track plan --area FILE [--area-frame F]``: the paper's planner settings
    on that area (:func:`mpc_planner_node.config.load_config`), the area checked in full (a
    valid polygon, room to turn, a start inside).

    :raises InputError: the area file is missing, malformed or cannot hold a drive (one line
        naming the file).
    """
    if settings.area is None:
        return None
    # lazy: the planner's configuration module (numpy, shapely) only when an area is given
    from mpc_planner_node import load_config

    path = Path(settings.area)
    if not path.is_file():
        raise InputError(f'--area {path}: no such area file')
    try:
        return load_config(None, area=path, frame=settings.area_frame)
    except (ValueError, OSError) as e:  # ConfigError / AreaError are ValueErrors
        raise InputError(f'--area {path}: {_one_line(e, path)}') from e


def demo_area(settings: DemoSettings) -> Any:
    """Return the test area of ``settings.area`` (:class:`road2track_core.area.Area`) or None."""
    cfg = planner_config(settings)
    return None if cfg is None else cfg.track.shape


def check_area(settings: DemoSettings) -> None:
    """Check ``area`` and ``area_frame``; with a ``plan``, that it was made on that area.

    :raises InputError: a bad frame, a frame without an area, a bad area file, or a plan made
        for another area (both hashes named).
    """
    if settings.area_frame is not None and settings.area_frame not in AREA_FRAMES:
        raise InputError(f'--area-frame: expected one of {", ".join(AREA_FRAMES)}, got '
                         f'{settings.area_frame!r}')
    if settings.area is None:
        if settings.area_frame is not None:
            raise InputError('--area-frame: needs --area FILE (the frame of a GeoJSON area)')
        return
    area = demo_area(settings)
    if settings.plan is None:
        return
    try:
        plan_area = load_plan(settings.plan).test_area
    except (PlanError, OSError) as e:
        raise InputError(f'--plan {settings.plan}: {_one_line(e, Path(settings.plan))}') from e
    if plan_area.sha256 != area.sha256:
        raise InputError(f'--area {settings.area} is area {area.sha256[:12]}... but --plan '
                         f'{settings.plan} was made for area {plan_area.sha256[:12]}... '
                         f'({plan_area.describe()}); plan on this area, or drop --area')


#: Length of the synthetic on-road drive when no duration is given [s].
DEFAULT_DURATION_S = 180.0


#: Parameter groups of the simulated vehicle a ``sim_params`` file may set.
SIM_PARAM_GROUPS = ('follower.', 'vehicle.')


def _flatten(d: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def load_sim_params(path: Path) -> dict[str, Any]:
    """Read the simulated vehicle's ``follower.*`` and ``vehicle.*`` parameters from a file.

    The file is a ROS parameter file (``<node name or /**>: {ros__parameters: {...}}``, dotted
    or nested names); each parameter must be one of ``vehicle_sim_node``'s in those groups, a
    number inside its declared range.

    :raises ValueError: the file is not such a file, or a parameter is unknown, of another
        group, not a number or out of range (the message names the file and the parameter).
    :raises FileNotFoundError: no such file.
    """
    # lazy: the simulated vehicle's rclpy node module (the settings stay importable without ROS)
    from vehicle_sim_node.node import PARAMS

    where = f'--sim-params {path}'
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as e:
        raise ValueError(f'{where}: not YAML ({str(e).splitlines()[0]})') from e
    blocks = [v.get('ros__parameters') for v in doc.values()
              if isinstance(v, dict)] if isinstance(doc, dict) else []
    if not blocks or not all(isinstance(b, dict) for b in blocks):
        raise ValueError(f'{where}: expected a ROS parameter file (<node>: ros__parameters: '
                         '{follower.lookahead_min_m: 3.0, ...})')
    rows = {p.name: p for p in PARAMS if p.name.startswith(SIM_PARAM_GROUPS)}
    params: dict[str, Any] = {}
    for b in blocks:
        params.update(_flatten(b))
    for name, value in params.items():
        p = rows.get(name)
        if p is None:
            raise ValueError(f'{where}: {name} is not a parameter of the simulated vehicle\'s '
                             f'follower or model (expected one of {", ".join(sorted(rows))})')
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
            value)
        lo = -math.inf if p.min_value is None else p.min_value
        hi = math.inf if p.max_value is None else p.max_value
        if name.startswith('vehicle.'):
            lo = max(lo, 1e-9)  # masses, inertia, lengths, stiffnesses
        if not ok or not lo <= value <= hi:
            raise ValueError(f'{where}: {name} = {value!r}; expected a number in [{lo:g}, '
                             f'{hi:g}] ({p.description})')
        params[name] = float(value)
    return params


@dataclass
class DemoResult:
    """Everything the demo produced."""

    out_dir: Path
    onroad: Path
    plan: Path
    run: Path
    figure: Path
    table: Any = None
    table_text: str = ''
    drive: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    participant: str = PARTICIPANT
    area: str = ''

    def summary(self) -> dict[str, Any]:
        """Return a JSON-ready summary (paths, drive statistics, the table)."""
        table = [] if self.table is None else json.loads(self.table.to_json(orient='records'))
        return {'files': self.files, 'drive': self.drive, 'msdv_table': table,
                'notes': self.notes, 'area': self.area}


Progress = Callable[[str], None]
