"""The planner's fidelity report: how well the plan reproduces the reference's exposure.

For the reference (preprocessed, on the plan grid) and the generated plan: MSDV_x, MSDV_y and
MSDV_total (ISO 2631-1 Wf weighting, k = 1, from ``ax`` and ``ay`` only, as the paper does) with
the % difference ``|generated - reference| / reference * 100`` as in the paper's MSDV table
(``generated_lowpass`` / ``difference_lowpass_pct``: the plan through the same zero-phase
low-pass as the reference, the generated value ``road2track report`` shows);
the rms tracking error of ``ax`` and ``ay``; the speed range and mean; the smallest distance to
a track edge; solver time per step (median, p95) and failures.  :func:`plot` draws the path on
the track and reference vs generated ``ax`` and ``ay`` over time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.planner import PHASE_MPC, PlanResult


def _pct(gen: float, ref: float) -> float | None:
    if ref == 0:
        return None
    return abs(gen - ref) / abs(ref) * 100.0


def fidelity_report(result: PlanResult, cfg: PlannerConfig,
                    references: list[str] | None = None) -> dict[str, Any]:
    """Return the report as a JSON-able dict (keys documented in the module docstring)."""
    from motion_sickness.filters import paper_lowpass
    from motion_sickness.msdv import compute_msdv

    plan = result.plan
    t = plan.t_s
    ref_m = compute_msdv(t, {'x': result.ax_ref, 'y': result.ay_ref})
    gen_m = compute_msdv(t, {'x': plan.ax_mps2, 'y': plan.ay_mps2})
    # The reference went through the paper's low-pass; the same filter on the plan gives the
    # number `road2track report` and the demo table show for the generated case.
    fs = 1.0 / plan.ts_s
    lp_m = compute_msdv(t, {'x': paper_lowpass(plan.ax_mps2, fs=fs),
                            'y': paper_lowpass(plan.ay_mps2, fs=fs)})
    msdv = {}
    for key, r, g, g_lp in (
            ('x', ref_m.axes['x'].msdv, gen_m.axes['x'].msdv, lp_m.axes['x'].msdv),
            ('y', ref_m.axes['y'].msdv, gen_m.axes['y'].msdv, lp_m.axes['y'].msdv),
            ('total', ref_m.msdv_total, gen_m.msdv_total, lp_m.msdv_total)):
        msdv[key] = {'reference': r, 'generated': g, 'difference_pct': _pct(g, r),
                     'ratio': g / r if r else None, 'generated_lowpass': g_lp,
                     'difference_lowpass_pct': _pct(g_lp, r)}
    tr = cfg.track
    edge = np.minimum.reduce([plan.x_m, tr.length_x_m - plan.x_m, plan.y_m,
                              tr.width_y_m - plan.y_m])
    driving = result.phase == PHASE_MPC
    v = plan.v_mps
    stats = result.stats.summary()
    return {
        'plan_id': plan.plan_id,
        'sha256': plan.sha256,
        'references': list(references or []),
        'duration_s': plan.duration_s,
        'n_points': len(plan),
        'ts_s': plan.ts_s,
        'msdv_mps1_5': msdv,
        'tracking_rms': {
            'ax_mps2': float(np.sqrt(np.mean((plan.ax_mps2 - result.ax_ref) ** 2))),
            'ay_mps2': float(np.sqrt(np.mean((plan.ay_mps2 - result.ay_ref) ** 2))),
        },
        'speed_mps': {'min': float(v.min()), 'max': float(v.max()), 'mean': float(v.mean()),
                      'min_while_driving': float(v[driving].min()) if driving.any() else None},
        'track': {'length_x_m': tr.length_x_m, 'width_y_m': tr.width_y_m,
                  'margin_m': tr.margin_m, 'min_edge_distance_m': float(edge.min())},
        'stops': {'found': result.stats.stops_found, 'inserted': result.stats.stops_inserted,
                  'events': [{'t_start_s': e.t_start_s, 't_end_s': e.t_end_s,
                              'decel_mps2': e.decel_mps2, 'accel_mps2': e.accel_mps2}
                             for e in result.stops]},
        'solver': {
            'method': stats['solver'], 'mpc_steps': stats['mpc_steps'],
            'step_ms_median': stats['step_ms_median'], 'step_ms_p95': stats['step_ms_p95'],
            'step_ms_max': stats['step_ms_max'],
            'linearise_ms_median': stats['linearise_ms_median'],
            'qp_ms_median': stats['qp_ms_median'],
            'failed_steps': stats['failed_steps'], 'retried_steps': stats['retried_steps'],
            'fallback_steps': stats['fallback_steps'], 'events': stats['events'],
            'build_time_s': stats['build_time_s'], 'wall_time_s': stats['wall_time_s'],
            's_per_simulated_minute': (stats['wall_time_s'] / (plan.duration_s / 60)
                                       if plan.duration_s > 0 else None),
        },
        'violations': list(result.stats.violations),
    }


def format_report(rep: dict[str, Any]) -> str:
    """Return the report as a few lines of text (the paper's MSDV table first)."""
    def f(v: float | None, nd: int = 2) -> str:
        return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else f'{v:.{nd}f}'

    m = rep['msdv_mps1_5']
    s = rep['solver']
    lines = [
        f"plan {rep['plan_id']}  ({rep['duration_s']:.1f} s, {rep['n_points']} points, "
        f"sha256 {rep['sha256'][:16]}...)",
        '                 reference  generated  diff %   low-passed  diff %',
    ]
    for key, label in (('x', 'MSDV_x'), ('y', 'MSDV_y'), ('total', 'MSDV_total')):
        lines.append(f"{label + ' [m/s^1.5]':<17}{f(m[key]['reference']):>9}  "
                     f"{f(m[key]['generated']):>9}  {f(m[key]['difference_pct'], 1):>6}"
                     f"   {f(m[key].get('generated_lowpass')):>10}  "
                     f"{f(m[key].get('difference_lowpass_pct'), 1):>6}")
    lines.append("(low-passed: the plan's ax, ay through the paper's zero-phase low-pass, as the "
                 'reference was)')
    sp = rep['speed_mps']
    lines += [
        f"rms tracking error: ax {f(rep['tracking_rms']['ax_mps2'], 3)} m/s^2, "
        f"ay {f(rep['tracking_rms']['ay_mps2'], 3)} m/s^2",
        f"speed: {f(sp['min'])} .. {f(sp['max'])} m/s, mean {f(sp['mean'])} m/s "
        f"(min while driving {f(sp['min_while_driving'])})",
        f"min distance to a track edge: {f(rep['track']['min_edge_distance_m'])} m "
        f"(margin {rep['track']['margin_m']:g} m)",
        f"stops: {rep['stops']['inserted']} inserted of {rep['stops']['found']} found",
        f"solver {s['method']}: {s['mpc_steps']} steps, median {f(s['step_ms_median'])} ms, "
        f"p95 {f(s['step_ms_p95'])} ms, failed {s['failed_steps']}, retried "
        f"{s['retried_steps']}, fallback {s['fallback_steps']}; "
        f"{f(s['s_per_simulated_minute'])} s per simulated minute",
    ]
    if rep['violations']:
        lines.append('VIOLATIONS: ' + '; '.join(rep['violations']))
    return '\n'.join(lines)


def plot(result: PlanResult, cfg: PlannerConfig, path: str | Path) -> Path:
    """Write a PNG: path on the track; reference vs generated ax, ay over time and spectra."""
    import matplotlib

    from motion_sickness.spectra import amplitude_spectrum

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    plan = result.plan
    tr = cfg.track
    fig = plt.figure(figsize=(17, 7), layout='constrained')
    gs = fig.add_gridspec(2, 3, width_ratios=[1.3, 1, 0.7])
    ax0 = fig.add_subplot(gs[:, 0])
    ax0.add_patch(plt.Rectangle((0, 0), tr.length_x_m, tr.width_y_m, fill=False, lw=2,
                                color='k', label='track edge'))
    m = tr.margin_m
    if m > 0:
        ax0.add_patch(plt.Rectangle((m, m), tr.length_x_m - 2 * m, tr.width_y_m - 2 * m,
                                    fill=False, ls='--', color='grey', label=f'margin {m:g} m'))
    sc = ax0.scatter(plan.x_m, plan.y_m, c=plan.v_mps, s=2, cmap='viridis')
    stops = plan.stop
    if stops.any():
        ax0.plot(plan.x_m[stops], plan.y_m[stops], 'rs', ms=5, label='standstill')
    ax0.plot(plan.x_m[0], plan.y_m[0], 'k>', ms=9, label='start')
    fig.colorbar(sc, ax=ax0, label='speed [m/s]', shrink=0.6)
    ax0.set_aspect('equal')
    ax0.set_xlim(-5, tr.length_x_m + 5)
    ax0.set_ylim(-5, tr.width_y_m + 5)
    ax0.set_xlabel('X [m]')
    ax0.set_ylabel('Y [m]')
    ax0.set_title(f'plan {plan.plan_id} on the {tr.length_x_m:g} m x {tr.width_y_m:g} m track')
    ax0.legend(loc='lower right', fontsize=8)
    for row, (name, ref, gen) in enumerate((('a_x', result.ax_ref, plan.ax_mps2),
                                            ('a_y', result.ay_ref, plan.ay_mps2))):
        a = fig.add_subplot(gs[row, 1])
        a.plot(plan.t_s, ref, lw=1, label='reference')
        a.plot(plan.t_s, gen, lw=1, label='generated')
        a.set_ylabel(f'${name}$ [m/s$^2$]')
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
        if row == 1:
            a.set_xlabel('t [s]')
        sp = fig.add_subplot(gs[row, 2])
        fs = 1.0 / plan.ts_s
        for sig, label in ((ref, 'reference'), (gen, 'generated')):
            f, amp = amplitude_spectrum(np.asarray(sig), fs)
            keep = (f > 0) & (f <= 1.0)
            sp.plot(f[keep], amp[keep], lw=1, label=label)
        sp.set_xscale('log')
        sp.set_ylabel(f'$|A_{{{name[-1]}}}|$ [m/s$^2$]')
        sp.grid(alpha=0.3, which='both')
        if row == 0:
            sp.set_title('amplitude spectrum (0-1 Hz)')
        else:
            sp.set_xlabel('f [Hz]')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
