"""The report's figures (matplotlib, Agg backend), one function per figure of the paper.

Every function takes the :class:`~road2track_report.analysis.Analysis` and returns a
``matplotlib.figure.Figure`` or None when there is nothing to draw; the numbers behind each
figure are the DataFrame of the same name, written as CSV by :mod:`road2track_report.report`.
"""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use('Agg')
from matplotlib.figure import Figure  # noqa: E402 - after choosing the backend
import numpy as np  # noqa: E402

from road2track_core import REPORT_CONDITIONS, Condition  # noqa: E402
from road2track_report.analysis import ROTATIONAL, TABLE_AXES, Analysis  # noqa: E402
from road2track_report.fidelity import figure as _fidelity_figure  # noqa: E402

COLORS = {Condition.ON_ROAD: '#1f4e9c', Condition.TEST_TRACK: '#9acd32',
          Condition.GENERATED: '#d9541e'}
LABELS = {Condition.ON_ROAD: 'On-road', Condition.TEST_TRACK: 'Test-track',
          Condition.GENERATED: 'Generated'}
_AXIS_TITLE = {'x': r'$a_x$ [m/s$^2$]', 'y': r'$a_y$ [m/s$^2$]', 'z': r'$a_z$ [m/s$^2$]',
               'yaw': r'$\dot r$ [rad/s$^2$]', 'roll': r'$\ddot\phi$ [rad/s$^2$]',
               'pitch': r'$\ddot\theta$ [rad/s$^2$]'}


def png_bytes(fig: Figure, dpi: int = 110) -> bytes:
    """Render ``fig`` to PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format='png', dpi=dpi, bbox_inches='tight')
    return buf.getvalue()


def _new(width: float, height: float, rows: int = 1, cols: int = 1, **kw):
    fig = Figure(figsize=(width, height), layout='constrained')
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def msdv_bars(a: Analysis) -> Figure | None:
    """MSDV per axis, mean and SD over complete runs per condition, with the generated case."""
    t = a.table_mean
    axes_present = [ax for ax in TABLE_AXES if ax in set(t.axis) and
                    any(np.isfinite(float(t[t.axis == ax][c].iloc[0]))
                        for c in REPORT_CONDITIONS)]
    if not axes_present:
        return None
    fig, ax = _new(7.5, 3.2, 1, 2, gridspec_kw={'width_ratios': [2, 4]})
    groups = [('translational', [x for x in axes_present if x not in ROTATIONAL], ax[0, 0]),
              ('rotational', [x for x in axes_present if x in ROTATIONAL], ax[0, 1])]
    for title, names, axis in groups:
        width = 0.26
        for i, cond in enumerate(REPORT_CONDITIONS):
            vals = [float(t[t.axis == n][cond].iloc[0]) for n in names]
            sds = [float(t[t.axis == n][f'{cond}_sd'].iloc[0]) for n in names]
            xs = np.arange(len(names)) + (i - 1) * width
            axis.bar(xs, vals, width, yerr=[0 if not math.isfinite(s) else s for s in sds],
                     color=COLORS[cond], label=LABELS[cond], capsize=2)
        axis.set_xticks(np.arange(len(names)), [f'MSDV$_{{{n}}}$' for n in names])
        axis.set_title(title, fontsize=9)
        axis.set_ylabel('m/s$^{1.5}$' if title == 'translational' else 'rad/s$^{1.5}$')
        axis.grid(axis='y', alpha=0.3)
    ax[0, 0].legend(fontsize=7)
    fig.suptitle('MSDV per axis (mean and SD over complete runs)', fontsize=10)
    return fig


def event_window(a: Analysis) -> Figure | None:
    """ax, ay and yaw rate over the event window, synchronised on a standstill."""
    e = a.event
    if e.empty:
        return None
    fig, ax = _new(7.5, 6.0, 3, 1, sharex=True)
    for row, (sig_name, ylabel) in enumerate((('ax_mps2', r'$a_x$ [m/s$^2$]'),
                                              ('ay_mps2', r'$a_y$ [m/s$^2$]'),
                                              ('yaw_rate_radps', r'$r$ [rad/s]'))):
        axis = ax[row, 0]
        for cond in (Condition.ON_ROAD, Condition.GENERATED, Condition.TEST_TRACK):
            col = f'{cond}_{sig_name}'
            if col in e:
                axis.plot(e.t_s, e[col], color=COLORS[cond], label=LABELS[cond],
                          lw=1.6 if cond == Condition.ON_ROAD else 1.2,
                          ls='--' if cond == 'generated' else '-')
        axis.set_ylabel(ylabel)
        axis.grid(alpha=0.3)
        axis.axvline(0.0, color='0.5', lw=0.8, ls=':')
    ax[0, 0].legend(fontsize=7, ncol=3, loc='upper right')
    ax[2, 0].set_xlabel('time from the synchronising departure [s]')
    fig.suptitle(f'Event window, synchronised on standstills (participant {a.example})',
                 fontsize=10)
    return fig


def spectra(a: Analysis, weighted: bool) -> Figure | None:
    """Single-sided amplitude spectra per axis, unweighted or MS-weighted."""
    s = a.spectra
    if s.empty:
        return None
    have = set(np.unique(s.axis.to_numpy(dtype=str)))  # vectorised: 100,000 rows and more
    present = [ax for ax in TABLE_AXES if ax in have]
    cols = 3
    rows = int(math.ceil(len(present) / cols))
    fig, ax = _new(9.0, 2.6 * rows, rows, cols)
    col = 'amplitude_weighted' if weighted else 'amplitude'
    for i, name in enumerate(present):
        axis = ax[i // cols, i % cols]
        for cond in REPORT_CONDITIONS:
            sel = s[(s.axis == name) & (s.case == cond) & (s.f_hz > 0)]
            if len(sel):
                axis.plot(sel.f_hz, sel[col], color=COLORS[cond], label=LABELS[cond], lw=0.9)
        axis.set_xscale('log')
        axis.set_xlim(0.01, float(s.f_hz.max()))
        axis.set_title(('MS-weighted ' if weighted else 'Unweighted ') + _AXIS_TITLE[name],
                       fontsize=9)
        axis.set_xlabel('f [Hz]', fontsize=8)
        axis.set_ylabel('|A|', fontsize=8)
        axis.grid(alpha=0.3, which='both')
    for j in range(len(present), rows * cols):
        ax[j // cols, j % cols].set_visible(False)
    ax[0, 0].legend(fontsize=7)
    who = f' (participant {a.example})' if a.example else ''
    fig.suptitle(('MS-weighted' if weighted else 'Unweighted') +
                 ' single-sided amplitude spectra' + who, fontsize=10)
    return fig


def _time_axis(axis, ylabel: str) -> None:
    """Label a plot over the run time [min], with a grid and the legend."""
    axis.set_xlabel('time [min]')
    axis.set_ylabel(ylabel)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)


def msdv_over_time(a: Analysis) -> Figure | None:
    """Cumulative MSDV_total per condition: mean with a +-SD band; the generated case."""
    m = a.msdv_time
    if m.empty or len(m.columns) <= 1:
        return None
    fig, ax = _new(7.5, 3.6)
    axis = ax[0, 0]
    for cond in (Condition.ON_ROAD, Condition.TEST_TRACK, Condition.GENERATED):
        if f'{cond}_mean' not in m:
            continue
        n = m[f'{cond}_n'].max()
        axis.plot(m.t_s / 60.0, m[f'{cond}_mean'], color=COLORS[cond],
                  label=f'{LABELS[cond]} (n = {int(n)})' if cond != 'generated'
                  else LABELS[cond], ls='--' if cond == 'generated' else '-')
        if cond != 'generated':
            lo = m[f'{cond}_mean'] - m[f'{cond}_sd']
            hi = m[f'{cond}_mean'] + m[f'{cond}_sd']
            axis.fill_between(m.t_s / 60.0, lo, hi, color=COLORS[cond], alpha=0.25, lw=0)
    _time_axis(axis, 'MSDV$_{total}$ [m/s$^{1.5}$]')
    axes = ', '.join(a.settings.total_axes)
    fig.suptitle(f'MSDV over time (axes {axes}): mean and standard deviation', fontsize=10)
    return fig


def misc_over_time(a: Analysis) -> Figure | None:
    """Mean MISC per minute per condition with +-SD bands."""
    m = a.misc_mean
    if m.empty:
        return None
    fig, ax = _new(7.5, 3.4)
    axis = ax[0, 0]
    for cond in (Condition.ON_ROAD, Condition.TEST_TRACK):
        sel = m[m.condition == cond]
        if sel.empty:
            continue
        axis.plot(sel.minute, sel['mean'], marker='o', ms=3, color=COLORS[cond],
                  label=f'{LABELS[cond]} (n = {int(sel.n.max())})')
        axis.fill_between(sel.minute, sel['mean'] - sel.sd, sel['mean'] + sel.sd,
                          color=COLORS[cond], alpha=0.2, lw=0)
    axis.set_ylim(bottom=0)
    _time_axis(axis, 'MISC')
    fig.suptitle('MISC over time (mean and SD per minute)', fontsize=10)
    return fig


def misc_max_scatter(a: Analysis) -> Figure | None:
    """MISC_max on-road vs test-track, point size by duplicates, with the fit y = a x."""
    d = a.duplicates
    if d.empty:
        return None
    fig, ax = _new(4.8, 4.4)
    axis = ax[0, 0]
    top = max(6.0, float(d.on_road_misc_max.max()), float(d.test_track_misc_max.max())) + 0.5
    axis.scatter(d.on_road_misc_max, d.test_track_misc_max, s=40 + 60 * (d['count'] - 1),
                 color=COLORS[Condition.ON_ROAD], alpha=0.7, edgecolor='k', lw=0.5, zorder=3)
    for _, r in d.iterrows():
        if r['count'] > 1:
            axis.annotate(str(int(r['count'])), (r.on_road_misc_max, r.test_track_misc_max),
                          textcoords='offset points', xytext=(7, 5), fontsize=8)
    xs = np.array([0.0, top])
    axis.plot(xs, xs, color='0.6', lw=0.8, ls=':', label='y = x')
    if a.misc_fit:
        f = a.misc_fit
        axis.plot(xs, f['a'] * xs, color=COLORS['generated'],
                  label=f"y = {f['a']:.2f} x, adj. R$^2$ = {f['r2_adj']:.2f}")
    axis.set_xlim(-0.5, top)
    axis.set_ylim(-0.5, top)
    axis.set_aspect('equal')
    axis.set_xlabel('MISC$_{max}$ on-road')
    axis.set_ylabel('MISC$_{max}$ test-track')
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8, loc='upper left')
    fig.suptitle(f'Individual MISC$_{{max}}$ (n = {int(d["count"].sum())}; '
                 'numbers: participants per point)', fontsize=9)
    return fig


def ndrt_counts(a: Analysis) -> Figure | None:
    """NDRT count per run, per condition (box plot with the runs)."""
    r = a.ndrt_runs.dropna(subset=['ndrt_count'])
    if r.empty:
        return None
    fig, ax = _new(4.5, 3.2)
    axis = ax[0, 0]
    data, labels, colors = [], [], []
    for cond in (Condition.ON_ROAD, Condition.TEST_TRACK):
        vals = r[r.condition == cond].ndrt_count.to_numpy(dtype=float)
        if vals.size:
            data.append(vals)
            labels.append(f'{LABELS[cond]}\n(n = {vals.size})')
            colors.append(COLORS[cond])
    # the labels through set_xticks: boxplot's keyword is labels= before matplotlib 3.9
    # (Ubuntu 24.04: 3.6) and tick_labels= from 3.9 on (labels= removed in 3.11)
    box = axis.boxplot(data, patch_artist=True, widths=0.5)
    axis.set_xticks(range(1, len(labels) + 1), labels)
    for patch, c in zip(box['boxes'], colors, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    rng = np.random.default_rng(0)
    for i, vals in enumerate(data):
        axis.scatter(i + 1 + rng.uniform(-0.08, 0.08, vals.size), vals, s=12, color='k',
                     zorder=3)
    axis.set_ylabel('NDRT count')
    axis.grid(axis='y', alpha=0.3)
    fig.suptitle('NDRT counts per condition', fontsize=10)
    return fig


#: the planner's default distance to every edge [m], drawn around the area (dashed)
TRACK_MARGIN_M = 1.0


def track_path(a: Analysis) -> Figure | None:
    """The generated case's path on its test area: edge, no-go zones, margin, standstills.

    The area is the plan's own (a plan file carries it), else the paper's 175 m x 70 m
    rectangle (a plan recorded in the runs carries only its points).
    """
    plan = a.study.plan
    if plan is None:
        return None
    area = plan.test_area
    x0, y0, x1, y1 = area.bounds
    fig, ax = _new(7.5, max(2.5, 7.5 * (y1 - y0 + 10) / (x1 - x0 + 10)))
    axis = ax[0, 0]
    rings = area.outlines(TRACK_MARGIN_M)
    for i, r in enumerate(rings['edge']):
        axis.plot(r[:, 0], r[:, 1], 'k-', lw=1.8, label='area edge' if i == 0 else None)
    for i, r in enumerate(rings['nogo']):
        axis.fill(r[:, 0], r[:, 1], facecolor='none', edgecolor='firebrick', hatch='//', lw=1.2,
                  label='no-go zone' if i == 0 else None)
    for i, r in enumerate(rings['margin']):
        axis.plot(r[:, 0], r[:, 1], ls='--', lw=0.8, color='0.5',
                  label=f'margin {TRACK_MARGIN_M:g} m' if i == 0 else None)
    axis.plot(plan.x_m, plan.y_m, '-', lw=1.0, color=COLORS['generated'], label='plan')
    if plan.stop.any():
        axis.plot(plan.x_m[plan.stop], plan.y_m[plan.stop], 's', ms=3, color='tab:red',
                  label='standstill')
    axis.plot(plan.x_m[0], plan.y_m[0], 'k>', ms=7, label='start')
    axis.set_xlim(x0 - 5, x1 + 5)
    axis.set_ylim(y0 - 5, y1 + 5)
    axis.set_aspect('equal')
    axis.set_xlabel('X [m]')
    axis.set_ylabel('Y [m]')
    axis.legend(fontsize=7, loc='upper right')
    name = area.name or f'{x1 - x0:.0f} m x {y1 - y0:.0f} m area'
    fig.suptitle(f'Generated case: plan {plan.plan_id} on the {name}', fontsize=10)
    return fig


FIGURES = {
    'msdv_bars': msdv_bars,
    'track_path': track_path,
    'event_window': event_window,
    'spectra_unweighted': lambda a: spectra(a, weighted=False),
    'spectra_weighted': lambda a: spectra(a, weighted=True),
    'msdv_over_time': msdv_over_time,
    'misc_over_time': misc_over_time,
    'misc_max_correlation': misc_max_scatter,
    'ndrt_counts': ndrt_counts,
    'fidelity': lambda a: _fidelity_figure(a.fidelity_runs, a.fidelity_bands,
                                           a.fidelity_running),
}
"""Figure name -> function; the name is the PNG's file stem."""
