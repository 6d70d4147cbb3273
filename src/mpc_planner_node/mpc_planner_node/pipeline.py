"""One call from reference files (or arrays) to a saved plan, report and figure.

This is what ``road2track plan`` runs, and the API for scripts and the demo::

    from mpc_planner_node.pipeline import plan_files, write_outputs
    out = plan_files(['drive1.mcap', 'drive2.csv'], config_path='planner.yaml')
    write_outputs(out, 'plan.mcap', csv_path='plan.csv', report_path='report.json')

For a quick synthetic drive: ``plan_urban(duration_s=300, seed=1)``.
"""

from __future__ import annotations

from dataclasses import dataclass
import datetime as _dt
import json
from pathlib import Path
from typing import Any

from mpc_planner_node.config import PlannerConfig, load_config
from mpc_planner_node.planner import PlanResult, ProgressFn, plan_reference
from mpc_planner_node.reference import Reference, average, preprocess, read_reference


@dataclass
class PlanOutput:
    """A finished plan with everything needed to write its files."""

    result: PlanResult
    config: PlannerConfig
    references: list[str]
    lags_s: list[float]
    report: dict[str, Any]


def default_plan_id(stem: str) -> str:
    """Return ``<stem>-<UTC time>``, the default plan id."""
    now = _dt.datetime.now(_dt.UTC).strftime('%Y%m%dT%H%M%SZ')
    return f'{stem}-{now}'


def plan_references(refs: list[Reference], cfg: PlannerConfig | None = None,
                    align: str = 'xcorr', plan_id: str | None = None,
                    progress: ProgressFn | None = None, max_duration_s: float | None = None,
                    solver=None) -> PlanOutput:
    """Preprocess, average and plan raw references.

    :param refs: raw references (as read from files, any sample rate >= 1/Ts).
    :param cfg: planner configuration (default: the paper's values).
    :param align: how several references are aligned (``'xcorr'`` or ``'time'``).
    :param plan_id: plan id (default ``<first source>-<UTC time>``).
    :param progress: progress callback ``(done, total)``.
    :param max_duration_s: plan only the first this many seconds of the averaged reference.
    :param solver: a prebuilt solver to reuse.
    """
    from mpc_planner_node.fidelity import fidelity_report

    cfg = cfg or PlannerConfig()
    ts = cfg.mpc.ts_s
    pre = [preprocess(r, ts) for r in refs]
    ref, lags = average(pre, align=align)
    if max_duration_s is not None:
        n = int(max_duration_s / ts) + 1
        ref = Reference(ref.t_s[:n], ref.ax_mps2[:n], ref.ay_mps2[:n],
                        None if ref.v_mps is None else ref.v_mps[:n],
                        None if ref.yaw_rate_radps is None else ref.yaw_rate_radps[:n],
                        sources=ref.sources, notes=ref.notes)
    names = list(ref.sources)
    pid = plan_id or default_plan_id(Path(names[0]).stem if names else 'plan')
    result = plan_reference(ref, cfg, progress=progress, plan_id=pid, solver=solver)
    report = fidelity_report(result, cfg, references=names)
    report['reference_lags_s'] = lags
    report['notes'] = list(ref.notes)
    return PlanOutput(result=result, config=cfg, references=names, lags_s=lags, report=report)


def plan_files(paths: list[str | Path], config_path: str | Path | None = None,
               cfg: PlannerConfig | None = None, **kwargs: Any) -> PlanOutput:
    """Read reference files (CSV or MCAP) and plan them (see :func:`plan_references`)."""
    if cfg is None:
        cfg = load_config(config_path)
    refs = [read_reference(p) for p in paths]
    return plan_references(refs, cfg, **kwargs)


def plan_urban(duration_s: float = 300.0, seed: int = 1, cfg: PlannerConfig | None = None,
               **kwargs: Any) -> PlanOutput:
    """Plan the seeded synthetic urban drive of :mod:`mpc_planner_node.urban`."""
    from mpc_planner_node.urban import urban_drive

    d = urban_drive(duration_s, seed=seed)
    ref = Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                    sources=(f'urban-seed{seed}-{duration_s:g}s',))
    return plan_references([ref], cfg, **kwargs)


def write_outputs(out: PlanOutput, plan_path: str | Path, csv_path: str | Path | None = None,
                  report_path: str | Path | None = None,
                  figure_path: str | Path | None = None) -> list[Path]:
    """Write the plan MCAP and, where given, the CSV, the JSON report and the PNG figure."""
    from mpc_planner_node.fidelity import plot
    from mpc_planner_node.plan_io import save_plan, save_plan_csv

    yaml_text = out.config.to_yaml()
    summary = {k: out.report['solver'][k] for k in
               ('method', 'mpc_steps', 'failed_steps', 'retried_steps', 'fallback_steps',
                'step_ms_median', 'step_ms_p95')}
    written = [save_plan(out.result.plan, plan_path, yaml_text, out.references, summary)]
    if csv_path:
        written.append(save_plan_csv(out.result.plan, csv_path, yaml_text, out.references,
                                     summary))
    if report_path:
        p = Path(report_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(out.report, indent=2) + '\n')
        written.append(p)
    if figure_path:
        written.append(plot(out.result, out.config, figure_path))
    return written
