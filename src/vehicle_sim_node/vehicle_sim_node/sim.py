"""A simulated vehicle with its own path follower, on the suite's CAN interface (no ROS).

:class:`VehicleSim` plays the role of the test vehicle: it receives the bridge's frames
(path points, command, heartbeat; CRC and alive counter checked, bad frames counted and
ignored), follows the streamed path with a pure-pursuit steering controller and a speed
controller, and produces the 50 Hz vehicle-bus frames with sensor noise.  At a standstill of
the plan it stops and holds for the standstill's duration (its number of stop points times
the plan step of ``R2T_PlanInfo``), then pulls away.

Dynamics: the paper's bicycle model (:mod:`road2track_core.vehicle`, RK4) whenever
``vx >= dynamic_min_speed_mps``; below that (starting from and coming to a standstill, where
the model's slip angles divide by ``vx``) a kinematic single-track model.  The follower keeps
``vx >= min_speed_mps`` (the paper's 1 m/s) except for commanded stops: a stop request, a plan
standstill point, a stale command frame or the end of the streamed path.

The vehicle drives on a test area (:class:`road2track_core.area.Area`; by default the paper's
175 m x 70 m rectangle; :func:`area_of` reads the plan's own area from its file).  It refuses a
start pose outside it, records its distance to the nearest edge (no-go zones included), and
if it ever leaves the drivable area (crosses the boundary or enters a no-go zone) it stops
with a follower fault, as a car's own geofence would.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np

from road2track_core import Param, PlanError, check_fields
from road2track_core.area import Area, AreaError, load_area, paper_rectangle
from road2track_core.can import Codec, FrameError, UnknownFrameError, suite_codec
from road2track_core.io import load_plan
from road2track_core.vehicle import (
    IAX,
    IDELTA,
    IPSI,
    IR,
    IVX,
    IVY,
    IX,
    IY,
    VehicleParams,
    bicycle_rhs,
    min_stable_substeps,
    rk4_step,
)
from vehicle_sim_node.errors import ConfigError, Error  # noqa: F401 - the package's tree

#: The node's parameters that set :class:`SimSettings` fields: the one place of their names,
#: defaults, ranges and descriptions (``vehicle_sim_node`` declares them, the settings check
#: them). The defaults are the dataclass's (``test_sim.py`` checks it).
SIM_PARAMS = (
    Param('sim.rate_hz', 50.0, 'vehicle bus rate and simulation step [Hz]', True, 1, 1000,
          field='rate_hz'),
    Param('sim.x0_m', 15.0, 'start position X, track frame [m]', True, field='x0_m'),
    Param('sim.y0_m', 65.0, 'start position Y, track frame [m]', True, field='y0_m'),
    Param('sim.psi0_rad', 0.0, 'start heading, counter-clockwise from +X [rad]', True,
          field='psi0_rad'),
    Param('sim.area', '', "the test area: a plan file (.mcap / .csv: the plan's own area), an "
          "area file (GeoJSON, ENU frame, or a YAML polygon), or '' for the paper's "
          '175 m x 70 m rectangle; leaving it stops the vehicle with a follower fault', True),
    Param('follower.min_speed_mps', 1.0, "the follower's minimum speed while "
          'driving (commanded stops excepted) [m/s]', True, 0.1, 5.0, field='min_speed_mps'),
    Param('follower.lookahead_min_m', 2.0, 'pure-pursuit look-ahead at '
          'standstill [m]', True, 0.5, 20.0, field='lookahead_min_m'),
    Param('follower.lookahead_time_s', 0.4, 'pure-pursuit look-ahead per m/s '
          '[s]', True, 0.0, 5.0, field='lookahead_time_s'),
    Param('follower.speed_gain_1ps', 1.5, 'speed controller gain [1/s]', True,
          0.01, 20.0, field='speed_gain_1ps'),
    Param('follower.stop_decel_mps2', 2.5, 'deceleration on a stop request '
          '[m/s^2]', True, 0.1, 10.0, field='stop_decel_mps2'),
    Param('follower.command_timeout_s', 0.3, 'command frame silence after '
          'which the follower stops by itself [s]', True, 0.02, 10.0,
          field='command_timeout_s'),
    Param('noise.accel_mps2', 0.05, 'accelerometer noise, 1 sigma [m/s^2]', True,
          0.0, 5.0, field='noise_accel_mps2'),
    Param('noise.rate_radps', 0.002, 'gyro noise, 1 sigma [rad/s]', True, 0.0, 1.0,
          field='noise_rate_radps'),
    Param('noise.speed_mps', 0.01, 'speed noise, 1 sigma [m/s]', True, 0.0, 2.0,
          field='noise_speed_mps'),
    Param('noise.pos_m', 0.02, 'position noise, 1 sigma [m]', True, 0.0, 5.0,
          field='noise_pos_m'),
    Param('noise.heading_rad', 0.002, 'heading noise, 1 sigma [rad]', True,
          0.0, 1.0, field='noise_heading_rad'),
    Param('noise.seed', 1, 'random seed of the sensor noise', True, field='seed'),
)


@dataclass(frozen=True)
class SimSettings:
    """Settings of the simulated vehicle and its path follower (SI units).

    :param rate_hz: vehicle-bus frame rate and simulation step [Hz].
    :param x0_m: start position X [m] (paper: 15).
    :param y0_m: start position Y [m] (paper: 65).
    :param psi0_rad: start heading [rad].
    :param min_speed_mps: the follower's minimum speed while driving [m/s] (paper: 1).
    :param dynamic_min_speed_mps: below this the kinematic model is used [m/s].
    :param lookahead_min_m: pure-pursuit look-ahead at standstill [m].
    :param lookahead_time_s: pure-pursuit look-ahead per m/s of speed [s].
    :param speed_gain_1ps: speed controller gain [1/s].
    :param ax_min_mps2: strongest deceleration [m/s^2] (paper: -4.1).
    :param ax_max_mps2: strongest acceleration [m/s^2] (paper: 2.5).
    :param jerk_max_mps3: largest |jerk| of the actuator [m/s^3].
    :param steer_max_rad: road-wheel steering limit of the car [rad] (35 deg; the planner keeps
        its plans within the paper's 20 deg, so the follower has room to correct).
    :param steer_rate_max_radps: steering rate limit [rad/s].
    :param stop_decel_mps2: deceleration for a stop request [m/s^2].
    :param command_timeout_s: command frame silence after which the follower stops [s].
    :param noise_accel_mps2: accelerometer noise (1 sigma) [m/s^2].
    :param noise_rate_radps: gyro noise [rad/s].
    :param noise_speed_mps: speed noise [m/s].
    :param noise_pos_m: position noise [m].
    :param noise_heading_rad: heading noise [rad].
    :param seed: random seed of the noise.
    :param vehicle: bicycle-model parameters.
    :param area: the test area (``None``: the paper's 175 m x 70 m rectangle).
    """

    rate_hz: float = 50.0
    x0_m: float = 15.0
    y0_m: float = 65.0
    psi0_rad: float = 0.0
    min_speed_mps: float = 1.0
    dynamic_min_speed_mps: float = 0.9
    lookahead_min_m: float = 2.0
    lookahead_time_s: float = 0.4
    speed_gain_1ps: float = 1.5
    ax_min_mps2: float = -4.1
    ax_max_mps2: float = 2.5
    jerk_max_mps3: float = 10.0
    steer_max_rad: float = math.radians(35.0)
    steer_rate_max_radps: float = math.radians(40.0)
    stop_decel_mps2: float = 2.5
    command_timeout_s: float = 0.3
    noise_accel_mps2: float = 0.05
    noise_rate_radps: float = 0.002
    noise_speed_mps: float = 0.01
    noise_pos_m: float = 0.02
    noise_heading_rad: float = 0.002
    seed: int = 1
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    area: Area | None = None

    def __post_init__(self) -> None:
        check_fields(self, SIM_PARAMS, ConfigError)  # the node's rows; the rest follow
        if self.area is None:
            object.__setattr__(self, 'area', paper_rectangle())
        edge = float(self.area.edge_distance(self.x0_m, self.y0_m)[0])
        if not edge > 0:
            raise ConfigError(f'x0_m, y0_m: the start ({self.x0_m:g}, {self.y0_m:g}) m is '
                              f'{-edge:.1f} m outside the area ({self.area.describe()})')
        for k in ('dynamic_min_speed_mps', 'ax_max_mps2', 'jerk_max_mps3', 'steer_max_rad',
                  'steer_rate_max_radps'):  # not parameters of the node: no rows
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f'{k}: expected a number > 0, got {v!r}')
        if not self.ax_min_mps2 < 0:
            raise ConfigError(f'ax_min_mps2: expected < 0, got {self.ax_min_mps2}')


@dataclass
class PathPoint:
    """One path point as received (both halves merged)."""

    x: float = math.nan
    y: float = math.nan
    heading: float = math.nan
    speed: float = math.nan
    stop: bool = False

    @property
    def complete(self) -> bool:
        """True once both frames of the point arrived."""
        return math.isfinite(self.x) and math.isfinite(self.speed)


class VehicleSim:
    """The simulated vehicle (see the module docstring).

    :param settings: simulator settings.
    :param codec: the suite's codec (default :func:`suite_codec`).
    """

    def __init__(self, settings: SimSettings | None = None, codec: Codec | None = None) -> None:
        self.s = settings or SimSettings()
        self.codec = codec or suite_codec()
        self.p = self.s.vehicle
        self.dt = 1.0 / self.s.rate_hz
        self.substeps = max(2, min_stable_substeps(self.p, self.s.dynamic_min_speed_mps, self.dt))
        self.x = np.zeros(8)
        self.x[IX], self.x[IY], self.x[IPSI] = self.s.x0_m, self.s.y0_m, self.s.psi0_rad
        self.t = 0.0
        self.path: dict[int, PathPoint] = {}
        self.follow_index = 0
        self.engage_request = False
        self.stop_request = False
        self.stop_reason = 0
        self._cmd_time = -math.inf
        self.rx_counts = {'frames': 0, 'crc_errors': 0, 'dlc_errors': 0, 'other_errors': 0,
                          'counter_errors': 0, 'ignored': 0}
        self._last_counter: dict[str, int] = {}
        self._tx_counter: dict[str, int] = {}
        self._rng = np.random.default_rng(self.s.seed)
        self.meas_ax = 0.0
        self.meas_ay = 0.0
        self.fault = False
        #: largest distance from the path while driving [m], and the point index where
        self.max_cross_track_m = 0.0
        self.max_cross_track_index = 0
        self.engaged = False
        #: time between plan points [s] (R2T_PlanInfo; the paper's 0.1 s until received)
        self.plan_step_s = 0.1
        self._hold_until: float | None = None
        self.holds = 0
        self.area = self.s.area
        #: distance to the nearest edge of the area, now and the smallest so far [m]
        self.edge_m = float(self.area.edge_distance(self.s.x0_m, self.s.y0_m)[0])
        self.min_edge_m = self.edge_m
        #: ``(t, x, y)`` where the vehicle left the drivable area (``None``: it never did)
        self.left_area: tuple[float, float, float] | None = None

    # -- frames in ------------------------------------------------------------------------------
    def on_frame(self, frame_id: int, data: bytes | bytearray) -> None:
        """Use one frame from the suite (bad CRC / DLC / counter: counted, ignored)."""
        self.rx_counts['frames'] += 1
        try:
            name, v, counter = self.codec.decode(frame_id, data)
        except UnknownFrameError:
            self.rx_counts['ignored'] += 1
            return
        except FrameError as e:
            key = f'{e.kind}_errors'
            self.rx_counts[key if key in self.rx_counts else 'other_errors'] += 1
            return
        if not name.startswith('R2T_') or name == 'R2T_Keypad':
            self.rx_counts['ignored'] += 1
            return
        last = self._last_counter.get(name)
        self._last_counter[name] = counter
        if last is not None and counter == last:
            self.rx_counts['counter_errors'] += 1
            return
        if name == 'R2T_Command':
            self.engage_request = bool(v['EngageRequest'])
            self.stop_request = bool(v['StopRequest'])
            self.stop_reason = int(v['StopReason'])
            self._cmd_time = self.t
        elif name == 'R2T_PlanInfo':
            if v['PlanStep'] > 0:
                self.plan_step_s = float(v['PlanStep'])
        elif name == 'R2T_PathPos':
            pt = self.path.setdefault(int(v['PointIndex']), PathPoint())
            pt.x, pt.y = v['PosX'], v['PosY']
        elif name == 'R2T_PathVel':
            pt = self.path.setdefault(int(v['PointIndex']), PathPoint())
            pt.heading, pt.speed, pt.stop = v['Heading'], v['Speed'], bool(v['StopPoint'])

    # -- follower -------------------------------------------------------------------------------
    def _follow(self) -> tuple[float, float]:
        """Return (steering command [rad], speed target [m/s])."""
        x, y, psi, v = self.x[IX], self.x[IY], self.x[IPSI], max(self.x[IVX], 0.0)
        pts = self.path
        cmd_fresh = self.t - self._cmd_time <= self.s.command_timeout_s
        drive = self.engage_request and not self.stop_request and cmd_fresh
        self.engaged = drive
        if not pts:
            return self.x[IDELTA], 0.0
        best, best_d = self._nearest(x, y)
        if not math.isfinite(best_d):
            self.fault = True
            return self.x[IDELTA], 0.0
        self.follow_index = best
        if drive:
            ct = self._cross_track(best, x, y, math.sqrt(best_d))
            if ct > self.max_cross_track_m:
                self.max_cross_track_m = ct
                self.max_cross_track_index = best
        tx, ty = self._lookahead_point(best, x, y,
                                       self.s.lookahead_min_m + self.s.lookahead_time_s * v)
        end_of_path = pts.get(best + 1) is None or self.left_area is not None
        self.fault = end_of_path and drive
        dx, dy = tx - x, ty - y
        alpha = math.atan2(dy, dx) - psi
        dist = max(math.hypot(dx, dy), 1e-3)
        delta = math.atan2(2.0 * self.p.wheelbase_m * math.sin(alpha), dist)
        if not drive or end_of_path:
            return delta, 0.0
        return delta, self._speed_target(best)

    def _nearest(self, x: float, y: float) -> tuple[int, float]:
        """Return the followed point's index and its squared distance (inf: none complete)."""
        pts = self.path
        # nearest complete point, searched forward from the current index
        best, best_d = self.follow_index, math.inf
        held = pts.get(best) if self._hold_until is not None else None
        if held is not None and held.complete:
            # holding a standstill: the followed index moves with the hold, not the position
            return best, (held.x - x) ** 2 + (held.y - y) ** 2
        # search forward only (a standstill puts many points on one spot: never go back)
        for i in range(self.follow_index, self.follow_index + 40):
            pt = pts.get(i)
            if pt is None or not pt.complete:
                continue
            d = (pt.x - x) ** 2 + (pt.y - y) ** 2
            if d < best_d:
                best, best_d = i, d
        return best, best_d

    def _lookahead_point(self, best: int, x: float, y: float, ld: float) -> tuple[float, float]:
        """Return the look-ahead point of radius ``ld`` around (``x``, ``y``).

        It is where the path from ``best`` leaves the circle, interpolated along the segment
        (no jumps from one path point to the next).
        """
        pts = self.path
        prev, i = pts[best], best + 1
        while True:
            pt = pts.get(i)
            if pt is None or not pt.complete:
                return prev.x, prev.y
            d2 = (pt.x - x) ** 2 + (pt.y - y) ** 2
            if d2 >= ld * ld:
                da = math.hypot(prev.x - x, prev.y - y)
                db = math.sqrt(d2)
                u = 1.0 if db - da < 1e-9 else min(1.0, max(0.0, (ld - da) / (db - da)))
                return prev.x + u * (pt.x - prev.x), prev.y + u * (pt.y - prev.y)
            prev, i = pt, i + 1

    def _speed_target(self, best: int) -> float:
        """Return the speed target while driving, at followed point ``best`` [m/s]."""
        pts = self.path
        ref = pts[best]
        ahead = pts.get(best + 3, ref)
        v_ref = ahead.speed if ahead.complete else ref.speed
        if ref.stop or ref.speed < 0.05:
            return self._hold_standstill(best)
        if ahead.complete and ahead.stop and ahead.speed < self.s.min_speed_mps:
            # braking into the standstill.  Once stopped, the car is at it: the plan's last
            # points before a stop block can be closer together than the bus's position
            # resolution (the followed point and the block then share one position, and the
            # nearest-point search keeps the earlier), so the hold starts at the block's first
            # point instead of waiting for the car to reach a point it is already at
            if self.x[IVX] < 0.05:
                self.follow_index = next(
                    (j for j in range(best + 1, best + 4)
                     if (p := pts.get(j)) is not None and p.complete
                     and (p.stop or p.speed < 0.05)), best)
            return 0.0
        return max(v_ref, self.s.min_speed_mps)

    def _hold_standstill(self, best: int) -> float:
        """Return the speed target at the plan's standstill (``best`` a standstill point).

        At a standstill (its stop points, and the zero-speed points around them) the car stops,
        holds for its duration (number of points times the plan step), then goes on from the
        first point after it.
        The block may arrive in pieces (the stream is a window): the hold is extended piece by
        piece, and the followed index advances with the hold so the bridge streams the rest.
        """
        if self._hold_until is None and self.x[IVX] < 0.05:
            n = self._standstill_points(best)
            self._hold_until = self.t + n * self.plan_step_s
            self._hold_end_index = best + n
            self.holds += 1
        if self._hold_until is not None and self.t >= self._hold_until:
            j = self._hold_end_index
            self.follow_index = j
            nxt = self.path.get(j)
            if nxt is None or not nxt.complete:
                return 0.0                              # not streamed yet: keep standing
            n = self._standstill_points(j)
            if n:
                self._hold_until += n * self.plan_step_s
                self._hold_end_index = j + n
                return 0.0
            self._hold_until = None
            return self.s.min_speed_mps
        return 0.0

    def _standstill_points(self, i: int) -> int:
        """Number of consecutive received standstill points (stop or zero speed) from ``i``."""
        n = 0
        while True:
            pt = self.path.get(i + n)
            if pt is None or not pt.complete or not (pt.stop or pt.speed < 0.05):
                return n
            n += 1

    def _cross_track(self, i: int, x: float, y: float, d_point: float) -> float:
        """Distance from (x, y) to the path polyline around point ``i`` [m]."""
        best = d_point
        for a, b in ((i - 1, i), (i, i + 1)):
            pa, pb = self.path.get(a), self.path.get(b)
            if pa is None or pb is None or not (pa.complete and pb.complete):
                continue
            dx, dy = pb.x - pa.x, pb.y - pa.y
            seg2 = dx * dx + dy * dy
            if seg2 < 1e-12:
                continue
            u = min(1.0, max(0.0, ((x - pa.x) * dx + (y - pa.y) * dy) / seg2))
            best = min(best, math.hypot(x - pa.x - u * dx, y - pa.y - u * dy))
        return best

    # -- dynamics -------------------------------------------------------------------------------
    def step(self) -> None:
        """Advance the vehicle by one step of ``1 / rate_hz``."""
        s, p, dt, x = self.s, self.p, self.dt, self.x
        delta_cmd, v_ref = self._follow()
        delta_cmd = float(np.clip(delta_cmd, -s.steer_max_rad, s.steer_max_rad))
        v = x[IVX]
        if v_ref <= 0.0:
            ax_cmd = -min(s.stop_decel_mps2, v / dt) if self.stop_request or not self.engaged \
                else -min(s.stop_decel_mps2, max(v, 0.0) / dt)
            if v <= 0.05:
                ax_cmd = 0.0
        else:
            ax_cmd = s.speed_gain_1ps * (v_ref - v)
        ax_cmd = float(np.clip(ax_cmd, s.ax_min_mps2, s.ax_max_mps2))
        dax = float(np.clip((ax_cmd - x[IAX]) / dt, -s.jerk_max_mps3, s.jerk_max_mps3))
        ddelta = float(np.clip((delta_cmd - x[IDELTA]) / dt, -s.steer_rate_max_radps,
                               s.steer_rate_max_radps))
        u = np.array([ddelta, dax])
        if v >= s.dynamic_min_speed_mps:
            rhs = bicycle_rhs(x, u, p)
            self.meas_ax = float(rhs[IVX] - x[IVY] * x[IR])
            self.meas_ay = float(rhs[IVY] + x[IVX] * x[IR])
            self.x = rk4_step(x, u, p, dt, substeps=self.substeps)
        else:
            nx = x.copy()
            nx[IDELTA] = x[IDELTA] + ddelta * dt
            nx[IAX] = x[IAX] + dax * dt
            if v <= 0.0 and nx[IAX] < 0:
                nx[IAX] = 0.0
            r = max(v, 0.0) * math.tan(x[IDELTA]) / p.wheelbase_m
            nx[IX] = x[IX] + v * math.cos(x[IPSI]) * dt
            nx[IY] = x[IY] + v * math.sin(x[IPSI]) * dt
            nx[IPSI] = x[IPSI] + r * dt
            nx[IVX] = max(0.0, v + x[IAX] * dt)
            nx[IVY] = p.lr_m * r
            nx[IR] = r
            self.meas_ax = float(x[IAX]) if v > 0 or x[IAX] > 0 else 0.0
            self.meas_ay = float(v * r)
            self.x = nx
        self.t += dt
        self._check_area()

    def _check_area(self) -> None:
        """Update the distance to the area's edges; note where the vehicle left the area."""
        x, y = float(self.x[IX]), float(self.x[IY])
        self.edge_m = float(self.area.edge_distance(x, y)[0])
        self.min_edge_m = min(self.min_edge_m, self.edge_m)
        if self.edge_m < 0 and self.left_area is None:
            self.left_area = (self.t, x, y)

    # -- frames out -----------------------------------------------------------------------------
    def _encode(self, name: str, sig: dict[str, float]) -> tuple[int, bytes]:
        c = self._tx_counter.get(name, 0)
        self._tx_counter[name] = (c + 1) % 16
        m = self.codec.message(name)
        clipped = {}
        for k, val in sig.items():
            s = m.get_signal_by_name(k)
            v = float(val)             # clipped to the DBC range (plain floats: per frame)
            if s.minimum is not None and v < s.minimum:
                v = float(s.minimum)
            if s.maximum is not None and v > s.maximum:
                v = float(s.maximum)
            clipped[k] = v
        return m.frame_id, self.codec.encode(name, clipped, counter=c)

    def frames(self) -> list[tuple[int, bytes]]:
        """Return this step's vehicle-bus frames: speed, rates, pose, then accel (trigger)."""
        x, s, n = self.x, self.s, self._rng.normal
        v = float(x[IVX])
        return [
            self._encode('VEH_Speed', {
                'Speed': max(0.0, v + n(0, s.noise_speed_mps)) if v > 0.01 else 0.0,
                'SteeringAngle': float(x[IDELTA]), 'FollowIndex': self.follow_index,
                'Engaged': int(self.engaged), 'Standstill': int(v < 0.05),
                'StopActive': int(self.stop_request), 'FollowerFault': int(self.fault)}),
            self._encode('VEH_Rates', {
                'RollRate': n(0, s.noise_rate_radps), 'PitchRate': n(0, s.noise_rate_radps),
                'YawRate': float(x[IR]) + n(0, s.noise_rate_radps)}),
            self._encode('VEH_Pose', {
                'PosX': float(x[IX]) + n(0, s.noise_pos_m),
                'PosY': float(x[IY]) + n(0, s.noise_pos_m),
                'Heading': _wrap(float(x[IPSI]) + n(0, s.noise_heading_rad))}),
            self._encode('VEH_Accel', {
                'AccelX': self.meas_ax + n(0, s.noise_accel_mps2),
                'AccelY': self.meas_ay + n(0, s.noise_accel_mps2),
                'AccelZ': n(0, s.noise_accel_mps2)}),
        ]


def area_of(source: str | Path, frame: str = 'enu') -> Area:
    """Return the test area named by ``source``.

    ``''``: the paper's rectangle; a plan file (``.mcap``, ``.csv``): the area it was planned
    on (the paper's rectangle if it carries none); any other file: an area file (GeoJSON or a
    local YAML polygon, :func:`road2track_core.area.load_area`, GeoJSON in ``frame``).

    :raises ConfigError: the file is missing or malformed (named in the message).
    """
    source = str(source).strip()
    if not source:
        return paper_rectangle()
    path = Path(source)
    try:
        if path.suffix.lower() in ('.mcap', '.csv'):
            try:
                plan = load_plan(path)
            except (PlanError, FileNotFoundError) as e:
                raise ConfigError(f'sim.area: {e}') from e
            return plan.test_area
        return load_area(path, frame=frame)
    except (AreaError, FileNotFoundError) as e:
        raise ConfigError(f'sim.area: {e}') from e


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
