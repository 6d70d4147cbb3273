"""A seeded synthetic urban drive: the reference for tests, benchmarks and the demo.

City driving at up to 50 km/h, built block by block: pull away, cruise along gently curving
streets, then one event per block -- a stop at a junction or light (braking to standstill,
waiting, pulling away), a 90-degree turn at a junction (slowing to ~5 m/s), a roundabout
(right-left-right), or a long bend at cruise speed.  Speed is smoothed to a realistic jerk;
``ax = dv/dt``, ``ay = v^2 kappa``, ``yaw_rate = v kappa``; a little sensor noise is added so the
planner's low-pass matters.  The same ``seed`` and ``duration_s`` always give the same drive.

:func:`urban_drive` returns a :class:`UrbanDrive` (50 Hz arrays); :func:`write_csv` writes it in
the planner's reference CSV format (``t, ax, ay, v, yaw_rate``).  :func:`motorway_start_drive`
starts at motorway speed (27 m/s: gentle curves, speed wander, lane changes), leaves by an
off-ramp and goes on in town: a drive whose first minutes the track cannot hold at speed.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from mpc_planner_node.errors import ConfigError


@dataclass(frozen=True)
class UrbanDrive:
    """A synthetic drive sampled at ``fs_hz``; SI units, REP 103 (ay > 0 turning left)."""

    t_s: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    v_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    fs_hz: float
    seed: int
    #: (start, end) times of the standstills [s]
    stops: tuple[tuple[float, float], ...]


def _ramp(v0: float, v1: float, a: float, dt: float) -> np.ndarray:
    n = max(1, int(math.ceil(abs(v1 - v0) / a / dt)))
    return np.linspace(v0, v1, n + 1)[1:]


def urban_drive(duration_s: float = 300.0, seed: int = 1, fs_hz: float = 50.0,
                noise_mps2: float = 0.05, max_speed_mps: float = 13.9) -> UrbanDrive:
    """Return a synthetic urban drive of ``duration_s`` seconds.

    :param duration_s: length of the drive [s] (> 10).
    :param seed: random seed; the drive is a pure function of the arguments.
    :param fs_hz: sample rate [Hz] (the vehicle bus runs at 50 Hz).
    :param noise_mps2: standard deviation of the white noise added to ax and ay [m/s^2].
    :param max_speed_mps: urban speed limit [m/s] (50 km/h = 13.9 m/s).
    :raises ConfigError: an argument is out of range.
    """
    if not duration_s > 10:
        raise ConfigError(f'duration_s: expected > 10 s, got {duration_s!r}')
    if not fs_hz >= 10:
        raise ConfigError(f'fs_hz: expected >= 10 Hz, got {fs_hz!r}')
    if not 5 <= max_speed_mps <= 20:
        raise ConfigError(f'max_speed_mps: expected in [5, 20] m/s, got {max_speed_mps!r}')
    rng = np.random.default_rng(seed)
    dt = 1.0 / fs_hz
    n_total = int(round(duration_s * fs_hz)) + 1
    d = _Pieces(dt)
    d.stand(int(rng.uniform(2, 4) * fs_hz))  # start from standstill, a few seconds waiting
    while d.n < n_total:
        _block(d, rng, max_speed_mps, fs_hz)
    vs = np.concatenate(d.v_parts)[:n_total]
    ks = np.concatenate(d.k_parts)[:n_total]
    # a 1 s moving average gives realistic jerk; the inside of a standstill stays exactly zero
    w = int(fs_hz)
    vs_s = np.maximum(_moving_average(vs, w), 0.0)
    ks_s = _moving_average(ks, w)
    t = np.arange(n_total) * dt
    ax = np.gradient(vs_s, dt)
    ay = vs_s ** 2 * ks_s
    yaw = vs_s * ks_s
    ax = ax + rng.normal(0, noise_mps2, n_total)
    ay = ay + rng.normal(0, noise_mps2, n_total)
    stop_times = tuple((a * dt, min(b, n_total - 1) * dt) for a, b in d.stops if a < n_total)
    return UrbanDrive(t_s=t, ax_mps2=ax, ay_mps2=ay, v_mps=vs_s, yaw_rate_radps=yaw,
                      fs_hz=float(fs_hz), seed=int(seed), stops=stop_times)


class _Pieces:
    """The drive while it is built: pieces of speed and curvature at the step ``dt``."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.v_parts: list[np.ndarray] = []
        self.k_parts: list[np.ndarray] = []
        self.stops: list[tuple[int, int]] = []  # (first, end) sample of each standstill
        self.n = 0  # samples so far
        self.v = 0.0  # speed at the end [m/s]

    def add(self, vs: np.ndarray, ks: np.ndarray | float = 0.0) -> None:
        """Append speeds ``vs`` with curvatures ``ks`` (one, or one per sample)."""
        ks = np.broadcast_to(np.asarray(ks, dtype=float), vs.shape)
        self.v_parts.append(vs)
        self.k_parts.append(np.array(ks))
        self.n += len(vs)
        self.v = float(vs[-1])

    def ramp(self, v1: float, a: float) -> None:
        """Accelerate or brake from the current speed to ``v1`` at ``a`` [m/s^2]."""
        self.add(_ramp(self.v, v1, a, self.dt))

    def stand(self, m: int) -> None:
        """Stand still for ``m`` samples."""
        self.stops.append((self.n, self.n + m))
        self.add(np.zeros(m))

    def turn(self, angle: float, v_turn: float, kmax: float) -> None:
        """Turn by ``angle`` [rad] at ``v_turn`` with peak curvature ``kmax`` [1/m]."""
        # curvature bump kmax sin^2(pi t / T) with integral v * kmax * T / 2 = angle
        big_t = 2 * abs(angle) / (v_turn * kmax)
        m = max(2, int(round(big_t / self.dt)))
        tt = (np.arange(m) + 0.5) / m
        self.add(np.full(m, v_turn), math.copysign(kmax, angle) * np.sin(np.pi * tt) ** 2)


def motorway_start_drive(duration_s: float = 330.0, seed: int = 1, motorway_s: float = 120.0,
                         v_motorway_mps: float = 27.0, fs_hz: float = 50.0,
                         noise_mps2: float = 0.05) -> UrbanDrive:
    """Return a drive that starts on a motorway at ``v_motorway_mps`` and then goes urban.

    The motorway stretch has curves of 800-1500 m radius, a speed wander of about 1 m/s and a
    lane change every 25 s or so (``a_y`` about 3.5 m/s^2 peak to peak over 4-7 s); then an
    off-ramp (braking to 13 m/s, a long bend) and city blocks as in :func:`urban_drive`.

    :raises ConfigError: an argument is out of range.
    """
    if not 10 < motorway_s < duration_s:
        raise ConfigError(f'motorway_s: expected in (10, duration_s), got {motorway_s!r}')
    if not 15 <= v_motorway_mps <= 40:
        raise ConfigError(f'v_motorway_mps: expected in [15, 40] m/s, got {v_motorway_mps!r}')
    rng = np.random.default_rng(seed)
    d = _Pieces(1.0 / fs_hz)
    tt = np.arange(int(motorway_s * fs_hz)) / fs_hz
    kap = np.sin(2 * np.pi * tt / rng.uniform(40, 70)) / rng.uniform(800, 1500)
    for tc in rng.uniform(10, motorway_s - 10, size=int(motorway_s // 25)):
        w = rng.uniform(4, 7)
        lane = rng.choice([-1.0, 1.0]) * 1.75 / v_motorway_mps ** 2
        kap += lane * np.sin(2 * np.pi * (tt - tc) / w) * ((tt > tc) & (tt < tc + w))
    d.add(v_motorway_mps + 0.8 * np.sin(2 * np.pi * tt / rng.uniform(15, 30))
          + 0.4 * np.sin(2 * np.pi * tt / rng.uniform(6, 9)), kap)
    d.ramp(13.0, rng.uniform(1.0, 1.6))  # the off-ramp
    d.turn(-1.2, 13.0, 0.012)
    n_total = int(round(duration_s * fs_hz)) + 1
    while d.n < n_total:
        _block(d, rng, 13.9, fs_hz)
    return _finish(d, n_total, fs_hz, rng, noise_mps2, seed)


def _finish(d: _Pieces, n_total: int, fs_hz: float, rng: np.random.Generator,
            noise_mps2: float, seed: int) -> UrbanDrive:
    """Smooth the pieces to a realistic jerk, derive ``ax``, ``ay``, yaw rate, add noise."""
    dt = 1.0 / fs_hz
    vs = np.concatenate(d.v_parts)[:n_total]
    ks = np.concatenate(d.k_parts)[:n_total]
    w = int(fs_hz)
    vs_s = np.maximum(_moving_average(vs, w), 0.0)
    ks_s = _moving_average(ks, w)
    ax = np.gradient(vs_s, dt) + rng.normal(0, noise_mps2, n_total)
    ay = vs_s ** 2 * ks_s + rng.normal(0, noise_mps2, n_total)
    stop_times = tuple((a * dt, min(b, n_total - 1) * dt) for a, b in d.stops if a < n_total)
    return UrbanDrive(t_s=np.arange(n_total) * dt, ax_mps2=ax, ay_mps2=ay, v_mps=vs_s,
                      yaw_rate_radps=vs_s * ks_s, fs_hz=float(fs_hz), seed=int(seed),
                      stops=stop_times)


def _block(d: _Pieces, rng: np.random.Generator, max_speed_mps: float, fs_hz: float) -> None:
    """One city block: pull away to a cruise speed, a gently curving street, one event."""
    dt = d.dt
    cruise = rng.uniform(0.6, 1.0) * max_speed_mps
    d.ramp(cruise, rng.uniform(0.8, 1.5))
    # cruise with gentle street curvature
    t_cruise = rng.uniform(6, 20)
    m = int(t_cruise * fs_hz)
    tt = np.arange(m) * dt
    kap = (rng.choice([-1.0, 1.0]) * rng.uniform(0.006, 0.02)
           * np.sin(2 * np.pi * tt / rng.uniform(10, 25)))
    d.add(np.full(m, cruise) + 0.4 * np.sin(2 * np.pi * tt / rng.uniform(5, 12)), kap)
    event = rng.choice(['stop', 'turn', 'roundabout', 'bend'], p=[0.25, 0.25, 0.3, 0.2])
    if event == 'stop':
        d.ramp(0.0, rng.uniform(1.0, 2.0))
        d.stand(int(rng.uniform(5, 25) * fs_hz))
    elif event == 'turn':
        v_turn = rng.uniform(4.0, 6.0)
        d.ramp(v_turn, rng.uniform(1.5, 2.5))
        sign = rng.choice([-1.0, 1.0])
        d.turn(sign * math.pi / 2, v_turn, kmax=rng.uniform(0.07, 0.1))
    elif event == 'roundabout':
        v_rb = rng.uniform(4.5, 6.0)
        d.ramp(v_rb, rng.uniform(1.5, 2.5))
        d.turn(-0.5, v_rb, 0.06)
        d.turn(rng.uniform(1.5, 4.0), v_rb, 0.07)
        d.turn(-0.5, v_rb, 0.06)
    else:
        d.turn(rng.choice([-1.0, 1.0]) * rng.uniform(0.8, 1.6), d.v, rng.uniform(0.015, 0.03))


def _moving_average(x: np.ndarray, w: int) -> np.ndarray:
    """``x`` averaged over ``w`` samples, centred, the ends padded with the edge values."""
    kernel = np.ones(w) / w
    return np.convolve(np.pad(x, (w // 2, w - 1 - w // 2), mode='edge'), kernel, mode='valid')


def write_csv(drive: UrbanDrive, path: str | Path) -> Path:
    """Write ``drive`` as a reference CSV (``t, ax, ay, v, yaw_rate``; SI) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.column_stack([drive.t_s, drive.ax_mps2, drive.ay_mps2, drive.v_mps,
                            drive.yaw_rate_radps])
    header = f'# synthetic urban drive, seed {drive.seed}, {drive.fs_hz:g} Hz\nt,ax,ay,v,yaw_rate'
    np.savetxt(path, data, delimiter=',', fmt='%.6f', header=header, comments='')
    return path
