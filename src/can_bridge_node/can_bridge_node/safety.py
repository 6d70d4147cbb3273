"""Safety limits checked on every path, speed and command frame before it is sent."""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math

from can_bridge_node.errors import ConfigError, SafetyError
from road2track_core.params import Param, check_fields

#: tolerance for the track bounds (solver round-off, frame quantisation of 0.005 m) [m]
POSITION_TOL_M = 0.005
#: tolerance for speed quantisation in the frames (0.01 m/s steps) [m/s]
SPEED_TOL_MPS = 0.006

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
)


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
    :param margin_m: distance every path point must keep inside the bounds [m].
    """

    max_speed_mps: float = 11.1
    max_abs_ax_mps2: float = 4.1
    max_abs_ay_mps2: float = 4.5
    x_min_m: float = 0.0
    x_max_m: float = 175.0
    y_min_m: float = 0.0
    y_max_m: float = 70.0
    margin_m: float = 0.0

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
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

    def check_position(self, x: float, y: float, what: str) -> None:
        """:raises SafetyError: (x, y) is outside the bounds shrunk by the margin."""
        lo_x, hi_x = self.x_min_m + self.margin_m, self.x_max_m - self.margin_m
        lo_y, hi_y = self.y_min_m + self.margin_m, self.y_max_m - self.margin_m
        if not (math.isfinite(x) and lo_x - POSITION_TOL_M <= x <= hi_x + POSITION_TOL_M):
            raise SafetyError(f'{what}: X = {x:.3f} m is outside [{lo_x:g}, {hi_x:g}] m '
                              f'(track bounds with a {self.margin_m:g} m margin)')
        if not (math.isfinite(y) and lo_y - POSITION_TOL_M <= y <= hi_y + POSITION_TOL_M):
            raise SafetyError(f'{what}: Y = {y:.3f} m is outside [{lo_y:g}, {hi_y:g}] m '
                              f'(track bounds with a {self.margin_m:g} m margin)')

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
