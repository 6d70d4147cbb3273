"""Step 1 of the demo: the on-road drive it recreates, written into the demo's folder.

The seeded synthetic urban drive, the first seconds of a real recording (bag or MCAP), a CSV in
the planner's format, or the reference of a given plan.
"""

from __future__ import annotations

import json as _json
from pathlib import Path
import re

from mpc_planner_node import ReferenceDataError, read_reference
from recorder_node import SESSION_RECORD, iter_raw, session_record
from road2track.demo.settings import (
    DEFAULT_DURATION_S,
    PARTICIPANT,
    DemoError,
    DemoSettings,
    InputError,
    Progress,
)
from road2track.onroad import write_csv_onroad, write_onroad_mcap
from road2track_core import PlanError
from road2track_core import io as mcap_io
from road2track_core.io import McapReadError, bag, load_plan, read_plan_metadata
from road2track_core.io.bag import BagError


def onroad_participant(src: Path) -> str:
    """Return the participant id of an on-road recording, or the demo's own.

    The recording's id is used if the MISC logger accepts it (``P`` and 2-3 digits).
    """
    first = bag.mcap_files(src)[0]
    meta = mcap_io.read_metadata(first) if mcap_io.is_complete(first) else {}
    pid = meta.get('road2track.session', {}).get('participant_id', '')
    return pid if re.fullmatch(r'P\d{2,3}', pid) else PARTICIPANT


def trim_recording(src: Path, dst: Path, duration_s: float,
                   participant_id: str | None = None) -> Path:
    """Copy the first ``duration_s`` of a recording (from its first ``vehicle/state``).

    Metadata records are copied; the session's ``planned_duration_s`` becomes ``duration_s``
    and its condition ``on-road``; a recording without a session record gets one (with
    ``participant_id``, default the recording's or the demo's).
    """
    first = bag.mcap_files(src)[0]
    meta = mcap_io.read_metadata(first) if mcap_io.is_complete(first) else {}
    pid = participant_id or onroad_participant(src)
    session = meta.get(SESSION_RECORD) or session_record(
        pid, 'on-road', 1, f'{pid}-on-road-{Path(src).stem}', duration_s)
    meta[SESSION_RECORD] = {**session, 'participant_id': pid, 'condition': 'on-road',
                            'planned_duration_s': repr(float(duration_s)),
                            'trimmed_from': str(src)}
    t0 = None
    with mcap_io.Writer(dst, metadata=meta) as w:
        for m in iter_raw(src):
            if m.topic.endswith('vehicle/state') and t0 is None:
                t0 = m.log_time_ns
            if t0 is not None and m.log_time_ns - t0 > duration_s * 1e9:
                break
            w.channel(m.topic, m.type_name, m.qos)
            w.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
    if t0 is None:
        raise DemoError(f'{src}: no vehicle/state messages; not an on-road recording')
    return dst


def drive_duration(settings: DemoSettings) -> float | None:
    """Return the length of the drive to recreate [s]; None: the whole drive."""
    if settings.duration_s is not None:
        return settings.duration_s
    if settings.plan is not None:

        try:
            return load_plan(settings.plan).duration_s
        except PlanError as e:
            raise InputError(f'--plan: {e}') from e
    return None if settings.drive is not None else DEFAULT_DURATION_S


def plan_reference_file(plan: Path) -> Path:
    """Return the on-road drive a plan was made from, found beside the plan file.

    :raises DemoError: the plan names several references or none, or it is not there.
    """
    try:
        refs = _json.loads(read_plan_metadata(plan).get('references', '[]'))
    except ValueError:
        refs = []
    if len(refs) != 1:
        raise InputError(f'--plan {plan}: the plan names {len(refs)} references '
                        f'({", ".join(refs) or "none"}); pass the on-road drive with --drive')
    found = Path(plan).parent / Path(refs[0]).name
    if not found.exists():
        raise InputError(f'--plan {plan}: its reference {refs[0]} is not beside it ({found}); '
                        'pass the on-road drive with --drive FILE')
    return found


def write_onroad(settings: DemoSettings, out: Path, progress: Progress,
                  duration: float | None) -> tuple[Path, str]:
    """Write the on-road drive (step 1); return its file and the participant id."""
    progress('[1/4] on-road drive (' + ('the whole drive' if duration is None else
                                        f'{duration:.0f} s') + ')')
    src = settings.drive
    if src is None and settings.plan is not None:
        src = plan_reference_file(Path(settings.plan))
        progress(f'  the plan\'s reference: {src}')
    if src is None:

        onroad = write_onroad_mcap(out / 'onroad.mcap', duration, settings.seed)
        progress(f'  synthetic urban drive, seed {settings.seed}: {onroad}')
        return onroad, PARTICIPANT
    return _copy_onroad(Path(src), out, progress, duration)


def _copy_onroad(src: Path, out: Path, progress: Progress,
                 duration: float | None) -> tuple[Path, str]:
    """Write the first ``duration`` s (None: all) of the on-road drive ``src`` to the folder."""
    if src.resolve() == (out / 'onroad.mcap').resolve():
        return src, onroad_participant(src)  # the plan's reference is the demo's own
    if src.suffix.lower() == '.csv':

        try:
            duration = read_reference(src).duration_s if duration is None else duration
            onroad = write_csv_onroad(src, out / 'onroad.mcap', duration)
        except ReferenceDataError as e:
            raise DemoError(f'--drive: {e} (expected the planner\'s CSV: t, ax, ay[, v, '
                            f'yaw_rate] in s, m/s^2, m/s, rad/s)') from e
        progress(f'  first {duration:.0f} s of {src} (CSV, participant '
                 f'{PARTICIPANT}): {onroad}')
        return onroad, PARTICIPANT

    try:
        participant = onroad_participant(src)
        duration = _recording_span_s(src) if duration is None else duration
        onroad = trim_recording(src, out / 'onroad.mcap', duration, participant)
    except (McapReadError, BagError) as e:
        raise DemoError(f'--drive: {e}; expected an on-road recording (MCAP or bag folder '
                        f'with vehicle/state) or a CSV (t, ax, ay[, v, yaw_rate])') from e
    progress(f'  first {duration:.0f} s of {src} (participant '
             f'{participant}): {onroad}')
    return onroad, participant


def _recording_span_s(src: Path) -> float:
    """Return the time a recording spans [s] (its files' first to last message)."""
    spans = [mcap_io.time_span_ns(f) for f in bag.mcap_files(src)]
    spans = [sp for sp in spans if sp is not None]
    if not spans:
        raise DemoError(f'--drive {src}: an empty recording')
    return (max(b for _, b in spans) - min(a for a, _ in spans)) * 1e-9
