"""Step 4 of the demo: the paper's MSDV table and the figure of the driven path.

The table comes from :mod:`road2track_report.analysis`, the numbers ``road2track report`` gives.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from road2track.demo.settings import PARTICIPANT, DemoResult
from road2track_core import io as mcap_io
from road2track_core.area import Area, rectangle
from road2track_core.io import bag, load_plan
from road2track_report import Settings, analyse, collect


def msdv_table(onroad: Path, run: Path, plan: Path, participant: str = PARTICIPANT
               ) -> tuple[Any, str, list[str]]:
    """Return the paper's MSDV table (DataFrame), its text, and the analysis notes."""
    study = collect([str(onroad), str(run)], str(plan))
    a = analyse(study, Settings(example_participant=participant))
    # the study-level analyses (MISC_max fit, ANOVA) need more than one run: not news here
    notes = [n for n in a.notes if 'ANOVA' not in n and 'MISC_max fit' not in n]
    return a.table_one, format_table(a.table_one), notes + [
        f'{p.kind}: {p.detail} ({p.consequence})' for p in study.problems
        if p.kind not in ('no-misc', 'unpaired')]


ROW_NAMES = {'x': 'MSDV_x', 'y': 'MSDV_y', 'z': 'MSDV_z', 'yaw': 'MSDV_yaw',
             'roll': 'MSDV_roll', 'pitch': 'MSDV_pitch', 'total_all': 'MSDV_total (all)',
             'total': 'MSDV_total (x, y)'}


def format_table(table: Any) -> str:
    """Return the paper-style table text: generated / % / test-track / % / on-road."""
    def num(v: float) -> str:
        return '      x' if v is None or not math.isfinite(v) else f'{v:7.2f}'

    def pct(v: float) -> str:
        return '     x' if v is None or not math.isfinite(v) else f'{v:+5.0f}%'

    head = (f'{"":19s} {"unit":10s} {"generated":>9s} {"%":>6s} {"test-track":>10s} '
            f'{"%":>6s} {"on-road":>8s}')
    lines = [head, '-' * len(head)]
    for _, r in table.iterrows():
        lines.append(f'{ROW_NAMES.get(r["axis"], r["axis"]):19s} {r["unit"]:10s} '
                     f'{num(r["generated"]):>9s} {pct(r["generated_pct"]):>6s} '
                     f'{num(r["test-track"]):>10s} {pct(r["test-track_pct"]):>6s} '
                     f'{num(r["on-road"]):>8s}')
    lines.append('% = 100 (case - on-road) / on-road; x = not in that case (the plan has no '
                 'vertical, roll or pitch motion)')
    return '\n'.join(lines)


def path_figure(run: Path, plan: Path, out: Path, track=(175.0, 70.0),
                area: Area | None = None) -> Path:
    """Draw the plan and the driven path (the bridge's vehicle/state pose) on the test area.

    The area is ``area`` (the demo's ``--area``), else the plan's own, else the ``track``
    rectangle; its edge is drawn black, its no-go zones hatched red.
    """
    # lazy: matplotlib is imported only to draw, with its non-interactive backend chosen first
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    p = load_plan(plan)
    xs, ys, stops = [], [], []
    for topic, msg, _ in (m for f in bag.mcap_files(run) for m in mcap_io.read_messages(f)):
        if topic.endswith('vehicle/state') and msg.has_pose and math.isfinite(msg.x_m):
            xs.append(msg.x_m)
            ys.append(msg.y_m)
            if msg.speed_mps < 0.1:
                stops.append((msg.x_m, msg.y_m))
    fig, ax = plt.subplots(figsize=(10, 4.8))
    if area is None:  # the plan's own test area
        area = p.area if p.area is not None else rectangle(*track)
    rings = area.outlines()
    for r in rings['edge']:
        ax.plot(r[:, 0], r[:, 1], 'k-', lw=2)
    for i, r in enumerate(rings['nogo']):
        ax.fill(r[:, 0], r[:, 1], facecolor='none', edgecolor='firebrick', hatch='//',
                label='no-go zone' if i == 0 else None)
    ax.plot(p.x_m, p.y_m, '--', color='tab:blue', lw=1.2, label='plan')
    ax.plot(xs, ys, '-', color='tab:orange', lw=1.5, label='driven (simulated vehicle)')
    if stops:
        sx, sy = zip(*stops, strict=True)
        ax.plot(sx, sy, 'o', color='tab:red', ms=4, label='standstill')
    ax.plot(p.x_m[0], p.y_m[0], 'k^', ms=8, label='start')
    x0, y0, x1, y1 = area.bounds
    ax.set_xlim(x0 - 5, x1 + 5)
    ax.set_ylim(y0 - 5, y1 + 5)
    ax.set_aspect('equal')
    ax.set_xlabel('X [m]')
    ax.set_ylabel('Y [m]')
    name = area.name or f'{x1 - x0:g} m x {y1 - y0:g} m area'
    ax.set_title(f'Driven path on the {name} ({p.plan_id})')
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def compare_run(onroad: Path, run: Path, plan: Path, out: Path, participant: str,
                drive: dict[str, Any], area: Area | None = None) -> DemoResult:
    """Step 4: the MSDV table and the path figure of the run (on ``area``: the plan's)."""
    table, text, notes = msdv_table(onroad, run, plan, participant)
    figure = path_figure(run, plan, out / 'path.png', area=area)
    result = DemoResult(out_dir=out, onroad=onroad, plan=plan, run=run, figure=figure,
                        table=table, table_text=text, drive=drive, notes=notes,
                        participant=participant,
                        area=area.describe() if area is not None else '')
    result.files = {'onroad': str(onroad), 'plan': str(plan), 'plan_report':
                    str(out / 'plan_report.json'), 'plan_figure': str(out / 'plan.png'),
                    'run': str(run), 'path_figure': str(figure), 'logs': str(out / 'logs'),
                    'misc': str(out / 'misc')}
    return result
