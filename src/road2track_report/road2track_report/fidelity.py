"""Fidelity beyond the total dose, test-track vs on-road, per participant.

For each participant with both an on-road and a test-track run that have vehicle data, the two
runs' unfiltered signals on the analysis grid (``x``, ``y`` and, where both have it, ``yaw``)
are compared by the one implementation, :func:`motion_sickness.fidelity.compare` (the on-road
run is the road, the test-track run the ride): the dose per octave band (0.0625-1 Hz) with its
share of the on-road dose and the test-track/on-road ratio, the running MSDV against the
on-road one and its worst deviation from the third minute on, and the correlation of the
weighted signals at the best lag (within 5 s).  The time base is the time since each run's
first vehicle state.  Three tables (one CSV each):

``fidelity_runs``
    participant, axis, MSDV on-road and test-track, difference %, correlation, lag, worst
    running deviation % and where;
``fidelity_bands``
    participant, axis, band, MSDV in the band on-road and test-track, the shares, ratio and
    difference %;
``fidelity_running``
    participant, axis, t_s, running MSDV on-road and test-track (every 10 s).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from motion_sickness import Error as MsError
from motion_sickness import compare
from road2track_core import PAIRED_CONDITIONS
from road2track_report.runs import natural_key

#: Step of the running-MSDV table [s].
RUNNING_STEP_S = 10.0
#: Axes compared (those both runs have).
FIDELITY_AXES = ('x', 'y', 'yaw')

RUNS_COLUMNS = ['participant', 'axis', 'unit', 'msdv_on_road', 'msdv_test_track',
                'difference_pct', 'correlation', 'lag_s', 'running_worst_pct',
                'running_worst_at_s', 'duration_on_road_s', 'duration_test_track_s']
BANDS_COLUMNS = ['participant', 'axis', 'band', 'centre_hz', 'lo_hz', 'hi_hz', 'msdv_on_road',
                 'msdv_test_track', 'share_on_road', 'share_test_track', 'ratio',
                 'difference_pct']
RUNNING_COLUMNS = ['participant', 'axis', 't_s', 'msdv_on_road', 'msdv_test_track']


def _pairs(prepared: dict[tuple[str, str], Any]) -> list[tuple[str, Any, Any]]:
    """(participant, on-road, test-track) of every participant with both prepared runs."""
    out = []
    for pid in sorted({participant for participant, _ in prepared}, key=natural_key):
        road, track = (prepared.get((pid, cond)) for cond in PAIRED_CONDITIONS)
        if road is not None and track is not None:
            out.append((pid, road, track))
    return out


def compare_runs(road: Any, track: Any) -> Any:
    """Return :func:`motion_sickness.fidelity.compare` of two prepared runs (unfiltered)."""
    axes = [a for a in FIDELITY_AXES if a in road.raw and a in track.raw]
    return compare(road.t, {a: road.raw[a] for a in axes}, track.t,
                   {a: track.raw[a] for a in axes})


def fidelity_tables(prepared: dict[tuple[str, str], Any], notes: list[str]
                    ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Return the tables ``fidelity_runs``, ``fidelity_bands``, ``fidelity_running``.

    A pair whose signals cannot be compared (too short, not uniform) is left out with a note.
    """
    runs, bands, running = [], [], []
    for pid, road, track in _pairs(prepared):
        try:
            fid = compare_runs(road, track)
        except MsError as e:
            notes.append(f'fidelity: participant {pid} left out ({e})')
            continue
        for axis, r in fid.axes.items():
            runs.append([pid, axis, r.unit, r.road_msdv, r.ride_msdv, r.difference_pct,
                         r.correlation, r.lag_s, r.running_worst_pct, r.running_worst_at_s,
                         fid.road_duration_s, fid.ride_duration_s])
            for b in (r.below, *r.bands, r.above):
                bands.append([pid, axis, b.label, b.centre_hz, b.lo_hz, b.hi_hz, b.road,
                              b.ride, b.road_share, b.ride_share, b.ratio, b.difference_pct])
            step = max(1, int(round(RUNNING_STEP_S / fid.settings.running_step_s)))
            for t, mr, mg in zip(r.running_t_s[::step], r.running_road[::step],
                                 r.running_ride[::step], strict=True):
                running.append([pid, axis, float(t), float(mr), float(mg)])
    return (pd.DataFrame(runs, columns=RUNS_COLUMNS), pd.DataFrame(bands, columns=BANDS_COLUMNS),
            pd.DataFrame(running, columns=RUNNING_COLUMNS))


def summary(runs: pd.DataFrame, bands: pd.DataFrame) -> pd.DataFrame:
    """Median and range over participants per axis (and per band): the section's table."""
    rows = []
    for axis, g in runs.groupby('axis', sort=False):
        row: dict[str, Any] = {'axis': axis, 'n': len(g)}
        for col in ('difference_pct', 'correlation', 'lag_s', 'running_worst_pct'):
            v = g[col].astype(float)
            row[f'{col}_median'] = float(v.median()) if v.notna().any() else math.nan
            row[f'{col}_min'] = float(v.min()) if v.notna().any() else math.nan
            row[f'{col}_max'] = float(v.max()) if v.notna().any() else math.nan
        b = bands[(bands.axis == axis) & bands.centre_hz.notna()]
        for label, gb in b.groupby('band', sort=False):
            row[f'share_{label}'] = float(gb.share_on_road.median())
            row[f'diff_{label}'] = float(gb.difference_pct.astype(float).median())
        rows.append(row)
    return pd.DataFrame(rows)


def figure(runs: pd.DataFrame, bands: pd.DataFrame, running: pd.DataFrame) -> Any:
    """Band differences, correlations and running-MSDV deviations per participant (or None)."""
    if runs.empty:
        return None
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 3.8), layout='constrained')
    ax_b, ax_c, ax_r = fig.subplots(1, 3)
    axes = list(dict.fromkeys(runs.axis))
    oct_bands = bands[bands.centre_hz.notna()]
    labels = list(dict.fromkeys(oct_bands.band))
    for j, axis in enumerate(axes):
        g = oct_bands[oct_bands.axis == axis]
        for i, label in enumerate(labels):
            v = g[g.band == label].difference_pct.astype(float).dropna()
            x = i + (j - (len(axes) - 1) / 2) * 0.25
            ax_b.plot(np.full(len(v), x), v, '.', ms=4, alpha=0.5, color=f'C{j}')
            ax_b.plot([x - 0.1, x + 0.1], [v.median()] * 2 if len(v) else [np.nan] * 2,
                      color=f'C{j}', lw=2, label=axis if i == 0 else None)
    ax_b.axhline(0, color='k', lw=0.8)
    ax_b.set_xticks(range(len(labels)), labels, fontsize=8)
    ax_b.set_ylabel('test-track vs on-road [%]')
    ax_b.set_title('dose per octave band (Wf)', fontsize=10)
    ax_b.legend(fontsize=8)
    for j, axis in enumerate(axes):
        v = runs[runs.axis == axis].correlation.astype(float)
        ax_c.plot(np.full(len(v), j), v, 'o', ms=4, alpha=0.6, color=f'C{j}')
    ax_c.set_xticks(range(len(axes)), axes)
    ax_c.set_ylim(min(0.0, float(runs.correlation.astype(float).min(skipna=True) or 0)), 1.0)
    ax_c.set_title('correlation at the best lag', fontsize=10)
    for j, axis in enumerate(a for a in axes if a in ('x', 'y')):
        for _, g in running[running.axis == axis].groupby('participant'):
            with np.errstate(divide='ignore', invalid='ignore'):
                dev = (g.msdv_test_track / g.msdv_on_road - 1.0) * 100.0
            ax_r.plot(g.t_s / 60.0, dev, lw=0.6, alpha=0.5, color=f'C{j}')
        ax_r.plot([], [], color=f'C{j}', label=axis)
    ax_r.axhline(0, color='k', lw=0.8)
    ax_r.axvline(3.0, color='grey', lw=0.8, ls=':')
    ax_r.set_ylim(-60, 60)
    ax_r.set_xlabel('t [min]')
    ax_r.set_ylabel('running MSDV, test-track vs on-road [%]')
    ax_r.set_title('running MSDV per participant', fontsize=10)
    ax_r.legend(fontsize=8)
    return fig
