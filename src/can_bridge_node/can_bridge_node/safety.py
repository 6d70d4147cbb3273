"""Safety limits checked on every path, speed and command frame before it is sent.

**The test area.** Every streamed point must keep ``safety.margin_m`` inside the bridge's test
area: by default the axis-aligned box ``safety.{x,y}_{min,max}_m`` (the paper's 175 m x 70 m
rectangle), or a polygon with no-go zones (:class:`road2track_core.area.Area`, checked by
:class:`~can_bridge_node.geofence.Geofence`) from ``safety.area_file`` or from the area
recorded in ``plan.expected_file`` (:func:`configured_area`).  The area's SHA-256
(:attr:`SafetyLimits.area_sha256`) is what a plan's ``area_sha256`` must equal.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math

from can_bridge_node.errors import ConfigError, SafetyError
from can_bridge_node.geofence import Geofence
from can_bridge_node.plan import normalize_sha256
from road2track_core import Param, check_fields
from road2track_core.area import Area, AreaError, load_area

#: tolerance for the track bounds (solver round-off, frame quantisation of 0.005 m) [m]
POSITION_TOL_M = 0.005
#: tolerance for speed quantisation in the frames (0.01 m/s steps) [m/s]
SPEED_TOL_MPS = 0.006
#: the metric frames a GeoJSON ``safety.area_file`` may be projected into
AREA_FRAMES = ('enu', 'utm')

RO = True
#: The ``safety.*`` parameters: the one place of their names, defaults, ranges and descriptions
#: (the node declares them, :class:`SafetyLimits` checks its fields against them).
SAFETY_PARAMS = (
    Param('safety.max_speed_mps', 11.1, 'largest speed ever sent [m/s] (paper: 11.1)', RO,
          0.1, 60.0, field='max_speed_mps'),
    Param('safety.max_abs_ax_mps2', 4.1, 'largest |longitudinal acceleration| of a streamed '
          'plan point [m/s^2]', RO, 0.1, 20.0, field='max_abs_ax_mps2'),
    Param('safety.max_abs_ay_mps2', 4.5, 'largest |lateral acceleration| of a streamed plan '
          'point [m/s^2]', RO, 0.1, 20.0, field='max_abs_ay_mps2'),
    Param('safety.x_min_m', 0.0, 'track bound, X minimum [m] (track frame)', RO,
          field='x_min_m'),
    Param('safety.x_max_m', 175.0, 'track bound, X maximum [m]', RO, field='x_max_m'),
    Param('safety.y_min_m', 0.0, 'track bound, Y minimum [m]', RO, field='y_min_m'),
    Param('safety.y_max_m', 70.0, 'track bound, Y maximum [m]', RO, field='y_max_m'),
    Param('safety.margin_m', 0.0, 'distance every streamed point keeps inside the bounds [m]',
          RO, 0.0, 30.0, field='margin_m'),
    Param('safety.expected_area_sha256', '', 'SHA-256 (64 hex digits) the guarded area must '
          'have; empty: not checked', RO, field='expected_area_sha256'),
)
#: The rows that choose the test area (:func:`configured_area` reads them; the node declares
#: them beside :data:`SAFETY_PARAMS`).
AREA_PARAMS = (
    Param('safety.area_file', '', 'test area the bridge guards and streams plans for: GeoJSON '
          '(WGS84) or a YAML polygon with no-go zones, as road2track plan --area; empty: the '
          'area recorded in plan.expected_file, else the safety.x/y box', RO),
    Param('safety.area_frame', 'enu', 'metric frame of a GeoJSON safety.area_file: enu or utm '
          '(as road2track plan --area-frame)', RO),
)
#: the numeric fields of :class:`SafetyLimits`
NUMBERS = ('max_speed_mps', 'max_abs_ax_mps2', 'max_abs_ay_mps2', 'x_min_m', 'x_max_m',
           'y_min_m', 'y_max_m', 'margin_m')
#: the box fields that describe the area only when no polygon is configured
BOX = ('x_min_m', 'x_max_m', 'y_min_m', 'y_max_m')


@dataclass(frozen=True)
class SafetyLimits:
    """What the bridge may ever send (defaults: the paper's bounds and track).

    :param max_speed_mps: largest speed in a path point or speed request [m/s] (paper: 11.1).
    :param max_abs_ax_mps2: largest |longitudinal acceleration| of a plan point [m/s^2]
        (paper: a_x in [-4.1, 2.5]).
    :param max_abs_ay_mps2: largest |lateral acceleration| of a plan point [m/s^2].
    :param x_min_m: track bound [m] (track frame, origin at the lower-left corner).
    :param x_max_m: track bound [m] (paper: 175).
    :param y_min_m: track bound [m].
    :param y_max_m: track bound [m] (paper: 70).
    :param margin_m: distance every path point must keep inside the bounds (or the area) [m].
    :param area: the test area (None: the box of the four bounds).  An area equal to that box
        is kept as None (the box check); any other needs the bounds at their defaults.
    :param expected_area_sha256: the SHA-256 the area must have ('' = not checked).
    :raises ConfigError: a bad number, no room inside the margin, an area beside moved bounds,
        or an area whose hash is not the expected one (both hashes named).
    """

    max_speed_mps: float = 11.1
    max_abs_ax_mps2: float = 4.1
    max_abs_ay_mps2: float = 4.5
    x_min_m: float = 0.0
    x_max_m: float = 175.0
    y_min_m: float = 0.0
    y_max_m: float = 70.0
    margin_m: float = 0.0
    area: Area | None = None
    expected_area_sha256: str = ''

    def __post_init__(self) -> None:
        for k in NUMBERS:
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f'{k} (parameter safety.{k}): expected a finite number, '
                                  f'got {v!r}')
        check_fields(self, SAFETY_PARAMS, ConfigError)
        if self.x_max_m - self.x_min_m <= 2 * self.margin_m:
            raise ConfigError(f'safety: x bounds [{self.x_min_m}, {self.x_max_m}] leave no room '
                              f'inside a margin of {self.margin_m} m')
        if self.y_max_m - self.y_min_m <= 2 * self.margin_m:
            raise ConfigError(f'safety: y bounds [{self.y_min_m}, {self.y_max_m}] leave no room '
                              f'inside a margin of {self.margin_m} m')
        self._check_area()

    def _check_area(self) -> None:
        where = 'safety.expected_area_sha256'
        want = normalize_sha256(self.expected_area_sha256, where)
        object.__setattr__(self, 'expected_area_sha256', want)
        if self.area is not None and self.area.sha256 == self.box.sha256:
            object.__setattr__(self, 'area', None)   # the box itself: the box check
        if self.area is not None:
            moved = [f'safety.{k}' for k in BOX
                     if getattr(self, k) != SafetyLimits.__dataclass_fields__[k].default]
            if moved:
                raise ConfigError(f'{", ".join(moved)}: the box bounds apply only without a '
                                  f'test area; the bridge guards {self.area.describe()}')
            if self.area.polygon.buffer(-self.margin_m).is_empty:
                raise ConfigError(f'safety.margin_m {self.margin_m:g} m leaves no room inside '
                                  f'the area ({self.area.describe()})')
        if want and want != self.area_sha256:
            raise ConfigError(f'{where} is {want} but the configured area '
                              f'({self.guarded.describe()}) has SHA-256 {self.area_sha256}')

    @cached_property
    def box(self) -> Area:
        """The box of the four bounds as an :class:`Area` (the paper's rectangle by default)."""
        return Area(((self.x_min_m, self.y_min_m), (self.x_max_m, self.y_min_m),
                     (self.x_max_m, self.y_max_m), (self.x_min_m, self.y_max_m)),
                    name='safety.x/y box')

    @property
    def guarded(self) -> Area:
        """The area every streamed point must be in: :attr:`area`, else :attr:`box`."""
        return self.area if self.area is not None else self.box

    @cached_property
    def area_sha256(self) -> str:
        """SHA-256 of the guarded area; a plan's ``area_sha256`` must equal it."""
        return self.guarded.sha256

    @cached_property
    def fence(self) -> Geofence | None:
        """The polygon check of :attr:`area` (None: the box check)."""
        if self.area is None:
            return None
        return Geofence(self.area, self.margin_m, POSITION_TOL_M)

    def check_position(self, x: float, y: float, what: str) -> None:
        """:raises SafetyError: (x, y) is outside the bounds (the area) shrunk by the margin."""
        fence = self.fence
        if fence is not None:
            if not fence.admits(x, y):
                raise SafetyError(f'{what}: ({x:.3f}, {y:.3f}) m is {fence.where(x, y)}; every '
                                  f'point keeps {self.margin_m:g} m inside {fence.describe()} '
                                  'and out of its no-go zones')
            return
        lo_x, hi_x = self.x_min_m + self.margin_m, self.x_max_m - self.margin_m
        lo_y, hi_y = self.y_min_m + self.margin_m, self.y_max_m - self.margin_m
        if not (math.isfinite(x) and lo_x - POSITION_TOL_M <= x <= hi_x + POSITION_TOL_M):
            raise SafetyError(f'{what}: X = {x:.3f} m is outside [{lo_x:g}, {hi_x:g}] m '
                              f'(track bounds with a {self.margin_m:g} m margin)')
        if not (math.isfinite(y) and lo_y - POSITION_TOL_M <= y <= hi_y + POSITION_TOL_M):
            raise SafetyError(f'{what}: Y = {y:.3f} m is outside [{lo_y:g}, {hi_y:g}] m '
                              f'(track bounds with a {self.margin_m:g} m margin)')

    def pose_problem(self, x: float, y: float, tol_m: float) -> str:
        """Why a vehicle at ``(x, y)`` must be stopped ('' = it is inside, ``tol_m`` admitted)."""
        fence = self.fence
        if fence is not None:
            if fence.pose_ok(x, y, tol_m):
                return ''
            return (f'vehicle at ({x:.2f}, {y:.2f}) m is more than {tol_m:g} m outside the '
                    f'drivable area ({fence.where(x, y)}, {fence.describe()})')
        if (self.x_min_m - tol_m <= x <= self.x_max_m + tol_m
                and self.y_min_m - tol_m <= y <= self.y_max_m + tol_m):
            return ''
        return f'vehicle at ({x:.2f}, {y:.2f}) m is more than {tol_m:g} m outside the track bounds'

    def check_speed(self, v: float, what: str) -> None:
        """:raises SafetyError: ``v`` is negative, non-finite or above the limit."""
        if not (math.isfinite(v) and -SPEED_TOL_MPS <= v <= self.max_speed_mps + SPEED_TOL_MPS):
            raise SafetyError(f'{what}: speed {v:.3f} m/s is outside [0, '
                              f'{self.max_speed_mps:g}] m/s')

    def check_accel(self, ax: float, ay: float, what: str) -> None:
        """:raises SafetyError: |ax| or |ay| is above its limit (or not finite)."""
        if not (math.isfinite(ax) and abs(ax) <= self.max_abs_ax_mps2):
            raise SafetyError(f'{what}: |a_x| = {abs(ax):.3f} m/s^2 is above '
                              f'{self.max_abs_ax_mps2:g} m/s^2')
        if not (math.isfinite(ay) and abs(ay) <= self.max_abs_ay_mps2):
            raise SafetyError(f'{what}: |a_y| = {abs(ay):.3f} m/s^2 is above '
                              f'{self.max_abs_ay_mps2:g} m/s^2')


def configured_area(area_file: str = '', frame: str = 'enu', plan_area: Area | None = None,
                    plan_file: str = '') -> Area | None:
    """Return the test area the bridge guards (None: the ``safety.x/y`` box).

    ``safety.area_file`` if given; else the area recorded in the expected plan file
    (``plan_area``, from ``plan.expected_file``); both given, they must be the same area.

    :raises ConfigError: the file is missing or malformed, the frame unknown, or the two
        areas differ (both hashes named).
    """
    if frame not in AREA_FRAMES:
        raise ConfigError(f'safety.area_frame: expected one of {AREA_FRAMES}, got {frame!r}')
    if not area_file:
        return plan_area
    try:
        area = load_area(area_file, frame=frame)
    except (AreaError, FileNotFoundError) as e:
        raise ConfigError(f'safety.area_file: {e}') from e
    if plan_area is not None and plan_area.sha256 != area.sha256:
        raise ConfigError(f'safety.area_file {area_file} is area {area.sha256} but '
                          f'plan.expected_file {plan_file} was made for area {plan_area.sha256}')
    return area
