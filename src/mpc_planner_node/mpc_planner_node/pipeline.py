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
from mpc_planner_node.errors import Error
from mpc_planner_node.fidelity import fidelity_report, plot
from mpc_planner_node.planner import PlanResult, ProgressFn, plan_reference
from mpc_planner_node.reference import Reference, average, preprocess, read_reference
from mpc_planner_node.reference_checks import MAX_GAP_S, check_length, check_references
from mpc_planner_node.urban import urban_drive
from road2track_core.io import save_plan, save_plan_csv
from road2track_core.io.files import atomic_path, atomic_write_text, check_outputs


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
                    solver=None, max_gap_s: float = MAX_GAP_S) -> PlanOutput:
    """Preprocess, average and plan raw references.

    :param refs: raw references (as read from files, any sample rate >= 1/Ts).
    :param cfg: planner configuration (default: the paper's values).
    :param align: how several references are aligned (``'xcorr'`` or ``'time'``).
    :param plan_id: plan id (default ``<first source>-<UTC time>``).
    :param progress: progress callback ``(done, total)``.
    :param max_duration_s: plan only the first this many seconds of the averaged reference.
    :param solver: a prebuilt solver to reuse.
    :param max_gap_s: refuse references with longer gaps between samples [s]
        (:mod:`mpc_planner_node.reference_checks`).
    :raises ReferenceDataError: a reference with a gap, without motion or too short (also
        the aligned common stretch and the ``max_duration_s`` cut), before planning.
    """
    cfg = cfg or PlannerConfig()
    ref, lags = _prepared_reference(refs, cfg, align, max_duration_s, max_gap_s)
    names = list(ref.sources)
    pid = plan_id or default_plan_id(Path(names[0]).stem if names else 'plan')
    result = plan_reference(ref, cfg, progress=progress, plan_id=pid, solver=solver)
    report = fidelity_report(result, cfg, references=names)
    report['reference_lags_s'] = lags
    report['notes'] = list(ref.notes)
    return PlanOutput(result=result, config=cfg, references=names, lags_s=lags, report=report)


def _prepared_reference(refs: list[Reference], cfg: PlannerConfig, align: str,
                        max_duration_s: float | None, max_gap_s: float
                        ) -> tuple[Reference, list[float]]:
    """Check, preprocess and average the raw references; cut to ``max_duration_s``.

    :raises ReferenceDataError: see :func:`plan_references`.
    """
    ts, rs = cfg.mpc.ts_s, cfg.reference
    filters = {'lowpass': rs.lowpass, 'drift_highpass_hz': rs.drift_highpass_hz}
    check_references(refs, ts, max_gap_s=max_gap_s, **filters)
    pre = [preprocess(r, ts, **filters) for r in refs]
    ref, lags = average(pre, align=align)
    if len(refs) > 1:
        check_length(ref, ts, what=f'the common stretch of the {len(refs)} aligned references '
                                    f'({", ".join(ref.sources)})', **filters)
    if max_duration_s is not None:
        ref = ref.head(int(max_duration_s / ts) + 1)
        check_length(ref, ts, what=f'the first {max_duration_s:g} s (--duration) of '
                                    f'{", ".join(ref.sources)}', **filters)
    return ref, lags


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
    d = urban_drive(duration_s, seed=seed)
    ref = Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps,
                    sources=(f'urban-seed{seed}-{duration_s:g}s',))
    return plan_references([ref], cfg, **kwargs)


def write_outputs(out: PlanOutput, plan_path: str | Path, csv_path: str | Path | None = None,
                  report_path: str | Path | None = None,
                  figure_path: str | Path | None = None) -> list[Path]:
    """Write the plan MCAP and, where given, the CSV, the JSON report and the PNG figure.

    Each file is written through a temporary file in its folder and renamed over the target
    (:func:`road2track_core.io.files.atomic_path`): a failure leaves no half file. Call
    :func:`check_plan_outputs` before planning to refuse outputs that would overwrite an input.

    :raises PlanFailedError: the solver failed at every MPC step (no plan is written).
    """
    check_solved(out)
    yaml_text = out.config.to_yaml()
    summary = {k: out.report['solver'][k] for k in
               ('method', 'mpc_steps', 'failed_steps', 'retried_steps', 'fallback_steps',
                'step_ms_median', 'step_ms_p95')}
    with atomic_path(plan_path) as tmp:
        save_plan(out.result.plan, tmp, yaml_text, out.references, summary)
    written = [Path(plan_path)]
    if csv_path:
        with atomic_path(csv_path) as tmp:
            save_plan_csv(out.result.plan, tmp, yaml_text, out.references, summary)
        written.append(Path(csv_path))
    if report_path:
        written.append(write_report(out, report_path))
    if figure_path:
        with atomic_path(figure_path) as tmp:
            plot(out.result, out.config, tmp)
        written.append(Path(figure_path))
    return written


class PlanFailedError(Error, RuntimeError):
    """The solver failed at every MPC step: there is no plan to write."""


def check_solved(out: PlanOutput) -> None:
    """Raise :class:`PlanFailedError` if the solver failed at every MPC step."""
    s = out.report.get('solver', {})
    steps, failed = int(s.get('mpc_steps', 0)), int(s.get('failed_steps', 0))
    if steps > 0 and failed >= steps:
        raise PlanFailedError(f'the solver ({s.get("method", "?")}) failed at all {steps} MPC '
                              'steps; no plan is written (check the config\'s solver and '
                              'bounds)')


def _json_safe(value: Any) -> Any:
    """Return ``value`` with non-finite floats as None (so the JSON is valid: null)."""
    import math

    import numpy as np

    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report(out: PlanOutput, path: str | Path) -> Path:
    """Write the fidelity report as JSON (non-finite numbers as null) through a temporary file."""
    text = json.dumps(_json_safe(out.report), indent=2, allow_nan=False, default=str)
    return atomic_write_text(path, text + '\n')


def check_plan_outputs(references: list[str | Path], plan_path: str | Path,
                       csv_path: str | Path | None = None,
                       report_path: str | Path | None = None,
                       figure_path: str | Path | None = None,
                       config_path: str | Path | None = None) -> None:
    """Refuse, before planning, outputs that are an input or cannot be written.

    :raises road2track_core.io.files.FileCheckError: see
        :func:`road2track_core.io.files.check_outputs`.
    """
    inputs = [*references, *([config_path] if config_path else [])]
    check_outputs([('-o', plan_path), ('--csv', csv_path), ('--report', report_path),
                   ('--figure', figure_path)], inputs=inputs)
