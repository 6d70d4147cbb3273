"""The planner's fidelity report: how well the plan reproduces the road's exposure.

MSDV_x, MSDV_y and MSDV_total (ISO 2631-1 Wf weighting, k = 1, from ``ax`` and ``ay`` only, as
the paper does), per axis:

``road``
    the on-road reference resampled to the plan grid but *unfiltered*: ISO 2631-1's dose of
    the drive, the target (falls back to ``reference`` when the raw signal is not known);
``reference``
    what the MPC tracked: the reference after the paper's low-pass and the drift removal of
    :class:`~mpc_planner_node.config.ReferenceSettings`; ``reference_kept_pct`` is its share of
    ``road`` (what the filters kept);
``generated``
    the plan; ``difference_pct`` is the signed ``(generated - road) / road * 100`` (the paper's
    MSDV table shows its magnitude), ``ratio`` generated / road;
``generated_lowpass``
    the plan through the same low-pass as the reference (the value ``road2track report`` shows
    when it filters), ``generated_lowpass_kept_pct`` its share of ``generated`` and
    ``difference_lowpass_pct`` its signed difference from ``reference``.

Also: the rms tracking error of ``ax`` and ``ay`` against the tracked reference, in all and per
phase (:func:`tracking_by_phase`: MPC driving free, at the speed floor, near an edge; braking,
standing, pulling away), the speed range and mean, the smallest distance to a track edge, the
solver's time per step (median, p95, max), failures, retries and bounded recoveries with their
time.  :func:`plot` draws the path on the track and reference vs generated ``ax`` and ``ay``.

``fidelity`` (:func:`plan_fidelity`): the plan against the road beyond the total dose, from the
one implementation, :func:`motion_sickness.fidelity.compare`: per axis (``x``, ``y``, ``yaw``)
the dose per octave band (0.0625-1 Hz) with its share of the road's and the plan/road ratio,
the running MSDV against the road's and its worst deviation from the third minute on, the
correlation of the weighted signals at the best lag (within 5 s); and ``targets``, the
open-loop targets (:data:`motion_sickness.fidelity.OPEN_LOOP_TARGETS`) as met or not.  The yaw
dose is the paper's MSDV of the yaw acceleration (Wf on the derivative of the yaw rate); the
road's yaw rate is the recorded one, or, for a reference without it, estimated as
``a_y v / (v^2 + (2 m/s)^2)`` (``yaw_source``).  :func:`plot` adds the band doses and the running
MSDV.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from motion_sickness import amplitude_spectrum, check_targets, compare, compute_msdv, paper_lowpass
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.planner import (
    PHASE_BRAKE,
    PHASE_MPC,
    PHASE_PULL_AWAY,
    PHASE_STOP,
    PlanResult,
)

#: A driving point this close to a track edge counts as "near an edge" [m].
NEAR_EDGE_M = 5.0
#: A driving point this close above the speed floor counts as "at the speed floor" [m/s].
AT_FLOOR_MPS = 0.25


def _pct(gen: float, ref: float) -> float | None:
    if not ref:
        return None
    return (gen - ref) / abs(ref) * 100.0


def _share(part: float, whole: float) -> float | None:
    return part / whole * 100.0 if whole else None


def tracking_by_phase(result: PlanResult, cfg: PlannerConfig) -> dict[str, dict[str, Any]]:
    """Return, per phase, its share of the time and the rms ``ax`` / ``ay`` tracking error.

    Phases: ``mpc_free`` (the MPC drives, away from the floor and the edges), ``speed_floor``
    (the MPC drives within :data:`AT_FLOOR_MPS` of ``bounds.vx_min_mps``), ``near_edge``
    (the MPC drives within :data:`NEAR_EDGE_M` of an edge, not at the floor), ``brake``,
    ``stand`` and ``pull_away`` (inserted standstills).  ``ax_err_share_pct`` /
    ``ay_err_share_pct``: the phase's share of the total squared error.
    """
    plan = result.plan
    tr = cfg.track
    edge = tr.shape.edge_distance(plan.x_m, plan.y_m)  # no-go zones included
    mpc = result.phase == PHASE_MPC
    floor = mpc & (plan.v_mps < cfg.bounds.vx_min_mps + AT_FLOOR_MPS)
    near = mpc & ~floor & (edge < NEAR_EDGE_M)
    masks = {'mpc_free': mpc & ~floor & ~near, 'speed_floor': floor, 'near_edge': near,
             'brake': result.phase == PHASE_BRAKE, 'stand': result.phase == PHASE_STOP,
             'pull_away': result.phase == PHASE_PULL_AWAY}
    ex2 = (plan.ax_mps2 - result.ax_ref) ** 2
    ey2 = (plan.ay_mps2 - result.ay_ref) ** 2
    out = {}
    for name, m in masks.items():
        n = int(m.sum())
        out[name] = {
            'time_pct': 100.0 * n / len(m) if len(m) else 0.0,
            'ax_rms_mps2': float(np.sqrt(ex2[m].mean())) if n else None,
            'ay_rms_mps2': float(np.sqrt(ey2[m].mean())) if n else None,
            'ax_err_share_pct': _share(float(ex2[m].sum()), float(ex2.sum())),
            'ay_err_share_pct': _share(float(ey2[m].sum()), float(ey2.sum())),
        }
    return out


def msdv_table(result: PlanResult, cfg: PlannerConfig) -> dict[str, dict[str, Any]]:
    """Return the MSDV rows ``x``, ``y``, ``total`` (keys in the module docstring)."""
    plan = result.plan
    t = plan.t_s
    raw_x = result.ax_ref if result.ax_raw is None else result.ax_raw
    raw_y = result.ay_ref if result.ay_raw is None else result.ay_raw
    road = compute_msdv(t, {'x': raw_x, 'y': raw_y})
    ref = compute_msdv(t, {'x': result.ax_ref, 'y': result.ay_ref})
    gen = compute_msdv(t, {'x': plan.ax_mps2, 'y': plan.ay_mps2})
    design = cfg.reference.lowpass
    fs = 1.0 / plan.ts_s
    if design == 'none':
        lp = gen
    else:
        lp = compute_msdv(t, {'x': paper_lowpass(plan.ax_mps2, fs=fs, design=design),
                              'y': paper_lowpass(plan.ay_mps2, fs=fs, design=design)})

    def row(m: Any, key: str) -> float:
        return m.msdv_total if key == 'total' else m.axes[key].msdv

    out = {}
    for key in ('x', 'y', 'total'):
        r0, r, g, g_lp = row(road, key), row(ref, key), row(gen, key), row(lp, key)
        out[key] = {'road': r0, 'reference': r, 'reference_kept_pct': _share(r, r0),
                    'generated': g, 'difference_pct': _pct(g, r0),
                    'ratio': g / r0 if r0 else None, 'generated_lowpass': g_lp,
                    'generated_lowpass_kept_pct': _share(g_lp, g),
                    'difference_lowpass_pct': _pct(g_lp, r)}
    return out


#: Speed below which the yaw rate estimated from ``a_y / v`` is damped [m/s].
YAW_ESTIMATE_V0_MPS = 2.0


def road_yaw_rate(result: PlanResult) -> tuple[np.ndarray | None, str]:
    """Return the road's yaw rate on the plan grid [rad/s] and where it comes from.

    ``'recorded'``: the reference's own; ``'estimated from a_y / v'``: ``a_y v / (v^2 + v0^2)``
    from the unfiltered ``a_y`` and the speed (``v0`` = :data:`YAW_ESTIMATE_V0_MPS` keeps the
    standstills finite); ``'none'``: neither is known.
    """
    n = len(result.plan)
    if result.yaw_rate_road is not None and len(result.yaw_rate_road) >= n:
        return np.asarray(result.yaw_rate_road[:n], dtype=float), 'recorded'
    ay = result.ay_ref if result.ay_raw is None else result.ay_raw
    if result.v_road is None or len(result.v_road) < n:
        return None, 'none'
    v = np.asarray(result.v_road[:n], dtype=float)
    return ay[:n] * v / (v * v + YAW_ESTIMATE_V0_MPS ** 2), 'estimated from a_y / v'


def plan_fidelity(result: PlanResult, settings: Any = None) -> Any:
    """Return the plan against the road (:class:`motion_sickness.fidelity.Fidelity`).

    The road is the unfiltered reference on the plan grid (``x``, ``y``) and its yaw rate
    (:func:`road_yaw_rate`); the plan's yaw rate is its model state.
    """
    plan = result.plan
    n = len(plan)
    road = {'x': (result.ax_ref if result.ax_raw is None else result.ax_raw)[:n],
            'y': (result.ay_ref if result.ay_raw is None else result.ay_raw)[:n]}
    ride = {'x': plan.ax_mps2, 'y': plan.ay_mps2}
    yaw, _ = road_yaw_rate(result)
    if yaw is not None and 'yaw_rate' in plan.extras:
        road['yaw'], ride['yaw'] = yaw, plan.extras['yaw_rate']
    return compare(plan.t_s, road, plan.t_s, ride, settings)


def fidelity_section(result: PlanResult) -> dict[str, Any]:
    """Return the report's ``fidelity`` section (module docstring), targets included."""
    fid = plan_fidelity(result)
    out = fid.to_dict()
    out['yaw_source'] = road_yaw_rate(result)[1]
    checks = check_targets(fid)
    out['targets'] = [{'name': c.name, 'value': c.value, 'limit': c.limit, 'met': c.met,
                       'text': c.text} for c in checks]
    out['targets_met'] = all(c.met for c in checks)
    return out


def _dose_gain(result: PlanResult, cfg: PlannerConfig) -> dict[str, Any]:
    out: dict[str, Any] = {'enabled': cfg.reference.dose_match}
    for axis in ('x', 'y'):
        g = result.plan.extras.get(f'gain_{axis}')
        if g is not None and len(g):
            out[axis] = {'final': float(g[-1]), 'min': float(g.min()), 'max': float(g.max()),
                         'mean': float(g.mean())}
    return out


def _stops(result: PlanResult) -> dict[str, Any]:
    return {'found': result.stats.stops_found, 'inserted': result.stats.stops_inserted,
            'events': [{'t_start_s': e.t_start_s, 't_end_s': e.t_end_s,
                        'decel_mps2': e.decel_mps2, 'accel_mps2': e.accel_mps2}
                       for e in result.stops]}


def fidelity_report(result: PlanResult, cfg: PlannerConfig,
                    references: list[str] | None = None) -> dict[str, Any]:
    """Return the report as a JSON-able dict (keys documented in the module docstring)."""
    plan = result.plan
    tr = cfg.track
    edge = tr.shape.edge_distance(plan.x_m, plan.y_m)  # no-go zones included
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
        'reference_filter': {'lowpass': cfg.reference.lowpass,
                             'drift_highpass_hz': cfg.reference.drift_highpass_hz},
        'dose_gain': _dose_gain(result, cfg),
        'msdv_mps1_5': msdv_table(result, cfg),
        'fidelity': fidelity_section(result),
        'tracking_rms': {
            'ax_mps2': float(np.sqrt(np.mean((plan.ax_mps2 - result.ax_ref) ** 2))),
            'ay_mps2': float(np.sqrt(np.mean((plan.ay_mps2 - result.ay_ref) ** 2))),
        },
        'tracking_by_phase': tracking_by_phase(result, cfg),
        'speed_mps': {'min': float(v.min()), 'max': float(v.max()), 'mean': float(v.mean()),
                      'min_while_driving': float(v[driving].min()) if driving.any() else None},
        'track': {'length_x_m': tr.length_x_m, 'width_y_m': tr.width_y_m,
                  'margin_m': tr.margin_m, 'min_edge_distance_m': float(edge.min()),
                  'area': tr.shape.describe(), 'area_sha256': tr.shape.sha256},
        'stops': _stops(result),
        'solver': {
            'method': stats['solver'], 'mpc_steps': stats['mpc_steps'],
            'step_ms_median': stats['step_ms_median'], 'step_ms_p95': stats['step_ms_p95'],
            'step_ms_max': stats['step_ms_max'],
            'linearise_ms_median': stats['linearise_ms_median'],
            'qp_ms_median': stats['qp_ms_median'],
            'failed_steps': stats['failed_steps'], 'retried_steps': stats['retried_steps'],
            'recovered_steps': stats['recovered_steps'],
            'recovery_ms_max': stats['recovery_ms_max'],
            'fallback_steps': stats['fallback_steps'], 'events': stats['events'],
            'build_time_s': stats['build_time_s'], 'wall_time_s': stats['wall_time_s'],
            's_per_simulated_minute': (stats['wall_time_s'] / (plan.duration_s / 60)
                                       if plan.duration_s > 0 else None),
        },
        'violations': list(result.stats.violations),
    }


def _num(v: float | None, nd: int = 2) -> str:
    """``v`` with ``nd`` decimals, '-' for None or NaN."""
    return '-' if v is None or (isinstance(v, float) and math.isnan(v)) else f'{v:.{nd}f}'


def format_report(rep: dict[str, Any]) -> str:
    """Return the report as a few lines of text (the paper's MSDV table first)."""
    lines = [
        f"plan {rep['plan_id']}  ({rep['duration_s']:.1f} s, {rep['n_points']} points, "
        f"sha256 {rep['sha256'][:16]}...)",
        *_msdv_lines(rep),
        *fidelity_lines(rep.get('fidelity')),
        *_plan_lines(rep),
        _solver_line(rep['solver']),
    ]
    if rep['violations']:
        lines.append('VIOLATIONS: ' + '; '.join(rep['violations']))
    return '\n'.join(lines)


def _msdv_lines(rep: dict[str, Any]) -> list[str]:
    """The MSDV table (road, reference, generated, low-passed) and the dose-matching gains."""
    f = _num
    m = rep['msdv_mps1_5']
    flt = rep.get('reference_filter', {})
    lines = ['                     road  reference  kept %  generated  diff %   low-passed'
             '  kept %']
    for key, label in (('x', 'MSDV_x'), ('y', 'MSDV_y'), ('total', 'MSDV_total')):
        r = m[key]
        lines.append(f"{label + ' [m/s^1.5]':<17}{f(r.get('road')):>8}  {f(r['reference']):>9}  "
                     f"{f(r.get('reference_kept_pct'), 1):>6}  {f(r['generated']):>9}  "
                     f"{f(r['difference_pct'], 1):>6}   {f(r.get('generated_lowpass')):>10}  "
                     f"{f(r.get('generated_lowpass_kept_pct'), 1):>6}")
    lines.append(f"(road: ISO 2631-1 on the unfiltered reference; reference: after the "
                 f"{flt.get('lowpass', '?')} low-pass and the {flt.get('drift_highpass_hz', 0):g}"
                 " Hz drift removal, what the MPC tracks; diff %: generated vs road; low-passed: "
                 'the plan through the same low-pass)')
    dg = rep.get('dose_gain', {})
    if dg.get('enabled') and 'x' in dg:
        lines.append('dose matching: reference gain x ' + ', y '.join(
            f"{dg[a]['mean']:.2f} mean ({dg[a]['min']:.2f}-{dg[a]['max']:.2f})"
            for a in ('x', 'y')))
    return lines


def fidelity_lines(fid: dict[str, Any] | None, what: str = 'plan') -> list[str]:
    """The fidelity table (bands, correlation, running MSDV) and the targets, as text."""
    if not fid:
        return []
    f = _num
    centres = fid['settings']['band_centres_hz']
    lines = [f'fidelity, {what} vs road (Wf): MSDV diff %, correlation at the best lag '
             f"(within {fid['settings']['max_lag_s']:g} s), worst running-MSDV diff from "
             f"{fid['settings']['running_from_s']:g} s; per octave band "
             f"({', '.join(f'{c:g}' for c in centres)} Hz): road share % / diff %"]
    for axis, r in fid['axes'].items():
        bands = '  '.join(f"{f(100 * b['road_share'], 0)}/{f(b['difference_pct'], 0)}"
                          for b in r['bands'][:len(centres)])
        at = r['running_worst_at_s']
        lines.append(f"  {axis:<4}{_signed(r['difference_pct']):>7} %  r {f(r['correlation'])} "
                     f"at {_signed(r['lag_s'])} s  running {_signed(r['running_worst_pct'])} % "
                     f"(t = {f(at, 0)} s)  bands {bands}")
    if 'yaw' in fid['axes']:
        lines.append(f"  (yaw: MSDV of the yaw acceleration, rad/s^1.5; road's yaw rate "
                     f"{fid.get('yaw_source', '?')})")
    if 'targets' in fid:
        bad = [t['text'] for t in fid['targets'] if not t['met']]
        n = len(fid['targets'])
        lines.append(f'open-loop targets: {n - len(bad)} of {n} met'
                     + ('' if not bad else '; NOT MET: ' + '; '.join(bad)))
    return lines


def _signed(v: float | None) -> str:
    """``v`` with a sign and one decimal, '-' for None."""
    return '-' if v is None else f'{v:+.1f}'


def _plan_lines(rep: dict[str, Any]) -> list[str]:
    """Tracking error, speed, track distance, stops and the tracking error by phase."""
    f = _num
    sp = rep['speed_mps']
    return [
        f"rms tracking error: ax {f(rep['tracking_rms']['ax_mps2'], 3)} m/s^2, "
        f"ay {f(rep['tracking_rms']['ay_mps2'], 3)} m/s^2",
        f"speed: {f(sp['min'])} .. {f(sp['max'])} m/s, mean {f(sp['mean'])} m/s "
        f"(min while driving {f(sp['min_while_driving'])})",
        f"min distance to a track edge: {f(rep['track']['min_edge_distance_m'])} m "
        f"(margin {rep['track']['margin_m']:g} m)",
        f"stops: {rep['stops']['inserted']} inserted of {rep['stops']['found']} found",
        'tracking error by phase (time %, rms ax / ay m/s^2, share of squared error %): ' + ', '
        .join(f"{k} {f(p['time_pct'], 0)}% {f(p['ax_rms_mps2'])}/{f(p['ay_rms_mps2'])} "
              f"({f(p['ax_err_share_pct'], 0)}/{f(p['ay_err_share_pct'], 0)})"
              for k, p in rep.get('tracking_by_phase', {}).items() if p['time_pct'] > 0),
    ]


def _solver_line(s: dict[str, Any]) -> str:
    """The solver's statistics: step times, failures, recoveries, speed."""
    f = _num
    return (f"solver {s['method']}: {s['mpc_steps']} steps, median {f(s['step_ms_median'])} ms, "
            f"p95 {f(s['step_ms_p95'])} ms, max {f(s['step_ms_max'])} ms, failed "
            f"{s['failed_steps']}, retried {s['retried_steps']}, recovered "
            f"{s.get('recovered_steps', 0)} (longest {f(s.get('recovery_ms_max'))} ms), "
            f"fallback {s['fallback_steps']}; "
            f"{f(s['s_per_simulated_minute'])} s per simulated minute")


def plot(result: PlanResult, cfg: PlannerConfig, path: str | Path) -> Path:
    """Write a PNG: path on the track; reference vs generated ax, ay over time and spectra."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    plan = result.plan
    fig = plt.figure(figsize=(17, 10.5), layout='constrained')
    gs = fig.add_gridspec(3, 3, width_ratios=[1.3, 1, 0.7])
    _plot_track(fig, fig.add_subplot(gs[:2, 0]), plan, cfg.track)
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
        _plot_spectra(fig.add_subplot(gs[row, 2]), name, ref, gen, 1.0 / plan.ts_s, row)
    fid = plan_fidelity(result)
    plot_bands(fig.add_subplot(gs[2, 0]), fid, ('x', 'y'), 'plan')
    plot_running(fig.add_subplot(gs[2, 1]), fid, 'plan')
    plot_bands(fig.add_subplot(gs[2, 2]), fid, ('yaw',), 'plan')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_area(ax: Any, area: Any, margin_m: float = 0.0) -> None:
    """Draw a test area on a matplotlib axis: its edge, no-go zones (hatched) and margin."""
    rings = area.outlines(margin_m)
    for i, r in enumerate(rings['edge']):
        ax.plot(r[:, 0], r[:, 1], 'k-', lw=2, label='track edge' if i == 0 else None)
    for i, r in enumerate(rings['nogo']):
        ax.fill(r[:, 0], r[:, 1], facecolor='none', edgecolor='firebrick', hatch='//', lw=1.5,
                label='no-go zone' if i == 0 else None)
    for i, r in enumerate(rings['margin']):
        ax.plot(r[:, 0], r[:, 1], ls='--', color='grey',
                label=f'margin {margin_m:g} m' if i == 0 else None)


def _plot_track(fig: Any, ax0: Any, plan: Any, tr: Any) -> None:
    """The plan's path on the track (coloured by speed), its edges, margin and standstills."""
    draw_area(ax0, tr.shape, tr.margin_m)
    sc = ax0.scatter(plan.x_m, plan.y_m, c=plan.v_mps, s=2, cmap='viridis')
    stops = plan.stop
    if stops.any():
        ax0.plot(plan.x_m[stops], plan.y_m[stops], 'rs', ms=5, label='standstill')
    ax0.plot(plan.x_m[0], plan.y_m[0], 'k>', ms=9, label='start')
    fig.colorbar(sc, ax=ax0, label='speed [m/s]', shrink=0.6)
    ax0.set_aspect('equal')
    x0, y0, x1, y1 = tr.shape.bounds
    ax0.set_xlim(x0 - 5, x1 + 5)
    ax0.set_ylim(y0 - 5, y1 + 5)
    ax0.set_xlabel('X [m]')
    ax0.set_ylabel('Y [m]')
    name = tr.shape.name or f'{x1 - x0:.0f} m x {y1 - y0:.0f} m area'
    ax0.set_title(f'plan {plan.plan_id} on the {name}')
    ax0.legend(loc='lower right', fontsize=8)


def _plot_spectra(sp: Any, name: str, ref: Any, gen: Any, fs: float, row: int) -> None:
    """Amplitude spectra (0-1 Hz) of the reference and the generated signal ``name``."""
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


def plot_bands(ax: Any, fid: Any, axes: tuple[str, ...], what: str = 'plan') -> None:
    """Bars of the dose per octave band, road vs ``what``, for ``axes`` of ``fid``."""
    axes = tuple(a for a in axes if a in fid.axes)
    if not axes:
        ax.set_axis_off()
        ax.set_title('no yaw rate in the road' if axes == () else '')
        return
    labels = [b.label for b in next(iter(fid.axes.values())).bands]
    x = np.arange(len(labels))
    width = 0.8 / (2 * len(axes))
    for j, a in enumerate(axes):
        r = fid.axes[a]
        for k, (name, vals) in enumerate((('road', [b.road for b in r.bands]),
                                          (what, [b.ride for b in r.bands]))):
            ax.bar(x + (2 * j + k - len(axes) + 0.5) * width, vals, width,
                   label=f'{a} {name}', alpha=0.6 if k == 0 else 1.0)
    ax.set_xticks(x, labels, fontsize=8)
    unit = fid.axes[axes[0]].unit
    ax.set_ylabel(f'MSDV in the band [{unit}]')
    ax.set_title(f'dose per octave band (Wf), {", ".join(axes)}')
    ax.grid(alpha=0.3, axis='y')
    ax.legend(fontsize=8)


def plot_running(ax: Any, fid: Any, what: str = 'plan') -> None:
    """The running MSDV(t) of ``x`` and ``y``, road (dashed) vs ``what``."""
    for a in ('x', 'y'):
        r = fid.axes.get(a)
        if r is None:
            continue
        line = ax.plot(r.running_t_s, r.running_ride, lw=1.2, label=f'{a} {what}')[0]
        ax.plot(r.running_t_s, r.running_road, '--', lw=1, color=line.get_color(),
                label=f'{a} road')
    ax.axvline(fid.settings.running_from_s, color='grey', lw=0.8, ls=':')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('MSDV(t) [m/s$^{1.5}$]')
    ax.set_title('running MSDV (Wf); the dotted line: where the target starts')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
