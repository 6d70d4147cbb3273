"""Synthetic buses of production cars for tests and benchmarks (no rclpy).

A drive with real-world values (:func:`drive`: start from standstill, slalom with lateral
accelerations of about +-6 m/s^2 and yaw rates of +-0.35 rad/s, hard braking at -6 m/s^2) is
encoded with cantools into the frames of a make's opendbc DBC, as the bundled mapping of that
make reads them (:data:`CARS`).  Counters count per message; checksums are computed by
*opendbc's own* checksum functions (imported from the installed ``opendbc`` package), never by
this package's code, so a decode through :mod:`can_bridge_node` checks it against opendbc.

:func:`car_frames` also returns, per trigger frame, the state the bridge must produce, computed
here by hand from cantools' decode of the frames (unit conversions written out per make).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
from typing import Any

import can
import numpy as np

from road2track_core.can import load_database, resolve_dbc

G0 = 9.80665
DEG = math.pi / 180


def drive(seconds: float = 20.0, rate_hz: float = 50.0) -> dict[str, np.ndarray]:
    """Return a drive sampled at ``rate_hz`` (SI arrays ``t v ax ay r steer``).

    ``steer`` is the road-wheel angle.  Standstill for 1 s, accelerating at 2 m/s^2 to 16 m/s,
    a slalom (``a_y = v r``), and hard braking at -6 m/s^2 to a stop in the last 3 s (for
    drives of 8 s or more).
    """
    t = np.arange(int(round(seconds * rate_hz))) / rate_hz
    t_brake = max(seconds - 3.0, 0.0)
    v = np.clip(2.0 * (t - 1.0), 0.0, 16.0)
    v_brake = np.interp(t_brake, t, v) if len(t) else 0.0
    braking = t >= t_brake
    v = np.where(braking, np.maximum(v_brake - 6.0 * (t - t_brake), 0.0), v)
    ax = np.gradient(v, t) if len(t) > 1 else np.zeros_like(t)
    r = np.where(v > 1.0, -0.35 * np.sin(2 * np.pi * t / 6.0), 0.0)
    ay = v * r
    steer = np.arctan(2.7 * r / np.maximum(v, 1.0))
    return {'t': t, 'v': v, 'ax': ax, 'ay': ay, 'r': r, 'steer': steer}


@dataclass(frozen=True)
class CarBus:
    """How one make's bus carries the drive.

    :param make: short name (``toyota``, ``honda``, ``hyundai_canfd``, ``vw_mqb``).
    :param mapping: the bundled mapping that reads it.
    :param dbc: the opendbc DBC (``opendbc:...``).
    :param trigger: the message whose frames give states.
    :param messages: message -> function of one drive sample -> physical signal values.
    :param protection: message -> (counter signal or None, checksum signal or None,
        opendbc reference function ``f(address, data) -> checksum`` or None).
    :param expected: decoded signals of every message -> the state the bridge must produce.
    :param fd: CAN FD frames.
    """

    make: str
    mapping: str
    dbc: str
    trigger: str
    messages: dict[str, Callable[[dict[str, float]], dict[str, float]]]
    protection: dict[str, tuple[str | None, str | None, Callable[[int, bytes], int] | None]]
    expected: Callable[[dict[str, dict[str, float]]], dict[str, float]]
    fd: bool = False
    notes: dict[str, Any] = field(default_factory=dict)


def _opendbc(name: str) -> Callable[[int, bytes], int]:
    """Return opendbc's checksum function ``name`` as ``f(address, data)``."""
    if name == 'toyota':
        from opendbc.car.toyota.toyotacan import toyota_checksum as f
    elif name == 'honda':
        from opendbc.car.honda.hondacan import honda_checksum as f
    elif name == 'hkg_can_fd':
        from opendbc.car.hyundai.hyundaicanfd import hkg_can_fd_checksum as f
    elif name == 'vw_mqb':
        from opendbc.car.volkswagen.mqbcan import volkswagen_mqb_meb_checksum as f
    else:  # pragma: no cover
        raise KeyError(name)
    return lambda address, data: int(f(address, None, bytearray(data)))


def _wheels(v_kmh: float, names: tuple[str, ...]) -> dict[str, float]:
    # outer / inner wheels differ by 1 %: the state's speed is their mean
    return dict(zip(names, (v_kmh * 1.01, v_kmh * 0.99, v_kmh * 1.005, v_kmh * 0.995),
                    strict=True))


def _sgn(on: bool) -> int:
    return 1 if on else 0


CARS: dict[str, CarBus] = {
    'toyota': CarBus(
        make='toyota', mapping='mapping_toyota.yaml', dbc='opendbc:toyota_nodsu_pt_generated.dbc',
        trigger='KINEMATICS',
        messages={
            'SPEED': lambda s: {'SPEED': s['v'] * 3.6, 'ENCODER': 0},
            'STEER_ANGLE_SENSOR': lambda s: {'STEER_ANGLE': s['steer'] / DEG / 0.0667,
                                             'STEER_FRACTION': 0, 'STEER_RATE': 0},
            'KINEMATICS': lambda s: {'ACCEL_X': s['ax'], 'ACCEL_Y': s['ay'],
                                     'YAW_RATE': s['r'] / DEG},
        },
        protection={'SPEED': (None, 'CHECKSUM', _opendbc('toyota'))},
        expected=lambda d: {
            'ax_mps2': d['KINEMATICS']['ACCEL_X'], 'ay_mps2': d['KINEMATICS']['ACCEL_Y'],
            'yaw_rate_radps': d['KINEMATICS']['YAW_RATE'] * DEG,
            'speed_mps': d['SPEED']['SPEED'] / 3.6,
            'steering_angle_rad': d['STEER_ANGLE_SENSOR']['STEER_ANGLE'] * 0.0667 * DEG}),
    'honda': CarBus(
        make='honda', mapping='mapping_honda.yaml',
        dbc='opendbc:honda_civic_touring_2016_can_generated.dbc', trigger='VEHICLE_DYNAMICS',
        messages={
            'WHEEL_SPEEDS': lambda s: _wheels(s['v'] * 3.6, (
                'WHEEL_SPEED_FL', 'WHEEL_SPEED_FR', 'WHEEL_SPEED_RL', 'WHEEL_SPEED_RR')),
            'STEERING_SENSORS': lambda s: {'STEER_ANGLE': s['steer'] / DEG / 0.065},
            'VEHICLE_DYNAMICS': lambda s: {'LONG_ACCEL': s['ax'], 'LAT_ACCEL': s['ay']},
        },
        protection={'WHEEL_SPEEDS': (None, 'CHECKSUM', _opendbc('honda')),
                    'STEERING_SENSORS': ('COUNTER', 'CHECKSUM', _opendbc('honda')),
                    'VEHICLE_DYNAMICS': ('COUNTER', 'CHECKSUM', _opendbc('honda'))},
        expected=lambda d: {
            'ax_mps2': d['VEHICLE_DYNAMICS']['LONG_ACCEL'],
            'ay_mps2': d['VEHICLE_DYNAMICS']['LAT_ACCEL'],
            'speed_mps': np.mean([d['WHEEL_SPEEDS'][k] for k in (
                'WHEEL_SPEED_FL', 'WHEEL_SPEED_FR', 'WHEEL_SPEED_RL', 'WHEEL_SPEED_RR')]) / 3.6,
            'steering_angle_rad': d['STEERING_SENSORS']['STEER_ANGLE'] * 0.065 * DEG}),
    'hyundai_canfd': CarBus(
        make='hyundai_canfd', mapping='mapping_hyundai_canfd.yaml',
        dbc='opendbc:hyundai_canfd_generated.dbc', trigger='IMU_01_10ms', fd=True,
        messages={
            'WHEEL_SPEEDS': lambda s: _wheels(s['v'] * 3.6, (
                'WHL_SpdFLVal', 'WHL_SpdFRVal', 'WHL_SpdRLVal', 'WHL_SpdRRVal')),
            'STEERING_SENSORS': lambda s: {'STEERING_ANGLE': s['steer'] / DEG / 0.0667},
            'IMU_01_10ms': lambda s: {'IMU_LongAccelVal': s['ax'] / G0,
                                      'IMU_LatAccelVal': s['ay'] / G0,
                                      'IMU_YawRtVal': s['r'] / DEG},
        },
        protection={'WHEEL_SPEEDS': ('COUNTER', 'CHECKSUM', _opendbc('hkg_can_fd')),
                    'STEERING_SENSORS': ('COUNTER', 'CHECKSUM', _opendbc('hkg_can_fd'))},
        expected=lambda d: {
            'ax_mps2': d['IMU_01_10ms']['IMU_LongAccelVal'] * G0,
            'ay_mps2': d['IMU_01_10ms']['IMU_LatAccelVal'] * G0,
            'yaw_rate_radps': d['IMU_01_10ms']['IMU_YawRtVal'] * DEG,
            'speed_mps': np.mean([d['WHEEL_SPEEDS'][k] for k in (
                'WHL_SpdFLVal', 'WHL_SpdFRVal', 'WHL_SpdRLVal', 'WHL_SpdRRVal')]) / 3.6,
            'steering_angle_rad': d['STEERING_SENSORS']['STEERING_ANGLE'] * 0.0667 * DEG}),
    'vw_mqb': CarBus(
        make='vw_mqb', mapping='mapping_vw_mqb.yaml', dbc='opendbc:vw_mqb.dbc', trigger='ESP_02',
        messages={
            'ESP_21': lambda s: {'ESP_v_Signal': s['v'] * 3.6},
            'LWI_01': lambda s: {'LWI_Lenkradwinkel': abs(s['steer']) / DEG / 0.0641,
                                 'LWI_VZ_Lenkradwinkel': _sgn(s['steer'] < 0)},
            'ESP_02': lambda s: {'ESP_Laengsbeschl': s['ax'], 'ESP_Querbeschleunigung':
                                 s['ay'] / G0, 'ESP_Gierrate': abs(s['r']) / DEG,
                                 'ESP_VZ_Gierrate': _sgn(s['r'] < 0)},
        },
        protection={m: ('COUNTER', 'CHECKSUM', _opendbc('vw_mqb'))
                    for m in ('ESP_21', 'LWI_01', 'ESP_02')},
        expected=lambda d: {
            'ax_mps2': d['ESP_02']['ESP_Laengsbeschl'],
            'ay_mps2': d['ESP_02']['ESP_Querbeschleunigung'] * G0,
            'yaw_rate_radps': d['ESP_02']['ESP_Gierrate'] * DEG
            * (-1 if d['ESP_02']['ESP_VZ_Gierrate'] == 1 else 1),
            'speed_mps': d['ESP_21']['ESP_v_Signal'] / 3.6,
            'steering_angle_rad': d['LWI_01']['LWI_Lenkradwinkel'] * 0.0641 * DEG
            * (-1 if d['LWI_01']['LWI_VZ_Lenkradwinkel'] == 1 else 1)}),
}


@dataclass
class CarLog:
    """Frames of one make's drive and the states they must decode to."""

    frames: list[can.Message]
    expected: list[dict[str, float]]      # one per trigger frame, in order
    trigger_frames: int
    corrupted: dict[str, int]             # 'crc' / 'counter' -> frames broken on purpose


def _db(car: CarBus) -> Any:

    return load_database(resolve_dbc(car.dbc))


class _Protector:
    """Counters and checksums of one make's frames, with the corruptions asked for."""

    def __init__(self, car: CarBus, break_crc: dict[str, int] | None,
                 repeat_counter: dict[str, int] | None) -> None:
        self.car = car
        self.break_crc = break_crc or {}
        self.repeat_counter = repeat_counter or {}
        self.counters = {m: 0 for m in car.messages}
        self.broken = {'crc': 0, 'counter': 0}

    def encode(self, m: Any, values: dict[str, float], n: int) -> bytes:
        """The ``n``-th frame of message ``m`` with ``values``, counter and checksum set."""
        name = m.name
        counter_sig, crc_sig, ref = self.car.protection.get(name, (None, None, None))
        if counter_sig:
            if name in self.repeat_counter and n % self.repeat_counter[name] == 0:
                self.counters[name] -= 1
                self.broken['counter'] += 1
            mod = 2 ** m.get_signal_by_name(counter_sig).length
            values[counter_sig] = self.counters[name] % mod
            self.counters[name] += 1
        data = m.encode(values, scaling=True, padding=False, strict=False)
        if crc_sig and ref is not None:
            values[crc_sig] = ref(m.frame_id, data)
            if name in self.break_crc and n % self.break_crc[name] == 0:
                bits = m.get_signal_by_name(crc_sig).length
                values[crc_sig] = (values[crc_sig] + 1) % (2 ** bits)
                self.broken['crc'] += 1
            data = m.encode(values, scaling=True, padding=False, strict=False)
        return data


def car_frames(make: str, seconds: float = 20.0, rate_hz: float = 50.0,
               break_crc: dict[str, int] | None = None,
               repeat_counter: dict[str, int] | None = None, t0: float = 1.7e9) -> CarLog:
    """Return the frames of a drive on ``make``'s bus (see the module docstring).

    :param break_crc: message -> every n-th frame gets a wrong checksum.
    :param repeat_counter: message -> every n-th frame repeats the previous counter (and its
        checksum is correct for it).
    """
    car = CARS[make]
    db = _db(car)
    d = drive(seconds, rate_hz)
    frames: list[can.Message] = []
    expected: list[dict[str, float]] = []
    prot = _Protector(car, break_crc, repeat_counter)
    sent = {m: 0 for m in car.messages}
    latest: dict[str, dict[str, float]] = {}
    for i in range(len(d['t'])):
        s = {k: float(v[i]) for k, v in d.items()}
        for j, (name, fn) in enumerate(car.messages.items()):
            m = db.get_message_by_name(name)
            sent[name] += 1
            values = {sig.name: 0 for sig in m.signals}
            values.update(fn(s))
            data = prot.encode(m, values, sent[name])
            stamp = t0 + float(d['t'][i]) + 0.0002 * j
            frames.append(can.Message(timestamp=stamp, arbitration_id=m.frame_id,
                                      is_extended_id=bool(m.is_extended_frame), data=data,
                                      is_fd=car.fd, bitrate_switch=car.fd, channel='can0',
                                      dlc=len(data), check=False))
            latest[name] = db.decode_message(m.frame_id, data, decode_choices=False)
            if name == car.trigger:
                expected.append(car.expected(latest))
    return CarLog(frames=frames, expected=expected, trigger_frames=len(d['t']),
                  corrupted=prot.broken)


def write_log(frames: list[can.Message], path: Any) -> None:
    """Write frames in the format ``path``'s extension names (``.log``: candump -L).

    ``NAME.EXT.gz`` is written as ``NAME.EXT`` and gzip-compressed (python-can cannot write a
    compressed BLF itself).
    """
    import gzip
    from pathlib import Path
    import shutil

    p = Path(path)
    target = p.with_suffix('') if p.suffix == '.gz' else p
    with can.Logger(str(target)) as w:
        for f in frames:
            w.on_message_received(f)
    if target != p:
        with open(target, 'rb') as src, gzip.open(p, 'wb') as dst:
            shutil.copyfileobj(src, dst)
        target.unlink()
