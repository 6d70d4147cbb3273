"""The demo's on-road drive: a seeded synthetic urban drive written as a suite recording.

The drive is :func:`mpc_planner_node.urban.urban_drive` (city driving up to 50 km/h: pull-aways,
stops at junctions, 90-degree turns, roundabouts, bends; documented there), sampled at the
vehicle bus rate (50 Hz) and written exactly as the recorder writes an on-road run: topic
``vehicle/state`` (``road2track_interfaces/VehicleState``, ``header.stamp`` = bus time),
``session`` (latched), and the ``road2track.session`` metadata with condition ``on-road``.
So the demo plans from it through the same path as from a real drive.

A real car also moves vertically and rolls and pitches; the urban generator gives only the
planar motion (``ax``, ``ay``, speed, yaw rate), so this module adds, deterministically from
the same seed:

* ``az``: road roughness, white noise band-limited to 0.5-8 Hz, 0.25 m/s^2 rms;
* roll: a quasi-static body roll of ``ROLL_GRADIENT`` rad per m/s^2 of ``ay`` (outwards, about
  4 deg/g) plus a little road-induced roll, differentiated into ``roll_rate``;
* pitch: ``PITCH_GRADIENT`` rad per m/s^2 of ``ax`` (nose down under braking, about 2.5 deg/g),
  differentiated into ``pitch_rate``.

``has_pose`` is false (a road drive has no track-frame pose); steering is not reported (NaN).
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from mpc_planner_node import read_reference, urban_drive
from recorder_node import SESSION_RECORD, session_record
from road2track_core import Condition
from road2track_core import io as mcap_io

#: Body roll per lateral acceleration [rad per m/s^2] (about 4 deg/g).
ROLL_GRADIENT = 0.007
#: Body pitch per longitudinal acceleration [rad per m/s^2] (about 2.5 deg/g).
PITCH_GRADIENT = 0.0045
#: Start of the synthetic drive (bus time); fixed so the file is reproducible.
START_UTC = _dt.datetime(2026, 6, 1, 9, 0, 0, tzinfo=_dt.UTC)
#: Participant id and run id of the synthetic drive.
PARTICIPANT = 'P00'


def _band_noise(rng: np.random.Generator, n: int, fs: float, lo: float, hi: float,
                rms: float) -> np.ndarray:
    sos = butter(2, [lo, hi], btype='bandpass', fs=fs, output='sos')
    x = sosfiltfilt(sos, rng.normal(0.0, 1.0, n))
    return x * (rms / max(float(np.sqrt(np.mean(x ** 2))), 1e-12))


def onroad_signals(duration_s: float, seed: int = 1, fs_hz: float = 50.0) -> dict:
    """Return the six-axis on-road signals of the seeded urban drive.

    Keys ``t, ax, ay, az, roll_rate, pitch_rate, yaw_rate, v`` (SI) and ``stops``.

    :raises ValueError: ``duration_s`` or ``fs_hz`` out of range (from the generator).
    """
    d = urban_drive(duration_s, seed=seed, fs_hz=fs_hz)
    n = len(d.t_s)
    rng = np.random.default_rng(10_000 + int(seed))
    az = _band_noise(rng, n, fs_hz, 0.5, 8.0, 0.25)
    moving = d.v_mps > 0.05
    az = np.where(moving, az, 0.1 * az)
    roll = -ROLL_GRADIENT * d.ay_mps2 + _band_noise(rng, n, fs_hz, 0.5, 3.0, 0.002)
    pitch = PITCH_GRADIENT * d.ax_mps2 + _band_noise(rng, n, fs_hz, 0.5, 3.0, 0.001)
    dt = 1.0 / fs_hz
    return {'t': d.t_s, 'ax': d.ax_mps2, 'ay': d.ay_mps2, 'az': az,
            'roll_rate': np.gradient(roll, dt), 'pitch_rate': np.gradient(pitch, dt),
            'yaw_rate': d.yaw_rate_radps, 'v': d.v_mps, 'stops': d.stops}


def write_onroad_mcap(path: str | os.PathLike, duration_s: float = 300.0, seed: int = 1,
                      fs_hz: float = 50.0) -> Path:
    """Write the seeded on-road drive as a suite recording and return its path.

    The same arguments always give the same messages and metadata (only the file's write
    library string and chunk layout are the suite's).
    """
    s = onroad_signals(duration_s, seed=seed, fs_hz=fs_hz)
    run_id = f'{PARTICIPANT}-s1-on-road-urban{seed}-{duration_s:g}s'
    generator = (f'road2track.onroad.write_onroad_mcap(duration_s={duration_s:g}, '
                 f'seed={seed}, fs_hz={fs_hz:g})')
    return _write_states(Path(path), PARTICIPANT, run_id, duration_s, generator, s)


def write_csv_onroad(src: str | os.PathLike, path: str | os.PathLike, duration_s: float,
                     participant: str = PARTICIPANT) -> Path:
    """Write the first ``duration_s`` of an on-road CSV as a suite recording; return its path.

    The CSV is the planner's reference format (``t, ax, ay[, v, yaw_rate]``, SI units, read and
    checked by :func:`mpc_planner_node.reference.read_reference`).  Each row becomes one
    ``vehicle/state`` at its own time (bus time ``START_UTC + t - t[0]``); what the CSV lacks
    (``az``, roll and pitch rates, and ``v`` or ``yaw_rate`` if absent) is NaN, so the MSDV
    table leaves those axes out.

    :raises FileNotFoundError: no such file.
    :raises mpc_planner_node.reference.ReferenceDataError: a bad column, value or unit.
    """
    src = Path(src)
    ref = read_reference(src)
    t = ref.t_s - ref.t_s[0]
    keep = t <= duration_s + 1e-9
    nan = np.full(int(keep.sum()), np.nan)

    def col(x: np.ndarray | None) -> np.ndarray:
        return nan if x is None else np.asarray(x, dtype=float)[keep]

    s = {'t': t[keep], 'ax': col(ref.ax_mps2), 'ay': col(ref.ay_mps2), 'az': nan,
         'roll_rate': nan, 'pitch_rate': nan, 'yaw_rate': col(ref.yaw_rate_radps),
         'v': col(ref.v_mps)}
    run_id = f'{participant}-s1-on-road-{src.stem}-{duration_s:g}s'
    return _write_states(Path(path), participant, run_id, duration_s,
                         f'road2track.onroad.write_csv_onroad({src.name}, '
                         f'duration_s={duration_s:g})', s)


def _write_states(path: Path, participant: str, run_id: str, duration_s: float,
                  generator: str, s: dict[str, np.ndarray]) -> Path:
    """Write ``s`` (``t`` and the state columns) as an on-road recording, as the recorder does."""
    t0_ns = int(START_UTC.timestamp()) * 1_000_000_000
    session = {'participant_id': participant, 'condition': Condition.ON_ROAD, 'session_number': 1,
               'planned_duration_s': float(duration_s), 'run_id': run_id}
    meta = session_record(**session, start_time_utc=START_UTC.isoformat().replace(
        '+00:00', 'Z'))
    meta['generator'] = generator
    latched = mcap_io.qos_profiles_yaml([{'depth': 1, 'durability': 'transient_local'}])
    stream = mcap_io.qos_profiles_yaml([{'depth': 200}])
    state_type = 'road2track_interfaces/msg/VehicleState'
    with mcap_io.Writer(path, metadata={SESSION_RECORD: meta}) as w:
        w.channel('/session', 'road2track_interfaces/msg/SessionInfo', latched)
        w.channel('/vehicle/state', state_type, stream)
        w.write('/session', 'road2track_interfaces/msg/SessionInfo', session, t0_ns)
        nan = float('nan')
        for i in range(len(s['t'])):
            t_ns = t0_ns + int(round(s['t'][i] * 1e9))
            sec, nsec = divmod(t_ns, 1_000_000_000)
            w.write('/vehicle/state', state_type, {
                'header': {'stamp': {'sec': sec, 'nanosec': nsec}, 'frame_id': 'base_link'},
                'ax_mps2': float(s['ax'][i]), 'ay_mps2': float(s['ay'][i]),
                'az_mps2': float(s['az'][i]), 'roll_rate_radps': float(s['roll_rate'][i]),
                'pitch_rate_radps': float(s['pitch_rate'][i]),
                'yaw_rate_radps': float(s['yaw_rate'][i]), 'speed_mps': float(s['v'][i]),
                'steering_angle_rad': nan, 'has_pose': False, 'x_m': nan, 'y_m': nan,
                'heading_rad': nan, 'sequence': i}, t_ns)
        w.add_metadata('road2track.recorder.end', {'written': str(len(s['t']) + 1),
                                                   'dropped': '0', 'final': 'true'})
    return path
