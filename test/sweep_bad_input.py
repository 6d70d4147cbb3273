#!/usr/bin/env python3
"""Sweep of bad input against every command and node: counts of clean, vague and failed.

The bad-input classes of issue 26 (and those of the first sweep, ``test/test_bad_input.py``)
are run as a new user would meet them: each case is one ``road2track ...`` command or one node
executable, in a fresh folder, as a subprocess with a time limit.  A case is

* **clean**: it exits with the expected status (2 for bad input), no traceback, and its error
  names what is wrong (the file, the key, the line: every ``names`` token of the case);
* **vague**: it refuses without a traceback, but the error does not name what is wrong, or the
  exit status is not the expected one, or it writes more than a few lines;
* **failed**: a traceback, exit 0 on bad input, a wrong result said nowhere (a case's
  ``check``), a death by a signal, or a hang (no exit within the time limit).

Usage (from the repository, with its venv)::

    .venv/bin/python test/sweep_bad_input.py            # every case (about 4 min on 2 cores)
    .venv/bin/python test/sweep_bad_input.py --quick    # a subset of every class (~30 s)
    .venv/bin/python test/sweep_bad_input.py --only plan --jobs 2 -v
    .venv/bin/python test/sweep_bad_input.py --json sweep.json

It prints one line per vague or failed case, the counts per class and the totals, and exits 0
(it is a report; ``test/test_sweep_bad_input.py`` runs a quick subset under pytest).  Nodes run
on the domain of ``ROS_DOMAIN_ID`` (set it to a free one).  Add a case: a :class:`Case` in
:func:`cases` (the data it needs in :func:`build_data`).
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

BIN = Path(sys.executable).parent
NODES = ('can_bridge_node', 'experimenter_relay_node', 'misc_logger_node',
         'scripted_participant', 'mpc_planner_node', 'msdv_monitor_node', 'recorder_node',
         'player_node', 'vehicle_sim_node', 'clock_node')
#: Lines of an error above which it is vague (a wall of text is not one line)
MAX_ERROR_LINES = 3
T0 = 1_800_000_000_000_000_000
VS = 'road2track_interfaces/msg/VehicleState'
#: results the checks compare with, from the good inputs (filled by :func:`build_data`)
EXPECTED: dict[str, str] = {}


@dataclass(frozen=True)
class Case:
    """One bad input.

    :param cid: unique id (``class: what``).
    :param klass: the class of issue 26 it belongs to (``§4 gaps``, ``first sweep: mcap``...).
    :param argv: the command line; ``road2track`` or a node's name first; ``{d}`` is the data
        folder, ``{w}`` the case's own empty work folder.
    :param names: what a clean error must name (each token, in stderr).
    :param expect: the exit statuses of a clean refusal.
    :param check: for a case that must succeed with the right result: ``(rc, out, err) ->
        problem or None`` (a problem is a failure: a wrong result said nowhere).
    :param quick: part of ``--quick``.
    :param timeout: seconds before it counts as a hang (default: ``--timeout``).
    """

    cid: str
    klass: str
    argv: tuple[str, ...]
    names: tuple[str, ...] = ()
    expect: tuple[int, ...] = (2,)
    check: Callable[[int, str, str], str | None] | None = None
    quick: bool = False
    timeout: float | None = None


@dataclass
class Result:
    """What a case did: ``status`` is clean, vague or failed."""

    case: Case
    status: str
    why: str = ''
    rc: int | None = None
    seconds: float = 0.0
    first_error: str = ''
    extra: dict = field(default_factory=dict)


# -- data -------------------------------------------------------------------------------------

def _state(t_s: float, ax: float, ay: float, v: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9}},
            'ax_mps2': ax, 'ay_mps2': ay, 'speed_mps': v, 'yaw_rate_radps': ay / max(v, 1.0)}


def _write_csv(path: Path, t, ax, ay, v, bom: bool = False) -> None:
    lines = ['t,ax,ay,v'] + [f'{t[i]:.3f},{ax[i]:.5f},{ay[i]:.5f},{v[i]:.4f}'
                             for i in range(len(t))]
    path.write_bytes((b'\xef\xbb\xbf' if bom else b'') + ('\n'.join(lines) + '\n').encode())


def _write_mcap(path: Path, start_ns: int, seconds: float, run_id: str = '') -> None:
    from road2track_core.io import Writer

    with Writer(path, chunk_size=32 * 1024) as w:  # a cut file keeps whole chunks
        if run_id:
            w.add_metadata('road2track.session', {'run_id': run_id})
        for i in range(int(seconds * 50)):
            t = i / 50
            w.write('/vehicle/state', VS, _state(start_ns * 1e-9 + t, np.sin(0.3 * t),
                                                  np.sin(0.2 * t), 8.0), start_ns + i * 20_000_000)


def _drives(d: Path) -> None:
    """Reference drives: good, with gaps, without motion, short; recordings."""
    t = np.arange(0, 40, 0.02)
    ax, ay, v = 0.5 * np.sin(0.3 * t), np.sin(0.2 * t), 8 + 2 * np.sin(0.05 * t)
    _write_csv(d / 'rec.csv', t, ax, ay, v)
    _write_csv(d / 'bom.csv', t, ax, ay, v, bom=True)
    keep = (t < 15) | (t > 18)  # a 3 s gap
    _write_csv(d / 'gap3.csv', t[keep], ax[keep], ay[keep], v[keep])
    tl = np.arange(0, 400, 0.1)
    keep = (tl < 30) | (tl > 330)
    _write_csv(d / 'gap300.csv', tl[keep], np.sin(tl[keep]), np.cos(tl[keep]),
               np.full(keep.sum(), 8.0))
    _write_csv(d / 'zeros.csv', t, 0 * t, 0 * t, 0 * t)
    for s in (5, 10, 15):
        n = int(s * 50) + 1
        _write_csv(d / f'short{s}.csv', t[:n] if n <= len(t) else t, ax[:n], ay[:n], v[:n])
    _write_mcap(d / 'rec.mcap', T0, 40.0, run_id='P01-s1')
    _write_mcap(d / 'unrelated.mcap', T0 + 214 * 86400 * 10**9, 5.0, run_id='P01-s2')
    raw = (d / 'rec.mcap').read_bytes()
    rng = np.random.default_rng(26)
    (d / 'cut.mcap').write_bytes(raw[:len(raw) // 2])
    (d / 'head.mcap').write_bytes(raw[:30])
    (d / 'empty.mcap').write_bytes(b'')
    (d / 'garbage.mcap').write_bytes(rng.bytes(5000))
    (d / 'magic_garbage.mcap').write_bytes(b'\x89MCAP0\r\n' + rng.bytes(5000))
    (d / 'latin1.csv').write_bytes(b't,ax,ay\n0,0,0\n1.0,\xe9,0\n')
    (d / 'binary.csv').write_bytes(b't,ax,ay\n' + bytes(range(256)) * 10)
    (d / 'sci.csv').write_text('t,ax,ay\n' + ''.join(f'{i * 0.02:.2f},1.0e-1,1.0e0\n'
                                                       for i in range(2000)))
    (d / 'afile').write_text('a file, not a folder')


def _configs(d: Path) -> None:
    """Planner configs, CAN mappings, params files."""
    (d / 'dup_bounds.yaml').write_text('bounds:\n  vx_max_mps: 5.0\nbounds:\n  ay_max_mps2: 3.0\n')
    (d / 'horizon.yaml').write_text('mpc:\n  horizon: 100000\n')
    (d / 'substeps.yaml').write_text('mpc:\n  substeps: 100000\n')
    (d / 'x_init.yaml').write_text('mpc:\n  x_init: 5\n')
    (d / 'unknown_key.yaml').write_text('bounds:\n  vx_max_mps: 5.0\n  vx_max_mpss: 4\n')
    (d / 'cache_file.yaml').write_text(f'solver:\n  cache_dir: {d / "afile"}\n')
    (d / 'garbage.yaml').write_text('a: [1, 2\n')
    (d / 'params_missing_key.yaml').write_text('/**:\n  ros__parameters:\n    nosuch_x: 1\n')
    (d / 'dup_mapping.yaml').write_text(
        'dbc: road2track.dbc\ntrigger: VEH_Accel\nmessages:\n  VEH_Accel: {}\n  VEH_Rates: {}\n'
        '  VEH_Speed: {}\nfields:\n  ax_mps2: {message: VEH_Accel, signal: AccelX}\n'
        '  ax_mps2: {message: VEH_Accel, signal: AccelY}\n'
        '  yaw_rate_radps: {message: VEH_Rates, signal: YawRate}\n'
        '  speed_mps: {message: VEH_Speed, signal: Speed}\n')
    (d / 'genesis.yaml').write_text(
        'dbc: opendbc:hyundai_i30_2014.dbc\ntrigger: ESP2\nmessages:\n'
        '  ESP2: {protection: none}\n  WHL_SPD: {protection: none}\nfields:\n'
        '  ax_mps2: {message: ESP2, signal: LONG_ACCEL}\n'
        '  ay_mps2: {message: ESP2, signal: LAT_ACCEL}\n'
        '  yaw_rate_radps: {message: ESP2, signal: YAW_RATE}\n'
        '  speed_mps: {message: WHL_SPD, signal: WHL_SPD_FL}\n')
    (d / 'ford_shared_ids.yaml').write_text(
        'dbc: opendbc:ford_lincoln_base_pt.dbc\ntrigger: Yaw_Data_FD1\nmessages:\n'
        '  Yaw_Data_FD1: {protection: {counter: VehRollYaw_No_Cnt, crc: VehRollYawW_No_Cs,'
        ' algorithm: ford}}\n'
        '  Accel_Data_FD1: {protection: none}\n'
        '  BrakeSysFeatures: {protection: {counter: VehVActlBrk_No_Cnt, crc: VehVActlBrk_No_Cs,'
        ' algorithm: ford}}\nfields:\n'
        '  ax_mps2: {message: Accel_Data_FD1, signal: VehLong2_A_Actl}\n'
        '  ay_mps2: {message: Accel_Data_FD1, signal: VehLat2_A_Actl}\n'
        '  yaw_rate_radps: {message: Yaw_Data_FD1, signal: VehYaw_W_Actl}\n'
        '  speed_mps: {message: BrakeSysFeatures, signal: Veh_V_ActlBrk}\n')


def _can_logs(d: Path) -> None:
    """CAN logs: none of the mapping's ids, extended ids only, out of order, a bad .gz."""
    lines = [f'({1.0 + 0.02 * i:.6f}) can0 7E0#0011223344556677' for i in range(200)]
    (d / 'other_ids.log').write_text('\n'.join(lines) + '\n')
    lines = [f'({1.0 + 0.02 * i:.6f}) can0 18FEF100#0011223344556677' for i in range(200)]
    (d / 'extended.log').write_text('\n'.join(lines) + '\n')
    (d / 'corrupt.log.gz').write_bytes(b'\x1f\x8b\x08\x00' + b'\x00' * 40)
    from can_bridge_node.logs import write_candump_log
    from can_bridge_node.real_cars import car_frames

    frames = car_frames('honda', seconds=6.0).frames
    half = len(frames) // 2
    write_candump_log(frames[half:] + frames[:half], d / 'out_of_order.log')


def _event_logs(d: Path) -> None:
    """MISC event logs: a good one, one with every line twice."""
    from misc_logger_node.output import RunRecorder
    from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta

    ev = d / 'ev'
    ev.mkdir()
    rec = RunRecorder(ev, LoggerSettings())
    rec.bind(SessionMeta('P11', 'on-road', 2, 600.0, run_id='good'))
    clock = FakeClock()
    s = MiscSession(rec.meta, LoggerSettings(), clock, sinks=[rec])
    s.start()
    for k, value in [(0, 1), (1, 3)]:
        while s.run_time() < 60.0 * k + 2.0:
            clock.advance(1.0)
            s.tick()
        s.submit(value, 'keypad')
    rec.close()
    good = (ev / 'good_events.jsonl').read_text().splitlines(keepends=True)
    from misc_logger_node.output import rebuild_from_events

    got = rebuild_from_events(ev / 'good_events.jsonl')[3]
    EXPECTED['misc'] = f'{got.n_prompts_answered}/{got.n_prompts} prompts answered'
    (d / 'dup_events.jsonl').write_text(''.join(x + x for x in good))
    (d / 'torn_events.jsonl').write_text(''.join(good[:2]) + '{"kind": "rat\n' + ''.join(good[2:]))
    (d / 'not_text_events.jsonl').write_bytes(b'\xe9\xe9\n')


def _user_folders(d: Path) -> None:
    """Folders holding a user's files beside a command's outputs."""
    (d / 'demo_out').mkdir()
    (d / 'demo_out' / 'plan.mcap').write_bytes(b'my plan')
    (d / 'report_files').mkdir()
    (d / 'report_files' / 'notes.txt').write_text('my notes')


def build_data(d: Path) -> Path:
    """Write every input the cases read into ``d``; return ``d``."""
    d.mkdir(parents=True, exist_ok=True)
    _drives(d)
    _configs(d)
    _can_logs(d)
    _event_logs(d)
    _user_folders(d)
    return d


# -- cases ------------------------------------------------------------------------------------

def _says(*words: str, rc: int = 0) -> Callable[[int, str, str], str | None]:
    """A check: exit ``rc`` and every word in stdout+stderr."""
    def check(code: int, out: str, err: str) -> str | None:
        if code != rc:
            return f'exit {code}, expected {rc}'
        missing = [w for w in words if w not in out + err]
        return f'output lacks {missing}' if missing else None
    return check


def _same_misc_summary(code: int, out: str, err: str) -> str | None:
    """The duplicated log's summary is the good log's, and a note says so."""
    return _says(EXPECTED.get('misc', '?'), 'counted once')(code, out, err)


def _span_positive(code: int, out: str, err: str) -> str | None:
    """Out-of-order stamps: said so, and the span is the log's (about 6 s), not negative."""
    import re

    m = re.search(r'span\s+(-?[\d.]+) s', out)
    if code != 0 or m is None:
        return f'exit {code}, no span line'
    if not 5.0 < float(m.group(1)) < 7.0:
        return f'span {m.group(1)} s of a 6 s log'
    return None if 'out of order' in out else 'the out-of-order stamps are not mentioned'


def _plan(*refs: str, extra: tuple[str, ...] = ()) -> tuple[str, ...]:
    return ('road2track', 'plan', *refs, '-o', '{w}/p.mcap', '--quiet', '--no-figure', *extra)


def _issue26_cases() -> list[Case]:
    c = [
        # §1 the user's files are never touched
        Case('§1 demo -o folder with user files', '§1 user files',
             ('road2track', 'demo', '-o', '{d}/demo_out', '--duration', '60'), ('demo_out',),
             timeout=120),
        Case('§1 report -o X.html beside X_files/notes.txt', '§1 user files',
             ('road2track', 'report', '{d}/rec.mcap', '-o', '{d}/report.html'),
             ('report_files',), timeout=120),
        # §3 every typo is caught
        Case('§3 plan config with two bounds sections', '§3 typos',
             _plan('{d}/rec.csv', extra=('--config', '{d}/dup_bounds.yaml')),
             ('dup_bounds.yaml', 'bounds'), quick=True),
        Case('§3 plan config with an unknown key', '§3 typos',
             _plan('{d}/rec.csv', extra=('--config', '{d}/unknown_key.yaml')),
             ('unknown_key.yaml', 'vx_max_mpss')),
        Case('§3 mapping naming ax_mps2 twice', '§3 typos',
             ('road2track', 'can', 'decode', '{d}/other_ids.log', '--mapping',
              '{d}/dup_mapping.yaml'), ('dup_mapping.yaml', 'ax_mps2')),
        Case('§3 mpc.horizon 100000', '§3 sizes',
             _plan('{d}/rec.csv', extra=('--config', '{d}/horizon.yaml')),
             ('horizon.yaml', 'horizon'), timeout=60),
        Case('§3 mpc.substeps 100000', '§3 sizes',
             _plan('{d}/rec.csv', extra=('--config', '{d}/substeps.yaml')),
             ('substeps.yaml', 'substeps'), timeout=60),
        Case('§3 vehicle_sim_node -p sim.x0_m:=nan', '§3 node parameters',
             ('vehicle_sim_node', '--ros-args', '-p', 'sim.x0_m:=nan'), ('sim.x0_m',),
             timeout=60),
        Case('§3 can_bridge_node -p safety.max_sped_mps:=5.0', '§3 node parameters',
             ('can_bridge_node', '--ros-args', '-p', 'safety.max_sped_mps:=5.0'),
             ('max_sped_mps',), timeout=60),
        # §6 one line, never a traceback
        Case('§6 demo -o an existing file', '§6 tracebacks',
             ('road2track', 'demo', '-o', '{d}/afile', '--duration', '60'), ('afile',),
             timeout=120),
        Case('§6 demo -o /proc/x', '§6 tracebacks',
             ('road2track', 'demo', '-o', '/proc/x', '--duration', '60'), ('/proc/x',),
             timeout=120),
        Case('§6 scalar x_init', '§6 tracebacks',
             _plan('{d}/rec.csv', extra=('--config', '{d}/x_init.yaml')),
             ('x_init.yaml', 'x_init')),
        Case('§6 cache_dir that is a file', '§6 tracebacks',
             _plan('{d}/rec.csv', extra=('--config', '{d}/cache_file.yaml')),
             ('cache_file.yaml', 'cache_dir')),
        Case('§6 corrupt .gz CAN log', '§6 tracebacks',
             ('road2track', 'can', 'decode', '{d}/corrupt.log.gz', '--mapping',
              'mapping_honda.yaml'), ('corrupt.log.gz',), quick=True),
        Case('§6 player_node without bag.path', '§6 tracebacks', ('player_node',),
             ('bag.path',), timeout=60),
        Case('§6 plan reads a BOM CSV as msdv does', '§6 vague',
             _plan('{d}/bom.csv'), check=_says('wrote'), timeout=300),
        Case('§6 1.0e-1 is a number', '§6 vague', ('road2track', 'msdv', '{d}/sci.csv'),
             check=_says('MSDV')),
        Case('§6 msdv of a Latin-1 CSV', '§6 vague', ('road2track', 'msdv', '{d}/latin1.csv'),
             ('latin1.csv', 'UTF-8'), quick=True),
    ]
    return c + _section4_cases() + _section7_cases()


def _section4_cases() -> list[Case]:
    return [
        Case('§4 plan a 3 s gap', '§4 gaps', _plan('{d}/gap3.csv'),
             ('gap3.csv', 't = 14.980 s', '--max-gap'), quick=True),
        Case('§4 plan a 300 s gap', '§4 gaps', _plan('{d}/gap300.csv'),
             ('gap300.csv', '300 s', '--max-gap')),
        Case('§4 plan an all-zero reference', '§4 no motion', _plan('{d}/zeros.csv'),
             ('zeros.csv', 'no motion'), quick=True),
        Case('§4 plan a 5 s reference', '§4 short', _plan('{d}/short5.csv'),
             ('short5.csv', '10.8 s'), quick=True),
        Case('§4 plan a 10 s reference', '§4 short', _plan('{d}/short10.csv'),
             ('short10.csv', '10.8 s')),
        Case('§4 plan a 10 s reference averaged with a 40 s one', '§4 short',
             _plan('{d}/rec.csv', '{d}/short10.csv'), ('short10.csv', '10.8 s')),
        Case('§4 replay two recordings 214 days apart', '§4 unrelated recordings',
             ('road2track', 'replay', '{d}/rec.mcap', '{d}/unrelated.mcap', '--delay', '0'),
             ('unrelated.mcap', 'rec.mcap'), quick=True, timeout=60),
        Case('§4 player_node of two recordings 214 days apart', '§4 unrelated recordings',
             ('player_node', '--ros-args', '-p', 'bag.path:={d}/rec.mcap', '-p',
              'bag.paths:=[{d}/unrelated.mcap]'), ('unrelated.mcap', 'rec.mcap'), timeout=60),
        Case('§4 misc summary of a log with every line twice', '§4 duplicated events',
             ('road2track', 'misc', 'summary', '{d}/dup_events.jsonl'),
             check=_same_misc_summary, quick=True),
        Case('§4 can decode of a log without the mapping\'s ids', '§4 can decode',
             ('road2track', 'can', 'decode', '{d}/other_ids.log', '--mapping',
              'mapping_honda.yaml'), ('other_ids.log', '0 vehicle states', 'VEHICLE_DYNAMICS'),
             quick=True),
        Case('§4 can decode of extended ids only', '§4 can decode',
             ('road2track', 'can', 'decode', '{d}/extended.log', '--mapping',
              'mapping_honda.yaml'), ('extended.log', 'only extended')),
        Case('§4 can decode of out-of-order stamps', '§4 can decode',
             ('road2track', 'can', 'decode', '{d}/out_of_order.log', '--mapping',
              'mapping_honda.yaml'), check=_span_positive),
    ]


def _section7_cases() -> list[Case]:
    return [
        Case('§7 a signal without a DBC unit', '§7 real cars',
             ('road2track', 'can', 'decode', '{d}/other_ids.log', '--mapping',
              '{d}/genesis.yaml'), ('genesis.yaml', 'YAW_RATE', 'unit: deg/s'), quick=True),
        Case('§7 a car DBC on the suite\'s own ids', '§7 real cars',
             ('road2track', 'can', 'decode', '{d}/other_ids.log', '--mapping',
              '{d}/ford_shared_ids.yaml'),
             check=_says('own ids: the DBC\'s EngVehicleSpThrottle2 is on R2T_PlanInfo', rc=2)),
    ]


def _node_cases() -> list[Case]:
    out = []
    for node in (*NODES, 'record'):
        argv0 = ('road2track', 'record') if node == 'record' else (node,)
        ros = ('--params-file',) if node == 'record' else ('--ros-args', '--params-file')
        quick = node in ('msdv_monitor_node', 'record')
        out += [
            Case(f'§6 {node} --params-file missing', '§6 params files',
                 (*argv0, *ros, '{w}/missing.yaml'), ('missing.yaml',), quick=quick,
                 timeout=60),
            Case(f'§6 {node} --params-file garbage', '§6 params files',
                 (*argv0, *ros, '{d}/garbage.yaml'), ('garbage.yaml',), timeout=60),
        ]
        if node != 'record':
            out += [
                Case(f'§3 {node} unknown parameter', '§3 node parameters',
                     (node, '--ros-args', '-p', 'nosuch_param_x:=1'), ('nosuch_param_x',),
                     timeout=60),
                Case(f'§3 {node} --ros-arg', '§3 node parameters',
                     (node, '--ros-arg', '-p', 'x:=1'), ('--ros-arg',), timeout=60),
            ]
    return out


def _first_sweep_cases() -> list[Case]:
    """The classes of ``test/test_bad_input.py`` (issue 16), one case per command each."""
    out = [
        Case('clobber: plan -o the reference', 'first sweep: clobber',
             ('road2track', 'plan', '{w}/rec.mcap', '-o', '{w}/rec.mcap', '--quiet'),
             ('rec.mcap',), quick=True),
        Case('clobber: msdv --series the input', 'first sweep: clobber',
             ('road2track', 'msdv', '{w}/rec.csv', '--series', '{w}/rec.csv'), ('rec.csv',)),
        Case('clobber: record --recover -o the source', 'first sweep: clobber',
             ('road2track', 'record', '--recover', '{w}/rec.mcap', '-o', '{w}/rec.mcap'),
             ('rec.mcap',)),
        Case('clobber: misc summary --csv the log', 'first sweep: clobber',
             ('road2track', 'misc', 'summary', '{w}/ev/good_events.jsonl', '--csv',
              '{w}/ev/good_events.jsonl'), ('good_events.jsonl',)),
        Case('unwritable: plan -o in a file', 'first sweep: unwritable',
             ('road2track', 'plan', '{d}/rec.csv', '-o', '{d}/afile/p.mcap', '--quiet'),
             ('afile',)),
        Case('text: plan of a binary CSV', 'first sweep: bad text',
             _plan('{d}/binary.csv'), ('binary.csv',)),
        Case('events: torn line in the middle', 'first sweep: MISC events',
             ('road2track', 'misc', 'summary', '{d}/torn_events.jsonl'),
             ('torn_events.jsonl', 'line 3'), expect=(1,)),
        Case('events: not text', 'first sweep: MISC events',
             ('road2track', 'misc', 'summary', '{d}/not_text_events.jsonl'),
             ('not_text_events.jsonl',), expect=(1,)),
        Case('options: replay --rate nan', 'first sweep: options',
             ('road2track', 'replay', '{d}/rec.mcap', '--rate', 'nan'), ('--rate',)),
        Case('options: plan --duration inf', 'first sweep: options',
             _plan('{d}/rec.csv', extra=('--duration', 'inf')), ('--duration',)),
        Case('options: record --split-size nan', 'first sweep: options',
             ('road2track', 'record', '--split-size', 'nan'), ('--split-size',)),
        Case('options: report --jobs -1', 'first sweep: options',
             ('road2track', 'report', '{d}/rec.mcap', '-o', '{w}/r.html', '--jobs', '-1'),
             ('--jobs',)),
    ]
    out.append(Case('mcap: msdv of a recording cut short reads up to the damage',
                    'first sweep: damaged MCAP', ('road2track', 'msdv', '{d}/cut.mcap'),
                    check=_says('MSDV', 'record --recover')))
    for name in ('empty.mcap', 'garbage.mcap', 'head.mcap', 'magic_garbage.mcap'):
        out += [
            Case(f'mcap: msdv {name}', 'first sweep: damaged MCAP',
                 ('road2track', 'msdv', f'{{d}}/{name}'), (name,), quick=name == 'empty.mcap'),
            Case(f'mcap: plan {name}', 'first sweep: damaged MCAP', _plan(f'{{d}}/{name}'),
                 (name,)),
            Case(f'mcap: replay --list {name}', 'first sweep: damaged MCAP',
                 ('road2track', 'replay', '--list', f'{{d}}/{name}'), (name,)),
            Case(f'mcap: replay {name}', 'first sweep: damaged MCAP',
                 ('road2track', 'replay', f'{{d}}/{name}', '--delay', '0'), (name,),
                 timeout=60),
            Case(f'mcap: record --recover {name}', 'first sweep: damaged MCAP',
                 ('road2track', 'record', '--recover', f'{{d}}/{name}', '-o', '{w}/r.mcap'),
                 (name,)),
            Case(f'mcap: report {name}', 'first sweep: damaged MCAP',
                 ('road2track', 'report', f'{{d}}/{name}', '-o', '{w}/r.html'), (name,)),
        ]
    return out


def _full_disk_cases() -> list[Case]:
    """§5: writers on a full disk (a 64 kB tmpfs, filled; skipped where none can be mounted)."""
    full = 'full disk'
    return [
        Case('§5 misc summary --csv on a full disk', f'§5 {full}',
             ('road2track', 'misc', 'summary', '{d}/ev', '--csv', '{d}/full/study.csv'),
             ('study.csv', 'disk is full'), quick=True),
        Case('§5 msdv --series on a full disk', f'§5 {full}',
             ('road2track', 'msdv', '{d}/rec.csv', '--series', '{d}/full/s.csv'),
             ('s.csv', 'disk is full')),
        Case('§5 plan -o on a full disk', f'§5 {full}',
             ('road2track', 'plan', '{d}/rec.csv', '-o', '{d}/full/p.mcap', '--quiet',
              '--no-figure'),
             ('p.mcap', 'disk is full'), timeout=300),
        Case('§5 record --recover -o on a full disk', f'§5 {full}',
             ('road2track', 'record', '--recover', '{d}/cut.mcap', '-o', '{d}/full/r.mcap'),
             ('r.mcap',)),
    ]


def mount_full_disk(d: Path) -> bool:
    """Mount a 64 kB tmpfs at ``d/full`` and fill it; False where that is not possible."""
    target = d / 'full'
    target.mkdir(exist_ok=True)
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'road2track-sweep',
                        str(target)], capture_output=True)
    if r.returncode != 0:
        return False
    try:
        with open(target / 'filler', 'wb') as f:
            f.write(b'\0' * (1 << 20))
    except OSError:
        pass  # full: as wanted
    return True


def unmount_full_disk(d: Path) -> None:
    """Undo :func:`mount_full_disk`."""
    subprocess.run(['umount', str(d / 'full')], capture_output=True, check=False)


def cases(full_disk: bool = True) -> list[Case]:
    """Every case of the sweep (ids unique); ``full_disk``: with the §5 full-disk cases."""
    out = _issue26_cases() + _node_cases() + _first_sweep_cases()
    if full_disk:
        out += _full_disk_cases()
    ids = Counter(c.cid for c in out)
    dup = [i for i, n in ids.items() if n > 1]
    if dup:
        raise ValueError(f'duplicate case ids: {dup}')
    return out


# -- running ----------------------------------------------------------------------------------

def _error_lines(err: str) -> list[str]:
    """stderr without ROS log lines, warnings, progress and argparse's usage block."""
    out = []
    for ln in err.splitlines():
        s = ln.strip()
        if not s or s.startswith(('[INFO]', '[WARN]', '[DEBUG]', 'warning:', 'planning:',
                                  'usage:', '[replay]', '[demo]')) or ln.startswith(' '):
            continue
        out.append(s)
    return out


def classify(case: Case, rc: int | None, out: str, err: str) -> tuple[str, str]:
    """Return ``(status, why)`` of a finished (``rc``) or hung (``rc`` None) case."""
    if rc is None:
        return 'failed', 'hang (no exit within the time limit)'
    if 'Traceback (most recent call last)' in err or 'Traceback (most recent call last)' in out:
        return 'failed', 'traceback'
    if rc < 0:
        return 'failed', f'killed by signal {-rc}'
    if case.check is not None:
        problem = case.check(rc, out, err)
        return ('failed', f'wrong result: {problem}') if problem else ('clean', '')
    if rc == 0:
        return 'failed', 'exit 0 on bad input'
    lines = _error_lines(err)
    text = '\n'.join(lines)
    if not lines:
        return 'vague', f'exit {rc} without an error message'
    missing = [n for n in case.names if n not in text]
    if missing:
        return 'vague', f'the error does not name {missing}'
    if rc not in case.expect:
        return 'vague', f'exit {rc}, expected {case.expect}'
    if len(lines) > MAX_ERROR_LINES:
        return 'vague', f'{len(lines)} lines of error'
    return 'clean', ''


def _command(argv: tuple[str, ...], d: Path, w: Path) -> list[str]:
    args = [a.replace('{d}', str(d)).replace('{w}', str(w)) for a in argv]
    return [str(BIN / args[0]), *args[1:]]


def run_case(case: Case, d: Path, timeout: float) -> Result:
    """Run one case in a fresh work folder (a copy of the inputs it may overwrite)."""
    w = Path(tempfile.mkdtemp(prefix='sweep-'))
    for name in ('rec.csv', 'rec.mcap'):
        shutil.copy(d / name, w / name)
    shutil.copytree(d / 'ev', w / 'ev')
    t0 = time.monotonic()
    proc = subprocess.Popen(_command(case.argv, d, w), cwd=w, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, errors='replace',
                            env=os.environ, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=case.timeout or timeout)
        rc: int | None = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        rc = None
    finally:
        shutil.rmtree(w, ignore_errors=True)
    status, why = classify(case, rc, out, err)
    lines = _error_lines(err)
    return Result(case, status, why, rc, time.monotonic() - t0,
                  (lines[-1] if lines else '')[:300])


def sweep(selected: list[Case], d: Path, jobs: int, timeout: float,
          progress: Callable[[Result], None] | None = None) -> list[Result]:
    """Run ``selected`` on the data in ``d`` (``jobs`` at a time); return their results."""
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [pool.submit(run_case, c, d, timeout) for c in selected]
        results = []
        for f in futures:
            r = f.result()
            results.append(r)
            if progress is not None:
                progress(r)
    return results


def summary(results: list[Result]) -> str:
    """The report: vague and failed cases, counts per class, totals."""
    lines = []
    for r in results:
        if r.status != 'clean':
            lines.append(f'{r.status.upper():6s} {r.case.cid}: {r.why}'
                         + (f' | {r.first_error}' if r.first_error else ''))
    per: dict[str, Counter] = {}
    for r in results:
        per.setdefault(r.case.klass, Counter())[r.status] += 1
    lines.append('')
    lines.append(f'{"class":34s} {"cases":>5s} {"clean":>5s} {"vague":>5s} {"failed":>6s}')
    for k, c in sorted(per.items()):
        lines.append(f'{k:34s} {sum(c.values()):5d} {c["clean"]:5d} {c["vague"]:5d} '
                     f'{c["failed"]:6d}')
    tot = Counter(r.status for r in results)
    lines.append(f'{"total":34s} {len(results):5d} {tot["clean"]:5d} {tot["vague"]:5d} '
                 f'{tot["failed"]:6d}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the sweep and print its report (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--quick', action='store_true', help='a subset of every class')
    p.add_argument('--only', default='', help='cases whose id contains this text')
    p.add_argument('--jobs', type=int, default=2, help='cases at a time (default 2)')
    p.add_argument('--timeout', type=float, default=180.0,
                   help='seconds before a case counts as a hang (default 180)')
    p.add_argument('--json', default='', help='also write the results as JSON')
    p.add_argument('-v', '--verbose', action='store_true', help='a line per case as it ends')
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='sweep-data-') as tmp:
        d = build_data(Path(tmp) / 'data')
        full = mount_full_disk(d)
        if not full:
            print('(no tmpfs could be mounted: the §5 full-disk cases are left out)')
        selected = [c for c in cases(full) if (c.quick or not args.quick)
                    and args.only in c.cid]
        t0 = time.monotonic()

        def show(r: Result) -> None:
            if args.verbose:
                print(f'{r.status:6s} {r.seconds:6.1f} s  {r.case.cid}', flush=True)

        try:
            results = sweep(selected, d, args.jobs, args.timeout, show)
        finally:
            if full:
                unmount_full_disk(d)
    print(summary(results))
    print(f'({len(results)} cases in {time.monotonic() - t0:.0f} s)')
    if args.json:
        Path(args.json).write_text(json.dumps(
            [{'id': r.case.cid, 'class': r.case.klass, 'status': r.status, 'why': r.why,
              'exit': r.rc, 'seconds': round(r.seconds, 2), 'error': r.first_error}
             for r in results], indent=2) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
