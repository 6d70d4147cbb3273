"""Finding, loading and grouping the suite's recordings for the report.

A *run* is one MCAP file written by the recorder (or several, when the recorder split one run
into parts: they share the ``run_id`` and are merged).  Its identity (participant, condition,
session, planned duration) comes from the metadata record ``road2track.session``; where that
record is missing it is taken from the ``session`` topic or from the ``session`` field the MISC
logger stamps into its messages, and the run is listed as such.

Nothing is skipped silently: every file that cannot be used, and every run that is used only in
part, gives a :class:`RunProblem` that the report lists with its consequence.

Topics are matched by their name's end, so ``/vehicle/state``, ``vehicle/state`` and
``/car/vehicle/state`` are all the vehicle state.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from road2track_core import (
    PAIRED_CONDITIONS,
    REPORT_CONDITIONS,
    SESSION_CONDITIONS,
    AbortSource,
    Condition,
    PlanError,
    TrackPlan,
    plan_from_points,
)
from road2track_core import io as mcap_io
from road2track_core.io import bag, load_plan, plan_files
from road2track_core.io.bag import split_key
from road2track_report.errors import InputError

_CONDITION_ALIASES = {
    **{name: Condition.ON_ROAD for name in (Condition.ON_ROAD, 'onroad', 'on_road', 'road')},
    **{name: Condition.TEST_TRACK for name in (Condition.TEST_TRACK, 'testtrack', 'test_track',
                                               'track')},
    Condition.GENERATED: Condition.GENERATED, 'simulated': Condition.GENERATED,
}

TOPIC_KEYS = ('vehicle/state', 'misc/rating', 'misc/prompt', 'misc/ndrt', 'abort', 'plan',
              'session')
"""The topics the report reads (relative names; matched by suffix)."""

#: a run whose vehicle data begin later than the run start is flagged only if the car was
#: moving faster than this at its first state [m/s] (a late start at standstill misses nothing)
STANDSTILL_MPS = 0.3
VEHICLE_FIELDS = {
    'ax': 'ax_mps2', 'ay': 'ay_mps2', 'az': 'az_mps2', 'roll_rate': 'roll_rate_radps',
    'pitch_rate': 'pitch_rate_radps', 'yaw_rate': 'yaw_rate_radps', 'speed': 'speed_mps',
}
"""Report channel name -> VehicleState field."""



def normalize_condition(value: str) -> str | None:
    """Return ``'on-road'``, ``'test-track'`` or ``'generated'`` for a condition string."""
    key = str(value).strip().lower().replace(' ', '-')
    return _CONDITION_ALIASES.get(key)


@dataclass
class RunProblem:
    """One thing wrong with a file or run, as listed in the report.

    :param path: the file (or files, joined by ``; ``).
    :param participant_id: the participant, where known.
    :param condition: the condition, where known.
    :param kind: a short key: ``unreadable``, ``truncated``, ``no-metadata``,
        ``unknown-condition``, ``no-vehicle-state``, ``partial``, ``aborted``, ``gap``,
        ``no-misc``, ``no-planned-duration``, ``duplicate``, ``split``, ``plan``,
        ``unpaired``.
    :param detail: what was found, in one sentence.
    :param consequence: what the report did about it.
    """

    path: str
    participant_id: str | None
    condition: str | None
    kind: str
    detail: str
    consequence: str

    def as_row(self) -> dict[str, str]:
        """Return the problem as a CSV/HTML row."""
        return {'file': self.path, 'participant': self.participant_id or '',
                'condition': self.condition or '', 'problem': self.kind,
                'detail': self.detail, 'consequence': self.consequence}


@dataclass
class VehicleSeries:
    """The decoded ``vehicle/state`` of a run: time [s] from the run start and SI channels."""

    t: np.ndarray
    channels: dict[str, np.ndarray]

    @property
    def duration_s(self) -> float:
        """Time from the run start to the last sample [s]."""
        return float(self.t[-1]) if self.t.size else 0.0


@dataclass(frozen=True)
class Rating:
    """One MISC rating: ``t_s`` is the run time, ``source`` the MiscRating source constant."""

    t_s: float
    minute_index: int
    value: int
    source: int


@dataclass(frozen=True)
class AbortEvent:
    """An abort request at run time ``t_s``."""

    t_s: float
    source: int
    reason: str

    def describe(self) -> str:
        """One phrase: when and why."""
        why = AbortSource.description_of(self.source)
        reason = f': {self.reason}' if self.reason and self.source != 0 else ''
        return f'aborted at {self.t_s:.0f} s ({why}{reason})'


@dataclass
class Run:
    """One recorded run of one participant in one condition."""

    paths: list[Path]
    participant_id: str
    condition: str
    session_number: int | None
    run_id: str
    planned_duration_s: float | None
    metadata: dict[str, dict[str, str]]
    identity_source: str
    vehicle: VehicleSeries | None = None
    ratings: list[Rating] = field(default_factory=list)
    prompts: list[tuple[float, int, float]] = field(default_factory=list)
    ndrt: list[tuple[float, int]] = field(default_factory=list)
    aborts: list[AbortEvent] = field(default_factory=list)
    plan: TrackPlan | None = None
    truncated: bool = False
    gaps: list[tuple[float, float]] = field(default_factory=list)
    start_abs_s: float = 0.0

    @property
    def label(self) -> str:
        """``participant / condition`` for the report."""
        return f'{self.participant_id} / {self.condition}'

    @property
    def path_text(self) -> str:
        """The run's files, joined by ``; ``."""
        return '; '.join(str(p) for p in self.paths)

    @property
    def duration_s(self) -> float:
        """Length of the recording: the last vehicle sample or event [s]."""
        ends = [0.0]
        if self.vehicle is not None:
            ends.append(self.vehicle.duration_s)
        ends += [r.t_s for r in self.ratings] + [t for t, _ in self.ndrt]
        ends += [p[0] for p in self.prompts] + [a.t_s for a in self.aborts]
        return float(max(ends))

    @property
    def abort(self) -> AbortEvent | None:
        """The first abort request, if any."""
        return min(self.aborts, key=lambda a: a.t_s) if self.aborts else None

    @property
    def ndrt_final(self) -> int | None:
        """The NDRT count at the end of the run (the running total of the last message)."""
        return self.ndrt[-1][1] if self.ndrt else None


@dataclass
class Study:
    """Every run found, grouped, with the problems met on the way."""

    runs: list[Run]
    problems: list[RunProblem]
    plan: TrackPlan | None
    files: list[Path]

    def by_condition(self, condition: str) -> list[Run]:
        """The runs of one condition, sorted by participant."""
        return sorted((r for r in self.runs if r.condition == condition),
                      key=lambda r: natural_key(r.participant_id))

    def participants(self) -> list[str]:
        """Every participant with at least one run, naturally sorted."""
        return sorted({r.participant_id for r in self.runs}, key=natural_key)

    def run(self, participant_id: str, condition: str) -> Run | None:
        """The run of ``participant_id`` in ``condition``, or None."""
        for r in self.runs:
            if r.participant_id == participant_id and r.condition == condition:
                return r
        return None

    def paired_participants(self) -> list[str]:
        """Participants with both an on-road and a test-track run."""
        road = {run.participant_id for run in self.by_condition(Condition.ON_ROAD)}
        track = {run.participant_id for run in self.by_condition(Condition.TEST_TRACK)}
        return sorted(road & track, key=natural_key)


def natural_key(text: str) -> list[Any]:
    """Sort key putting ``P2`` before ``P10``."""
    import re

    return [int(part) if part.isdigit() else part.lower()
            for part in re.split(r'(\d+)', str(text))]


def find_mcap_files(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """Expand files and folders (searched recursively) into a sorted list of ``.mcap`` files.

    :raises InputError: a path does not exist, a file is not ``.mcap``, or nothing was found.
    """
    out: list[Path] = []
    given = [Path(p) for p in paths]
    if not given:
        raise InputError('no runs given: expected MCAP files or folders of them')
    for p in given:
        if p.is_dir():
            if bag.is_bag(p):  # a rosbag2 bag: its files, as its metadata.yaml lists them
                try:
                    found = bag.mcap_files(p)
                except bag.BagError as e:
                    raise InputError(str(e)) from e
            else:
                found = sorted(q for q in p.rglob('*.mcap') if q.is_file())
            out.extend(found)
        elif p.is_file():
            if p.suffix.lower() != '.mcap':
                raise InputError(f'{p}: expected an .mcap recording (give a plan with --plan)')
            out.append(p)
        else:
            raise InputError(f'{p}: no such file or folder')

    # split order (run_10 after run_9), as a bag's metadata.yaml lists its files
    unique = sorted({q.resolve(): q for q in out}.values(), key=split_key)
    if not unique:
        raise InputError('no .mcap files found in ' + ', '.join(str(p) for p in given))
    return unique


def _match_topics(topics: Iterable[str]) -> dict[str, str]:
    """Map each key of :data:`TOPIC_KEYS` to the file's topic ending with it (shortest wins)."""
    out: dict[str, str] = {}
    for topic in sorted(set(topics), key=len):
        bare = topic.lstrip('/')
        for key in TOPIC_KEYS:
            if key not in out and (bare == key or bare.endswith('/' + key)):
                out[key] = topic
    return out


@dataclass
class _Raw:
    metadata: dict[str, dict[str, str]]
    messages: dict[str, list[tuple[Any, int]]]
    truncated: bool
    error: str
    vehicle: tuple[np.ndarray, dict[str, np.ndarray]] | None = None  # fast path: t, fields


def _read_file(path: Path, vectorised: bool = True) -> _Raw:
    """Read one recording with the suite's reader (:func:`road2track_core.io.read_file`).

    ``vectorised=False`` decodes every vehicle state one by one (the plain path the tests
    compare the fast one with).
    """
    damage: list[str] = []
    try:
        match = _match_topics(mcap_io.topic_types(path))
        by_topic = {topic: key for key, topic in match.items()}
        got = mcap_io.read_file(path, by_topic.get, states=['vehicle/state'],
                                on_damage=damage.append, vectorised=vectorised)
    except mcap_io.McapReadError as e:  # not MCAP, or a message that does not decode
        return _Raw({}, {}, True, str(e), None)
    vehicle = None
    cols = got.states.get('vehicle/state')
    if cols is not None:
        t = np.where(cols.stamp_s != 0.0, cols.stamp_s, cols.log_time_ns * 1e-9)
        vehicle = (t, cols.fields)
    return _Raw(got.metadata, got.messages, bool(damage), damage[0] if damage else '', vehicle)


def _stamp_s(msg: Any, log_ns: int) -> float:
    stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return stamp.sec + stamp.nanosec * 1e-9
    return log_ns * 1e-9


def _session_from(raw: _Raw) -> tuple[dict[str, str], str] | None:
    meta = raw.metadata.get('road2track.session')
    if meta and meta.get('participant_id') and meta.get('condition'):
        return dict(meta), 'metadata'
    for key in ('session', 'misc/rating', 'misc/prompt', 'misc/ndrt', 'abort'):
        for msg, _ in raw.messages.get(key, []):
            info = msg if key == 'session' else getattr(msg, 'session', None)
            if info is not None and getattr(info, 'participant_id', '') and \
                    getattr(info, 'condition', ''):
                return ({'participant_id': info.participant_id, 'condition': info.condition,
                         'session_number': str(info.session_number),
                         'planned_duration_s': str(info.planned_duration_s),
                         'run_id': info.run_id}, f'topic {key}')
    return None


def _float_or_none(text: str | None) -> float | None:
    try:
        value = float(text) if text not in (None, '') else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) and value > 0 else None


def _int_or_none(text: str | None) -> int | None:
    try:
        return int(float(text)) if text not in (None, '') else None
    except ValueError:
        return None


def plan_from_message(msg: Any, source: str) -> TrackPlan:
    """Turn a ``road2track_interfaces/Plan`` message (decoded) into a :class:`TrackPlan`.

    The plan's ``source`` is ``source``; its hash is that of its points (the message's
    ``sha256`` field is kept as ``declared_sha256``, not checked).

    :raises InputError: the plan has fewer than two points or is not a plan (non-finite values,
        a broken time grid).
    """
    import dataclasses

    cached = _PLANS.get(id(msg))  # the reader hands out one object for equal plan bytes
    if cached is not None and cached[0] is msg:
        return dataclasses.replace(cached[1], source=source)
    pts = list(msg.points)
    if len(pts) < 2:
        raise InputError(f'{source}: the plan has {len(pts)} points, expected at least two')
    try:
        plan = plan_from_points(pts, ts_s=msg.ts_s, plan_id=str(msg.plan_id),
                                declared_sha256=str(msg.sha256), source=source)
    except PlanError as e:
        raise InputError(f'{source}: not a plan ({e})') from e
    if len(_PLANS) >= 8:
        _PLANS.pop(next(iter(_PLANS)))
    _PLANS[id(msg)] = (msg, plan)  # the message is kept: its id stays its own
    return plan


_PLANS: dict[int, tuple[Any, TrackPlan]] = {}


def load_plan_file(path: str | os.PathLike) -> TrackPlan:
    """Load the generated case from a plan file (MCAP or CSV; ``road2track_core.io.plan_files``).

    The yaw rate of the generated case is ``v * curvature``.

    :raises InputError: the file does not exist or is not a plan.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f'--plan {path}: no such file')

    try:
        return load_plan(path)
    except (OSError, ValueError, KeyError, LookupError) as e:
        raise InputError(f'--plan {path}: not a readable plan ({e})') from e


def _vehicle(raw: _Raw, t0: float | None) -> tuple[VehicleSeries | None, float]:
    if raw.vehicle is not None:
        t, fields = raw.vehicle
        cols = {name: fields[fld] for name, fld in VEHICLE_FIELDS.items()}
    else:
        msgs = raw.messages.get('vehicle/state', [])
        t = np.array([_stamp_s(m, ns) for m, ns in msgs])
        cols = {name: np.array([float(getattr(m, fld, math.nan)) for m, _ in msgs])
                for name, fld in VEHICLE_FIELDS.items()}
    if t.size == 0:
        return None, (t0 if t0 is not None else 0.0)
    order = np.argsort(t, kind='stable')
    t = t[order]
    cols = {k: v[order] for k, v in cols.items()}
    keep = np.concatenate([[True], np.diff(t) > 0])  # drop repeated stamps
    start = t[0] if t0 is None else t0
    keep &= t >= start - 1e-9
    return VehicleSeries(t=t[keep] - start, channels={k: v[keep] for k, v in cols.items()}), start


def _run_start(raw: _Raw) -> float | None:
    """Absolute time [s] of the run start, from the logger's messages (stamp - run_time_s)."""
    for key in ('misc/prompt', 'misc/rating', 'misc/ndrt'):
        for msg, ns in raw.messages.get(key, []):
            rt = float(getattr(msg, 'run_time_s', math.nan))
            if math.isfinite(rt):
                return _stamp_s(msg, ns) - rt
    return None


def load_run(path: Path, problems: list[RunProblem],
             plans: list[TrackPlan] | None = None, vectorised: bool = True) -> Run | None:
    """Load one file; append what is wrong with it to ``problems``; None if unusable.

    A plan file among the runs (a ``road2track.plan`` record or a ``plan`` topic, and no
    session) is appended to ``plans`` instead. ``vectorised=False``: the plain reading path
    (every message decoded one by one), which the tests compare the fast one with.
    """
    raw = _read_run_file(path, problems, vectorised)
    if raw is None:
        return None
    ident = _session_from(raw)
    if ident is None and raw.messages.get('plan') and plans is not None and (
            plan_files.METADATA_NAME in raw.metadata or not raw.messages.get('vehicle/state')):
        _add_plan_file(raw, path, problems, plans)
        return None
    identity = _identity(ident, path, problems)
    if identity is None:
        return None
    meta, ident_source, pid, condition = identity
    t0 = _run_start(raw)
    vehicle, start = _vehicle(raw, t0)
    run = Run(paths=[path], participant_id=pid, condition=condition,
              session_number=_int_or_none(meta.get('session_number')),
              run_id=str(meta.get('run_id') or _split_stem(path)),
              planned_duration_s=_float_or_none(meta.get('planned_duration_s')),
              metadata=raw.metadata, identity_source=ident_source, vehicle=vehicle,
              truncated=raw.truncated, start_abs_s=start)
    _add_events(run, raw, start)
    recorded = raw.messages.get('plan', [])
    if recorded:
        try:
            run.plan = plan_from_message(recorded[-1][0], f'{path} (topic plan)')
        except InputError as e:
            problems.append(RunProblem(str(path), pid, condition, 'plan', str(e),
                                       'recorded plan not used'))
    _check_recorder(raw, path, pid, condition, problems)
    if raw.truncated:
        problems.append(RunProblem(
            str(path), pid, condition, 'truncated',
            f'file damaged or not closed ({raw.error}); recovered {run.duration_s:.0f} s',
            'the readable part is used'))
    return run


def _read_run_file(path: Path, problems: list[RunProblem], vectorised: bool) -> _Raw | None:
    """The file's contents; None (and a problem) when nothing of it can be read."""
    try:
        raw = _read_file(path, vectorised=vectorised)
    except OSError as e:
        problems.append(RunProblem(str(path), None, None, 'unreadable', str(e), 'not used'))
        return None
    if raw.truncated and not raw.messages and not raw.metadata and raw.vehicle is None:
        problems.append(RunProblem(str(path), None, None, 'unreadable',
                                   f'not a readable MCAP file ({raw.error})', 'not used'))
        return None
    return raw


def _add_plan_file(raw: _Raw, path: Path, problems: list[RunProblem],
                   plans: list[TrackPlan]) -> None:
    """Append the plan file's last plan to ``plans`` (or a problem when it is no plan)."""
    try:
        plans.append(plan_from_message(raw.messages['plan'][-1][0], str(path)))
    except InputError as e:
        problems.append(RunProblem(str(path), None, None, 'plan', str(e), 'not used'))


def _identity(ident: tuple[dict[str, str], str] | None, path: Path,
              problems: list[RunProblem]) -> tuple[dict[str, str], str, str, str] | None:
    """``(session metadata, where it came from, participant, condition)`` of a run.

    None (and a problem) when the run has no session or an unknown condition; a problem
    (the run used) when the identity came from a message instead of the metadata record.
    """
    if ident is None:
        problems.append(RunProblem(
            str(path), None, None, 'no-metadata',
            'no road2track.session metadata record and no session information in any message',
            'not used: participant and condition unknown'))
        return None
    meta, ident_source = ident
    condition = normalize_condition(meta.get('condition', ''))
    pid = str(meta['participant_id']).strip()
    if condition is None:
        problems.append(RunProblem(
            str(path), pid, meta.get('condition'), 'unknown-condition',
            f'condition {meta.get("condition")!r} is none of {", ".join(REPORT_CONDITIONS)}',
            'not used'))
        return None
    if ident_source != 'metadata':
        problems.append(RunProblem(
            str(path), pid, condition, 'no-metadata',
            f'no road2track.session metadata record; identity taken from the {ident_source}',
            'used'))
    return meta, ident_source, pid, condition


def _add_events(run: Run, raw: _Raw, start: float) -> None:
    """Fill the run's ratings, prompts, NDRT counts and aborts (times from ``start``)."""
    for msg, ns in raw.messages.get('misc/rating', []):
        rt = float(getattr(msg, 'run_time_s', math.nan))
        run.ratings.append(Rating(t_s=rt if math.isfinite(rt) else _stamp_s(msg, ns) - start,
                                  minute_index=int(msg.minute_index), value=int(msg.value),
                                  source=int(msg.source)))
    for msg, _ns in raw.messages.get('misc/prompt', []):
        run.prompts.append((float(msg.run_time_s), int(msg.minute_index),
                            float(getattr(msg, 'window_s', math.nan))))
    for msg, _ns in raw.messages.get('misc/ndrt', []):
        run.ndrt.append((float(msg.run_time_s), int(msg.count)))
    for msg, ns in raw.messages.get('abort', []):
        run.aborts.append(AbortEvent(_stamp_s(msg, ns) - start, int(msg.source),
                                     str(msg.reason)))
    run.ratings.sort(key=lambda r: r.t_s)
    run.ndrt.sort()


def _split_stem(path: Path) -> str:
    """``run`` for the recorder's split files ``run_000.mcap``, ``run_001.mcap``, ...

    The files of a rosbag2 bag (``run/run_0.mcap``, ``run/run_1.mcap``) are one run: ``run``.
    """
    import re

    if (path.parent / 'metadata.yaml').is_file():
        return path.parent.name

    m = re.fullmatch(r'(.+)_\d{3}', path.stem)
    return m.group(1) if m else path.stem


def _check_recorder(raw: _Raw, path: Path, pid: str, condition: str,
                    problems: list[RunProblem]) -> None:
    """List what the recorder itself reported: dropped messages, a file it did not finish."""
    end = raw.metadata.get('road2track.recorder.end')
    if end is not None:
        dropped = _int_or_none(end.get('dropped')) or 0
        if dropped > 0:
            problems.append(RunProblem(
                str(path), pid, condition, 'recorder-dropped',
                f'the recorder dropped {dropped} message(s) (queue full or write error); '
                f'{end.get("written", "?")} written', 'used; gaps are listed separately'))
    elif 'road2track.recorder' in raw.metadata and not raw.truncated:
        problems.append(RunProblem(
            str(path), pid, condition, 'unfinished',
            'the recorder did not finish this file (killed, or rewritten by record --recover)',
            'used; check the end of the run'))


def _merge(parts: list[Run]) -> Run:
    """Merge the parts of a split recording on their absolute time stamps."""
    parts = sorted(parts, key=lambda r: r.start_abs_s)
    first = parts[0]
    base = first.start_abs_s
    with_vehicle = [p for p in parts if p.vehicle is not None]
    if with_vehicle:
        t = np.concatenate([p.vehicle.t + (p.start_abs_s - base) for p in with_vehicle])
        cols = {k: np.concatenate([p.vehicle.channels[k] for p in with_vehicle])
                for k in VEHICLE_FIELDS}
        order = np.argsort(t, kind='stable')
        t = t[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        first.vehicle = VehicleSeries(t[keep], {k: v[order][keep] for k, v in cols.items()})
    for p in parts[1:]:
        first.paths += p.paths
        first.ratings += p.ratings
        first.prompts += p.prompts
        first.ndrt += p.ndrt
        first.aborts += [AbortEvent(a.t_s + p.start_abs_s - base, a.source, a.reason)
                         for a in p.aborts]
        first.truncated |= p.truncated
        first.plan = first.plan or p.plan
    first.ratings.sort(key=lambda r: r.t_s)
    first.ndrt.sort()
    return first


def _load_one(path: Path, vectorised: bool = True
              ) -> tuple[Run | None, list[RunProblem], list[TrackPlan]]:
    problems: list[RunProblem] = []
    plans: list[TrackPlan] = []
    return load_run(path, problems, plans, vectorised), problems, plans


def _load_all(files: list[Path], jobs: int, vectorised: bool = True
              ) -> list[tuple[Run | None, list[RunProblem], list[TrackPlan]]]:
    """Load the files, in ``jobs`` processes where that pays (many files); in file order."""
    if jobs == 0:
        jobs = min(8, os.cpu_count() or 1) if len(files) >= 8 else 1
    if jobs <= 1 or len(files) < 2:
        return [_load_one(p, vectorised) for p in files]
    import concurrent.futures as cf
    import multiprocessing

    ctx = multiprocessing.get_context('spawn')  # no fork of a threaded parent
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(files)), mp_context=ctx) as pool:
        return list(pool.map(_load_one, files, [vectorised] * len(files), chunksize=1))


def collect(paths: Iterable[str | os.PathLike], plan_path: str | os.PathLike | None = None,
            max_gap_s: float = 1.0, partial_tolerance_s: float = 5.0, jobs: int = 1,
            vectorised: bool = True) -> Study:
    """Load every run under ``paths``, group them and list what is missing or partial.

    :param paths: MCAP files or folders of them.
    :param plan_path: the plan file (the generated case); without it, a plan file among
        ``paths``, then the plan recorded in the test-track runs, then a run of condition
        ``generated``.
    :param max_gap_s: vehicle-state gaps longer than this are listed [s].
    :param partial_tolerance_s: a run ending more than this before its planned duration is
        partial (or aborted) [s].
    :param jobs: processes loading files at once; 0: one per core (up to 8) for 8 files or
        more.
    :param vectorised: False: the plain reading path (see :func:`load_run`).
    :raises InputError: a path does not exist, or nothing usable was found, or ``jobs`` < 0.
    """
    if jobs < 0:
        raise InputError(f'jobs: expected 0 (automatic) or a positive number, got {jobs}')
    files = find_mcap_files(paths)
    problems: list[RunProblem] = []
    found_plans: list[TrackPlan] = []
    loaded = []
    for run, run_problems, plans in _load_all(files, jobs, vectorised):
        problems += run_problems
        found_plans += plans
        if run is not None:
            loaded.append(run)
    runs = _longest_runs(_merge_splits(loaded, problems), problems)
    for r in runs:
        _check_run(r, problems, max_gap_s, partial_tolerance_s)
    plan = _choose_plan(plan_path, runs, problems, found_plans)
    runs.sort(key=lambda r: (natural_key(r.participant_id),
                             SESSION_CONDITIONS.index(r.condition)))
    if not runs and plan is None:
        raise InputError('no usable run found in ' + ', '.join(str(p) for p in files)
                         + ': ' + '; '.join(f'{p.path}: {p.detail}' for p in problems))
    study = Study(runs=runs, problems=problems, plan=plan, files=files)
    _add_unpaired(study)
    return study


def _merge_splits(loaded: list[Run], problems: list[RunProblem]) -> list[Run]:
    """Split recordings (one run id in several files) merged into one run each."""
    by_id: dict[tuple[str, str, str], list[Run]] = defaultdict(list)
    for r in loaded:
        by_id[(r.participant_id, r.condition, r.run_id)].append(r)
    merged = []
    for parts in by_id.values():
        if len(parts) > 1:
            problems.append(RunProblem(
                '; '.join(str(p.paths[0]) for p in parts), parts[0].participant_id,
                parts[0].condition, 'split',
                f'run {parts[0].run_id} is in {len(parts)} files', 'merged into one run'))
        merged.append(_merge(parts) if len(parts) > 1 else parts[0])
    return merged


def _longest_runs(merged: list[Run], problems: list[RunProblem]) -> list[Run]:
    """One run per participant and condition: the longest; the others are problems."""
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in merged:
        groups[(r.participant_id, r.condition)].append(r)
    runs = []
    for (pid, cond), group in groups.items():
        group.sort(key=lambda r: (r.vehicle.duration_s if r.vehicle else 0.0, r.duration_s),
                   reverse=True)
        runs.append(group[0])
        for other in group[1:]:
            problems.append(RunProblem(
                other.path_text, pid, cond, 'duplicate',
                f'{len(group)} runs of {pid} in {cond} (run ids '
                f'{", ".join(g.run_id for g in group)})',
                f'not used; the longest run {group[0].run_id} is used'))
    return runs


def _add_unpaired(study: Study) -> None:
    """A problem for every participant with a driven run in only one of the two conditions."""
    for pid in study.participants():
        have = {run.condition for run in study.runs if run.participant_id == pid}
        missing = [cond for cond in PAIRED_CONDITIONS if cond not in have]
        if missing and have - {'generated'}:
            study.problems.append(RunProblem('', pid, ', '.join(missing), 'unpaired',
                                             f'no {" and no ".join(missing)} run of {pid}',
                                             'left out of the paired analyses (MISC_max fit, '
                                             'Wilcoxon, ANOVA)'))


def _check_run(r: Run, problems: list[RunProblem], max_gap_s: float,
               tolerance_s: float) -> None:
    if r.vehicle is None or r.vehicle.t.size < 2:
        r.vehicle = None
        problems.append(RunProblem(r.path_text, r.participant_id, r.condition,
                                   'no-vehicle-state', 'no vehicle/state messages',
                                   'no MSDV, spectra or time traces; MISC and NDRT used'))
    else:
        dt = np.diff(r.vehicle.t)
        rate = 1.0 / float(np.median(dt)) if dt.size else 0.0
        big = np.flatnonzero(dt > max_gap_s)
        r.gaps = [(float(r.vehicle.t[i]), float(dt[i])) for i in big]
        first = float(r.vehicle.t[0])
        v0 = float(r.vehicle.channels['speed'][0])
        if first > max_gap_s and not (v0 < STANDSTILL_MPS):  # moving, or speed unknown (NaN)
            problems.append(RunProblem(
                r.path_text, r.participant_id, r.condition, 'late-start',
                f'vehicle/state begins {first:.1f} s after the run start, the car moving '
                f'(speed {v0:.1f} m/s)', 'MSDV from the first state on; its weighting '
                'filters start as if that state had been steady before, so this MSDV is '
                'biased'))
        if r.gaps:
            text = ', '.join(f'{g:.1f} s at {t:.0f} s' for t, g in r.gaps[:5])
            more = f' and {len(r.gaps) - 5} more' if len(r.gaps) > 5 else ''
            problems.append(RunProblem(r.path_text, r.participant_id, r.condition, 'gap',
                                       f'vehicle/state gaps: {text}{more} (bus rate '
                                       f'{rate:.0f} Hz)', 'gaps interpolated; listed'))
    if not r.ratings:
        problems.append(RunProblem(r.path_text, r.participant_id, r.condition, 'no-misc',
                                   'no misc/rating messages', 'no MISC series for this run'))
    if r.planned_duration_s is None:
        problems.append(RunProblem(r.path_text, r.participant_id, r.condition,
                                   'no-planned-duration',
                                   'planned_duration_s missing in the session record',
                                   'completeness not checked; MISC filled to the last rating'))
        return
    end = r.vehicle.duration_s if r.vehicle is not None else r.duration_s
    if end < r.planned_duration_s - tolerance_s:
        if r.abort is not None and r.abort.t_s <= end + tolerance_s:
            problems.append(RunProblem(
                r.path_text, r.participant_id, r.condition, 'aborted',
                f'{r.abort.describe()} of {r.planned_duration_s:.0f} s planned',
                'MISC filled to the planned duration (last rating); MSDV up to the abort, '
                'left out of the full-run MSDV comparison'))
        else:
            problems.append(RunProblem(
                r.path_text, r.participant_id, r.condition, 'partial',
                f'recording ends at {end:.0f} s of {r.planned_duration_s:.0f} s planned '
                'without an abort', 'left out of the full-run MSDV comparison; '
                'MISC filled to the planned duration'))


def is_complete(r: Run, tolerance_s: float = 5.0) -> bool:
    """True if the run has vehicle data covering its planned duration (within tolerance)."""
    return (r.vehicle is not None and r.planned_duration_s is not None
            and r.vehicle.duration_s >= r.planned_duration_s - tolerance_s)


def _choose_plan(plan_path: str | os.PathLike | None, runs: list[Run],
                 problems: list[RunProblem], found: list[TrackPlan]) -> TrackPlan | None:
    """The generated case: ``--plan``, else a plan file among the runs, else a recorded plan."""
    recorded = [run.plan for run in runs
                if run.condition == Condition.TEST_TRACK and run.plan is not None]
    if plan_path is not None:
        plan, origin = load_plan_file(plan_path), '--plan'
    elif found:
        plan, origin = found[0], 'the plan file'
    elif recorded:
        plan, origin = recorded[0], 'the recorded plan'
    else:
        return None
    for other in found:
        if other is not plan and other.sha256 != plan.sha256:
            problems.append(RunProblem(
                other.source, None, None, 'plan',
                f'plan file {other.plan_id} ({other.sha256[:12]}) among the runs differs from '
                f'{origin} {plan.plan_id} ({plan.sha256[:12]})',
                f'not used; the generated case is {plan.source}'))
    for run in runs:
        if run.plan is not None and run.plan is not plan and run.plan.sha256 != plan.sha256:
            problems.append(RunProblem(
                run.path_text, run.participant_id, run.condition, 'plan',
                f'recorded plan {run.plan.plan_id} ({run.plan.sha256[:12]}) differs from '
                f'{origin} {plan.plan_id} ({plan.sha256[:12]})',
                f'the run is used; the generated case is {plan.source}'))
    return plan
