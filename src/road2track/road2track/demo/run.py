"""The whole demo, its four steps in one folder: :func:`run_demo`."""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import os
from pathlib import Path
import time
from typing import Any

from road2track.bringup.launch import Launcher, LaunchError
from road2track.demo.compare import compare_run
from road2track.demo.graph import drive_plan
from road2track.demo.inputs import drive_duration, write_onroad
from road2track.demo.plan_cache import cached_plan, plan_drive
from road2track.demo.settings import (
    RUN_NAME,
    DemoError,
    DemoResult,
    DemoSettings,
    InputError,
    Progress,
    planner_config,
)
from road2track_core import PlanError
from road2track_core.area import Area
from road2track_core.io import files, load_plan


def run_demo(settings: DemoSettings, progress: Progress = print) -> DemoResult:
    """Run the whole demo; see the module docstring.

    The folder gets a manifest of what the demo wrote (:func:`road2track_core.io.files.
    write_manifest`), also after a failure. A folder that holds an earlier demo is replaced
    as a whole when the new run is complete: the run is written into a temporary folder
    beside it and swapped in atomically; a failed run leaves the earlier one as it was.

    :raises DemoError: a step failed (the message names the step and what went wrong).
    :raises road2track_core.io.files.FileCheckError: the folder holds files the demo did not write.
    """
    final = Path(settings.out_dir)
    with files.OutputSet() as outs:
        replacing = files.check_own_folder('-o', final, 'demo')
        out = outs.folder(final, command='demo') if replacing else final
        out.mkdir(parents=True, exist_ok=True)
        try:
            result = _run_demo_in(settings, out, progress)
        except BaseException:
            _keep_failed(out, final, replacing, progress)
            raise
        if replacing:
            result = _moved(result, out, final)
        (out / 'demo_summary.json').write_text(json.dumps(result.summary(), indent=2,
                                                          default=str) + '\n')
        if not replacing:
            files.write_manifest(out, 'demo')
    return result


def _keep_failed(out: Path, final: Path, replacing: bool, progress: Progress) -> None:
    """Mark a failed run's folder as the demo's (a rerun may replace it); keep its logs.

    A failed run that was to replace an earlier one moves to ``<DIR>.failed-<UTC time>``
    beside it (the earlier run stays in ``DIR``).
    """
    with contextlib.suppress(OSError):
        if replacing:
            stamp = _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')
            kept = final.with_name(f'{final.name}.failed-{stamp}')
            os.rename(out, kept)
            progress(f'  the failed run is kept in {kept} (its logs); {final} holds the '
                     'earlier run, as it was')
            out = kept
        files.write_manifest(out, 'demo')


def _moved(result: DemoResult, old: Path, new: Path) -> DemoResult:
    """Return ``result`` with its paths below ``old`` moved below ``new``."""

    def move(p: Any) -> Any:
        try:
            return type(p)(new / Path(p).relative_to(old))
        except ValueError:
            return p

    return dataclasses.replace(
        result, out_dir=new, onroad=move(result.onroad), plan=move(result.plan),
        run=move(result.run), figure=move(result.figure),
        files={k: move(v) for k, v in result.files.items()})


def _run_demo_in(settings: DemoSettings, out: Path, progress: Progress) -> DemoResult:
    """Run the demo's four steps with every file in ``out`` (see :func:`run_demo`)."""
    t0 = time.monotonic()
    duration = drive_duration(settings)
    onroad, participant = write_onroad(settings, out, progress, duration)
    plan, cached, planning_s, area = _plan_step(settings, onroad, out, duration, progress)
    progress('[3/4] closed-loop drive: bus, simulated vehicle, bridge, planner, MSDV monitor, '
             'MISC logger + scripted participant, recorder')
    launcher = Launcher(out / 'logs')
    try:
        drive = drive_plan(plan, out, settings, progress, launcher, participant)
    except LaunchError as e:
        raise DemoError(f'a node failed: {e}') from e
    drive.update(planning_s=planning_s, plan_cached=cached)
    run = out / RUN_NAME
    if not (run / 'metadata.yaml').is_file():
        raise DemoError(f'the recorder wrote no bag {run}; see {out / "logs" / "recorder.log"}')
    progress(f'  drive: {drive["driven_s"]:.0f} s'
             + (f' simulated in {drive["driven_wall_s"]:.0f} s of wall time '
                f'({drive["speed_achieved"]:.2f}x real time)' if settings.speed is not None
                else '') + ', '
             f'{"reached the end of the plan" if drive["finished"] else drive.get("note", "")}')
    timing = drive.get('vehicle_timing') or {}
    if timing.get('lost_s', 0.0) > 0:
        progress(f'  warning: the host stalled the simulated vehicle for longer than it can '
                 f'catch up ({timing["lost_s"]:.1f} s lost, the longest stall '
                 f'{timing["max_late_ms"]:.0f} ms): the drive is stretched in time and its MSDV '
                 f'is not the plan\'s; --speed runs it on simulated time, where stalls do not '
                 f'count')
    progress('[4/4] MSDV table and path figure')
    result = compare_run(onroad, run, plan, out, participant, drive, area)
    result.drive['total_s'] = time.monotonic() - t0
    return result


def _plan_step(settings: DemoSettings, onroad: Path, out: Path, duration: float,
               progress: Progress) -> tuple[Path, bool, float, Area]:
    """Step 2: the plan to drive (given, cached or planned), whether cached, the time, its area."""
    cfg = planner_config(settings)  # None: the paper's, on its rectangle
    progress('[2/4] the plan to drive' if settings.plan is not None else
             '[2/4] planning it onto '
             + ('the 175 m x 70 m track' if cfg is None else 'the test area of --area')
             + ' (MPC, Np = 90, Ts = 0.1 s)')
    if cfg is not None:
        progress(f'  test area: {cfg.track.shape.describe()} ({settings.area})')
    t_plan = time.monotonic()
    cached = False
    if settings.plan is not None:
        plan = Path(settings.plan)
        progress(f'  the given plan {plan} (no planning)')
    elif settings.plan_cache is None:
        plan = plan_drive(onroad, out, duration, progress, cfg)
    else:
        plan, cached = cached_plan(onroad, out, duration, settings.plan_cache, progress, cfg)
    planning_s = time.monotonic() - t_plan
    if cfg is None:
        area = plan_area(plan)
        progress(f'  test area: {area.describe()} (the plan\'s)')
    else:
        area = cfg.track.shape  # the plan's too (planned on it, or --plan checked against it)
    return plan, cached, planning_s, area


def plan_area(plan: Path) -> Area:
    """Return the test area a plan was made on (the paper's rectangle if it records none)."""
    try:
        return load_plan(plan).test_area
    except PlanError as e:
        raise InputError(f'--plan: {e}') from e


def default_out_dir() -> Path:
    """Return ``road2track_demo/<UTC time>`` below the working directory."""
    return Path('road2track_demo') / _dt.datetime.now(_dt.UTC).strftime('%Y%m%d_%H%M%S')


def env_ok() -> str | None:
    """Return why the demo cannot run here, or None."""
    if not os.environ.get('AMENT_PREFIX_PATH'):
        return 'AMENT_PREFIX_PATH is not set: run scripts/setup.sh or source the ROS install'
    return None
