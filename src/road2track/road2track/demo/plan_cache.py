"""Step 2 of the demo: the plan of the on-road drive, made or taken from a plan cache."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
import shutil
import time
from typing import Any

import mpc_planner_node
from mpc_planner_node import plan_files, write_outputs
from road2track.demo.settings import Progress
import road2track_core
from road2track_core.area import Area, paper_rectangle


def plan_drive(onroad: Path, out_dir: Path, duration_s: float, progress: Progress,
               cfg: Any = None) -> Path:
    """Plan ``onroad`` onto the track; return the plan file (report and figure beside it).

    :param cfg: the planner configuration (:func:`road2track.demo.settings.planner_config`, a
        test area of ``--area``); None: the paper's, on its 175 m x 70 m rectangle.
    """
    last = [-1]
    t0 = time.monotonic()

    def on_progress(done: int, total: int) -> None:
        pct = int(100 * done / max(total, 1))
        if pct // 20 > last[0]:
            last[0] = pct // 20
            progress(f'  planning: {pct:3d} % ({done}/{total} MPC steps, '
                     f'{time.monotonic() - t0:.0f} s)')

    out = plan_files([str(onroad)], cfg=cfg, progress=on_progress, max_duration_s=duration_s,
                     plan_id=f'demo-{onroad.stem}')
    plan = out_dir / 'plan.mcap'
    write_outputs(out, plan, report_path=out_dir / 'plan_report.json',
                  figure_path=out_dir / 'plan.png')
    rep = out.report['msdv_mps1_5']
    progress(f'  plan: {out.report["n_points"]} points, {out.report["duration_s"]:.0f} s, '
             f'MSDV_total generated {rep["total"]["generated"]:.2f} vs road '
             f'{rep["total"]["road"]:.2f} m/s^1.5 ({rep["total"]["difference_pct"]:+.0f} %; '
             f'ISO 2631-1, unfiltered; the reference filters kept '
             f'{rep["total"]["reference_kept_pct"]:.0f} %), '
             f'{time.monotonic() - t0:.0f} s')
    return plan


#: The files of a plan (:func:`plan_drive` writes them into the demo's folder).
PLAN_FILES = ('plan.mcap', 'plan_report.json', 'plan.png')


def default_plan_cache() -> Path:
    """Return the plan cache of the benchmarks and tests: ``$XDG_CACHE_HOME/road2track/...``.

    (``~/.cache/road2track/demo_plans`` when ``XDG_CACHE_HOME`` is not set.)
    """
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'road2track' / 'demo_plans'


def plan_cache_key(onroad: Path, area: Area | None = None) -> str:
    """Return the key of the plan of ``onroad``: a digest of the recording, the area and the code.

    The area is the test area's SHA-256 (:attr:`road2track_core.area.Area.sha256`; None: the
    paper's rectangle), so a plan made on another area is never reused. The code is every
    Python file of the planner (``mpc_planner_node``) and the modules of ``road2track_core`` it
    uses (vehicle model, plan type, errors, vocabulary, area: the top-level ones, not the CAN
    codec), so a change there makes a new plan.
    """
    h = hashlib.sha256(Path(onroad).read_bytes())
    h.update(b'area ' + (area if area is not None else paper_rectangle()).sha256.encode())
    for pkg, pattern in ((mpc_planner_node, '**/*.py'), (road2track_core, '*.py')):
        root = Path(pkg.__file__).resolve().parent
        for f in sorted(root.glob(pattern)):
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:32]


def cached_plan(onroad: Path, out_dir: Path, duration_s: float, cache: Path,
                progress: Progress, cfg: Any = None) -> tuple[Path, bool]:
    """Return the plan of ``onroad`` in ``out_dir``, from ``cache`` if it holds it.

    A plan not in ``cache`` is made (:func:`plan_drive`, with ``cfg``: the planner
    configuration of a test area, None: the paper's) and copied there; the key holds the
    area's hash (:func:`plan_cache_key`).

    :returns: (the plan file in ``out_dir``, True if it came from the cache).
    """
    entry = Path(cache) / plan_cache_key(onroad, None if cfg is None else cfg.track.shape)
    if all((entry / f).is_file() for f in PLAN_FILES):
        for f in PLAN_FILES:
            shutil.copyfile(entry / f, Path(out_dir) / f)
        progress(f'  plan: from the cache {entry} (same on-road drive, same area, same '
                 'planner code)')
        return Path(out_dir) / PLAN_FILES[0], True
    plan = plan_drive(onroad, out_dir, duration_s, progress, cfg)
    tmp = entry.with_name(entry.name + f'.tmp{os.getpid()}')
    tmp.mkdir(parents=True, exist_ok=True)
    for f in PLAN_FILES:
        shutil.copyfile(Path(out_dir) / f, tmp / f)
    try:
        tmp.rename(entry)
    except OSError:  # another run stored it first
        shutil.rmtree(tmp, ignore_errors=True)
    return plan, False
