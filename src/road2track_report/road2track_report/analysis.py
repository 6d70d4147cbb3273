"""The paper's results from a :class:`~road2track_report.runs.Study`, as tables (pandas).

Signal processing, the same for the three cases (generated, test-track, on-road):

1. ``vehicle/state`` is block-averaged onto a uniform grid at ``fs_hz`` (10 Hz, the rate of the
   paper's filter table and of the plan); the plan is interpolated onto the same rate;
2. MSDV is ISO 2631-1's, on these unfiltered signals, by default.  With ``lowpass=True`` the
   signals pass the paper's zero-phase low-pass first
   (:func:`motion_sickness.filters.paper_lowpass` with ``lowpass_design``, default the
   equiripple design that keeps the motion-sickness band; "the same filtering process" for
   every case) for MSDV, time traces and MSDV over time, and every MSDV row also gives the
   unfiltered value and the share the filter kept (``msdv_raw``, ``kept_pct``);
3. MSDV per axis by :func:`motion_sickness.msdv.compute_msdv`: ``x``, ``y``, ``z``
   accelerations and ``roll``, ``pitch``, ``yaw`` rates (weighted as angular accelerations),
   Wf and k = 1 unless a :class:`~motion_sickness.msdv.MsdvConfig` says otherwise.  The table
   gives MSDV_total over every axis the case has, and the study-wide comparisons use
   MSDV_total over ``total_axes`` (x and y: "only longitudinal and lateral acceleration were
   recorded" for the 47 participants);
4. spectra from the block-averaged signals before the low-pass (the paper's "filtered only
   with a moving average filter"), unweighted and MS-weighted
   (:mod:`motion_sickness.spectra`); rotational axes as angular accelerations.

Which runs enter what: the MSDV table averages and the MSDV tests use *complete* runs (vehicle
data covering the planned duration); MSDV over time uses every run with vehicle data for as long
as it lasts (the ``n`` column); MISC uses every run with ratings, series by
:func:`motion_sickness.misc.minute_series` (carry-forward, filled to the planned duration);
paired analyses (fit, Wilcoxon, ANOVA) use participants with both conditions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
import pandas as pd

from motion_sickness.misc import END_ABORT, END_STOP_KEY, END_STOP_LEVEL
from road2track_core.plan import TrackPlan
from road2track_core.vocabulary import REPORT_CONDITIONS, AbortSource, MiscSource
from road2track_report import AnalysisError, InputError, stats
from road2track_report import signals as sig
from road2track_report.fidelity import fidelity_tables
from road2track_report.runs import Run, Study, is_complete, natural_key

TABLE_AXES = ('x', 'y', 'z', 'yaw', 'roll', 'pitch')
"""Rows of the MSDV table, in the paper's order (x, y, z, r, phi, theta)."""

AXIS_CHANNEL = {'x': 'ax', 'y': 'ay', 'z': 'az', 'roll': 'roll_rate', 'pitch': 'pitch_rate',
                'yaw': 'yaw_rate'}
ROTATIONAL = frozenset({'roll', 'pitch', 'yaw'})
AXIS_UNIT = {a: ('rad/s^1.5' if a in ROTATIONAL else 'm/s^1.5') for a in TABLE_AXES}
#: How a run that was aborted ended, by the abort's source (motion_sickness.misc END_*).
END_REASON_OF_ABORT = {AbortSource.MISC: END_STOP_LEVEL, AbortSource.STOP_KEY: END_STOP_KEY,
                       AbortSource.BRIDGE: END_ABORT, AbortSource.OPERATOR: END_ABORT}


@dataclass(frozen=True)
class Settings:
    """How the report analyses the runs.

    :param fs_hz: analysis rate [Hz] (the paper's filter is specified at 10 Hz).
    :param lowpass: apply the paper's zero-phase low-pass before MSDV and time traces (off by
        default: ISO 2631-1's MSDV of the unfiltered signals).
    :param lowpass_design: its design, one of :data:`motion_sickness.filters.LOWPASS_DESIGNS`.
    :param total_axes: axes of the study-wide MSDV_total (the paper: x and y).
    :param example_participant: the participant of the "one run" table, time traces and
        spectra; None: the first with complete runs in both conditions.
    :param event_start_s: on-road time near which the event window starts (the standstill
        departure nearest to it is the anchor); None: the first departure.
    :param event_duration_s: length of the event window after the anchor [s].
    :param event_pre_s: time shown before the anchor [s].
    :param v_stop_mps: a standstill is speed below this [m/s] ...
    :param min_stop_s: ... for at least this long [s].
    :param max_offset_s: largest shift searched when synchronising [s].
    :param snap_s: largest distance of a matching standstill from the coarse alignment [s].
    :param complete_tolerance_s: a run is complete if it ends at most this before its planned
        duration [s].
    :param misc_period_s: time between MISC prompts [s].
    :param misc_window_s: answer window after a prompt, where the prompts do not carry one [s].
    :param misc_stop_level: the MISC level that ends a run.
    :param spectra_fs_hz: rate of the measured runs' spectra [Hz] (the paper's go to 20 Hz:
        give 50 for the bus rate); None: ``fs_hz``. The plan's spectrum stays at its rate.
    """

    fs_hz: float = 10.0
    lowpass: bool = False
    lowpass_design: str = 'equiripple'
    total_axes: tuple[str, ...] = ('x', 'y')
    example_participant: str | None = None
    event_start_s: float | None = None
    event_duration_s: float = 120.0
    event_pre_s: float = 5.0
    v_stop_mps: float = 0.3
    min_stop_s: float = 1.0
    max_offset_s: float = 60.0
    snap_s: float = 10.0
    complete_tolerance_s: float = 5.0
    misc_period_s: float = 60.0
    misc_window_s: float = 20.0
    misc_stop_level: int = 6
    spectra_fs_hz: float | None = None

    def __post_init__(self) -> None:
        """Validate; raise :class:`InputError` naming the first bad value."""
        if not 10.0 <= self.fs_hz <= 1000.0:
            raise InputError(f'fs_hz: expected 10 to 1000 Hz (the weighting filters need at least '
                             f'10 Hz), got {self.fs_hz!r}')
        from motion_sickness.filters import LOWPASS_DESIGNS

        if self.lowpass_design not in LOWPASS_DESIGNS:
            raise InputError(f'lowpass_design: expected one of {", ".join(LOWPASS_DESIGNS)}, '
                             f'got {self.lowpass_design!r}')
        bad = [a for a in self.total_axes if a not in TABLE_AXES]
        if bad or not self.total_axes:
            raise InputError(f'total_axes: expected some of {", ".join(TABLE_AXES)}, got '
                             f'{", ".join(self.total_axes) or "none"}')
        for name in ('event_duration_s', 'v_stop_mps', 'max_offset_s', 'snap_s',
                     'misc_period_s', 'misc_window_s'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f'{name}: expected a positive number, got {v!r}')
        for name in ('event_pre_s', 'min_stop_s', 'complete_tolerance_s'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f'{name}: expected a number >= 0, got {v!r}')
        if self.spectra_fs_hz is not None and not 10.0 <= self.spectra_fs_hz <= 1000.0:
            raise InputError(f'spectra_fs_hz: expected 10 to 1000 Hz, got '
                             f'{self.spectra_fs_hz!r}')
        if self.misc_window_s >= self.misc_period_s:
            raise InputError(f'misc_window_s: expected less than misc_period_s '
                             f'({self.misc_period_s} s), got {self.misc_window_s}')


@dataclass
class Prepared:
    """One case's signals on the analysis grid."""

    participant: str
    condition: str
    t: np.ndarray
    raw: dict[str, np.ndarray]
    proc: dict[str, np.ndarray]
    speed: np.ndarray
    stops: list[tuple[float, float]]
    complete: bool
    duration_s: float


@dataclass
class Analysis:
    """Every table of the report (pandas DataFrames), with notes on what could not be done."""

    settings: Settings
    study: Study
    example: str | None
    prepared: dict[tuple[str, str], Prepared]
    generated: Prepared | None
    msdv_runs: pd.DataFrame
    table_one: pd.DataFrame
    table_mean: pd.DataFrame
    event: pd.DataFrame
    alignments: pd.DataFrame
    spectra: pd.DataFrame
    msdv_time: pd.DataFrame
    misc_series: pd.DataFrame
    misc_runs: pd.DataFrame
    misc_mean: pd.DataFrame
    misc_pairs: pd.DataFrame
    misc_fit: dict[str, float]
    duplicates: pd.DataFrame
    tests: pd.DataFrame
    anova: pd.DataFrame
    ndrt_runs: pd.DataFrame
    ndrt_summary: pd.DataFrame
    speed_summary: pd.DataFrame = field(default_factory=pd.DataFrame)
    notes: list[str] = field(default_factory=list)
    #: fidelity beyond the total dose, test-track vs on-road (:mod:`road2track_report.fidelity`)
    fidelity_runs: pd.DataFrame = field(default_factory=pd.DataFrame)
    fidelity_bands: pd.DataFrame = field(default_factory=pd.DataFrame)
    fidelity_running: pd.DataFrame = field(default_factory=pd.DataFrame)


# --- preparing the signals -----------------------------------------------------------------

def _lowpass(x: np.ndarray, settings: Settings) -> np.ndarray:
    if not settings.lowpass:
        return x
    from motion_sickness.filters import paper_lowpass

    return np.asarray(paper_lowpass(x, fs=settings.fs_hz, design=settings.lowpass_design),
                      dtype=float)


def prepare_run(run: Run, settings: Settings) -> Prepared | None:
    """Resample (and low-pass) a run's vehicle state; None if it has none."""
    if run.vehicle is None:
        return None
    channels = {axis: run.vehicle.channels[ch] for axis, ch in AXIS_CHANNEL.items()}
    channels['speed'] = run.vehicle.channels['speed']
    res = sig.resample_block_average(run.vehicle.t, channels, settings.fs_hz)
    t = res.t
    speed = res.values.get('speed', np.zeros_like(t))
    raw = {a: res.values[a] for a in TABLE_AXES if a in res.values}
    proc = {a: _lowpass(x, settings) for a, x in raw.items()}
    stops = sig.find_standstills(t, speed, settings.v_stop_mps, settings.min_stop_s)
    return Prepared(run.participant_id, run.condition, t, raw, proc, speed, stops,
                    is_complete(run, settings.complete_tolerance_s), float(t[-1] - t[0]))


def prepare_plan(plan: TrackPlan, settings: Settings) -> Prepared:
    """Put the plan (the generated case) on the analysis grid and low-pass it like the runs."""
    plan_t = plan.t_s - plan.t_s[0]
    t0, t1 = float(plan_t[0]), float(plan_t[-1])
    t = t0 + np.arange(int(np.floor((t1 - t0) * settings.fs_hz + 1e-9)) + 1) / settings.fs_hz
    raw = {'x': np.interp(t, plan_t, plan.ax_mps2), 'y': np.interp(t, plan_t, plan.ay_mps2),
           'yaw': np.interp(t, plan_t, plan.yaw_rate_rps)}
    speed = np.interp(t, plan_t, plan.v_mps)
    proc = {a: _lowpass(x, settings) for a, x in raw.items()}
    stops = sig.find_standstills(t, speed, settings.v_stop_mps, settings.min_stop_s)
    return Prepared('plan', 'generated', t - t0, raw, proc, speed, stops, True, t1 - t0)


def _msdv_config():
    from motion_sickness.msdv import MsdvConfig

    return MsdvConfig()


def _msdv(p: Prepared, axes: tuple[str, ...] | None = None, raw: bool = False):
    from motion_sickness.msdv import compute_msdv

    src = p.raw if raw else p.proc
    chosen = {a: src[a] for a in (axes or TABLE_AXES) if a in src}
    if not chosen:
        return None
    return compute_msdv(p.t, chosen, _msdv_config())


# --- the analysis --------------------------------------------------------------------------

def analyse(study: Study, settings: Settings | None = None) -> Analysis:
    """Compute every table of the report from ``study``.

    :raises InputError: the example participant asked for has no run.
    """
    settings = settings or Settings()
    notes: list[str] = []
    prepared = _prepare_runs(study, settings)
    generated = _generated_case(study, settings, notes)
    example = _pick_example(study, prepared, settings, notes)
    msdv_runs = _msdv_runs(prepared, generated, settings)
    table_one = _table_one(msdv_runs, example)
    table_mean = _table_mean(msdv_runs)
    event, alignments = _event_window(prepared, generated, example, settings, notes)
    spectra = _spectra(prepared, generated, example, notes, study, settings)
    msdv_time = _msdv_time(prepared, generated, settings)
    misc_series, misc_runs = _misc(study, settings, notes)
    misc_mean = _misc_mean(misc_series)
    misc_pairs = _misc_pairs(misc_runs, study)
    misc_fit, duplicates = _misc_fit(misc_pairs, notes)
    anova = _anova(misc_series, study, notes)
    ndrt_runs, ndrt_summary = _ndrt(study)
    tests = _tests(msdv_runs, misc_runs, misc_pairs, settings)
    fid_runs, fid_bands, fid_running = fidelity_tables(prepared, notes)
    return Analysis(settings, study, example, prepared, generated, msdv_runs, table_one,
                    table_mean, event, alignments, spectra, msdv_time, misc_series, misc_runs,
                    misc_mean, misc_pairs, misc_fit, duplicates, tests, anova, ndrt_runs,
                    ndrt_summary, _speed(prepared, generated), notes, fid_runs, fid_bands,
                    fid_running)


def _prepare_runs(study: Study, settings: Settings) -> dict[tuple[str, str], Prepared]:
    """Each driven run with vehicle data on the analysis grid, by (participant, condition).

    A run whose signals cannot be used is added to ``study.problems``.
    """
    prepared: dict[tuple[str, str], Prepared] = {}
    for run in study.runs:
        if run.condition == 'generated':
            continue
        try:
            p = prepare_run(run, settings)
        except (ValueError, ArithmeticError) as e:
            study.problems.append(_problem(run, 'signal', f'signals not usable ({e})',
                                           'no MSDV, spectra or time traces'))
            continue
        if p is not None:
            prepared[(run.participant_id, run.condition)] = p
    return prepared


def _generated_case(study: Study, settings: Settings, notes: list[str]) -> Prepared | None:
    """The generated case: the plan, else the first simulated run with vehicle data.

    Every other run of condition "generated" is added to ``study.problems`` as not used.
    """
    generated = None
    sim = study.by_condition('generated')
    used_sim = None
    if study.plan is not None:
        generated = prepare_plan(study.plan, settings)
    else:
        for run in sim:
            generated = prepare_run(run, settings)
            if generated is not None:
                used_sim = run
                notes.append(f'The generated case is the simulated run {run.path_text} '
                             '(no plan file given and none recorded in the test-track runs).')
                break
        if generated is None:
            notes.append('No plan: the generated case is left out (give --plan, or record the '
                         'plan topic in the test-track runs).')
    for run in sim:
        if run is not used_sim:
            why = 'the plan is the generated case' if study.plan is not None else \
                'another generated run is the generated case'
            study.problems.append(_problem(run, 'generated-run',
                                           'a run of condition "generated" (a simulated drive)',
                                           f'not used: {why}'))
    return generated


def _problem(run: Run, kind: str, detail: str, consequence: str):
    from road2track_report.runs import RunProblem

    return RunProblem(run.path_text, run.participant_id, run.condition, kind, detail,
                      consequence)


def _pick_example(study: Study, prepared: dict[tuple[str, str], Prepared],
                  settings: Settings, notes: list[str]) -> str | None:
    if settings.example_participant is not None:
        pid = settings.example_participant
        if pid not in study.participants():
            raise InputError(f'--participant {pid}: no run of that participant (participants: '
                             f'{", ".join(study.participants()) or "none"})')
        missing = [c for c in ('on-road', 'test-track') if (pid, c) not in prepared]
        if missing:
            notes.append(f'Participant {pid} has no vehicle data for {" and ".join(missing)}; '
                         'the one-run table, time traces and spectra show what there is.')
        return pid
    both = [pid for pid in study.paired_participants()
            if all((pid, c) in prepared for c in ('on-road', 'test-track'))]
    complete = [pid for pid in both
                if all(prepared[(pid, c)].complete for c in ('on-road', 'test-track'))]
    if complete:
        return complete[0]
    if both:
        notes.append(f'No participant has complete runs in both conditions; the one-run '
                     f'results use {both[0]}.')
        return both[0]
    with_any = sorted({pid for pid, _ in prepared}, key=natural_key)
    if with_any:
        notes.append(f'No participant has vehicle data in both conditions; the one-run results '
                     f'use {with_any[0]}.')
        return with_any[0]
    notes.append('No run has vehicle data: no MSDV, time traces or spectra.')
    return None


def _msdv_runs(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
               settings: Settings) -> pd.DataFrame:
    rows = []
    items = list(prepared.items())
    if generated is not None:
        items.insert(0, (('plan', 'generated'), generated))
    for (pid, cond), p in items:
        res_all = _msdv(p)
        res_total = _msdv(p, settings.total_axes)
        if res_all is None:
            continue
        raw_all = _msdv(p, raw=True) if settings.lowpass else res_all
        raw_total = _msdv(p, settings.total_axes, raw=True) if settings.lowpass else res_total
        base = {'participant': pid, 'condition': cond, 'duration_s': res_all.duration_s,
                'complete': p.complete}
        for axis, r in res_all.axes.items():
            rows.append({**base, 'axis': axis, 'msdv': r.msdv, 'rms': r.rms,
                         'weighting': r.weighting, 'k': r.k,
                         'msdv_raw': raw_all.axes[axis].msdv})
        rows.append({**base, 'axis': 'total_all', 'msdv': res_all.msdv_total, 'rms': math.nan,
                     'weighting': '', 'k': math.nan, 'msdv_raw': raw_all.msdv_total})
        total = res_total.msdv_total if res_total is not None else math.nan
        total_raw = raw_total.msdv_total if raw_total is not None else math.nan
        rows.append({**base, 'axis': 'total', 'msdv': total, 'rms': math.nan, 'weighting': '',
                     'k': math.nan, 'msdv_raw': total_raw})
    out = pd.DataFrame(rows, columns=['participant', 'condition', 'axis', 'msdv', 'rms',
                                      'weighting', 'k', 'duration_s', 'complete', 'msdv_raw'])
    out['kept_pct'] = 100.0 * out.msdv / out.msdv_raw.where(out.msdv_raw > 0)
    return out


TABLE_ROWS = (*TABLE_AXES, 'total_all', 'total')


def _table_one(msdv_runs: pd.DataFrame, example: str | None) -> pd.DataFrame:
    rows = []
    for axis in TABLE_ROWS:
        vals, kept = {}, {}
        for cond in REPORT_CONDITIONS:
            pid = 'plan' if cond == 'generated' else example
            sel = msdv_runs[(msdv_runs.participant == pid) & (msdv_runs.condition == cond)
                            & (msdv_runs.axis == axis)]
            vals[cond] = float(sel.msdv.iloc[0]) if len(sel) else math.nan
            kept[cond] = float(sel.kept_pct.iloc[0]) if len(sel) else math.nan
        rows.append({'axis': axis, 'unit': AXIS_UNIT.get(axis, 'm/s^1.5'),
                     'generated': vals['generated'],
                     'generated_pct': stats.percent_difference(vals['generated'],
                                                               vals['on-road']),
                     'test-track': vals['test-track'],
                     'test-track_pct': stats.percent_difference(vals['test-track'],
                                                                vals['on-road']),
                     'on-road': vals['on-road'],
                     **{f'{c}_kept_pct': kept[c] for c in REPORT_CONDITIONS}})
    return pd.DataFrame(rows)


def _table_mean(msdv_runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    complete = msdv_runs[msdv_runs.complete.astype(bool)]
    for axis in TABLE_ROWS:
        row: dict[str, float | str] = {'axis': axis, 'unit': AXIS_UNIT.get(axis, 'm/s^1.5')}
        for cond in REPORT_CONDITIONS:
            sel = complete[(complete.condition == cond) & (complete.axis == axis)]
            d = stats.describe(sel.msdv.to_numpy(dtype=float))
            row[cond] = d['mean']
            row[f'{cond}_sd'] = d['sd']
            row[f'{cond}_n'] = d['n']
            kept = sel.kept_pct.to_numpy(dtype=float)
            row[f'{cond}_kept_pct'] = float(np.nanmean(kept)) if np.isfinite(kept).any() \
                else math.nan
        row['generated_pct'] = stats.percent_difference(float(row['generated']),
                                                        float(row['on-road']))
        row['test-track_pct'] = stats.percent_difference(float(row['test-track']),
                                                         float(row['on-road']))
        rows.append(row)
    return pd.DataFrame(rows)


def _event_window(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
                  example: str | None, settings: Settings,
                  notes: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    empty = pd.DataFrame(), pd.DataFrame(columns=['case', 'method', 'shift_s',
                                                  'reference_departure_s', 'departure_s',
                                                  'detail'])
    ref = prepared.get((example, 'on-road')) if example else None
    if ref is None:
        notes.append('Time-domain comparison left out: no on-road vehicle data for the '
                     'example participant.')
        return empty
    if not ref.stops:
        notes.append(f'Time-domain comparison left out: the on-road run of {example} has no '
                     f'standstill (speed < {settings.v_stop_mps} m/s for '
                     f'{settings.min_stop_s} s) to synchronise on.')
        return empty
    anchor = sig.pick_anchor(ref.stops, settings.event_start_s)
    if settings.event_start_s is not None and abs(anchor - settings.event_start_s) > 30.0:
        notes.append(f'Event window: no standstill of the on-road run near '
                     f'{settings.event_start_s:g} s; it starts at the nearest departure, '
                     f'{anchor:.0f} s.')
    t_lo = max(anchor - settings.event_pre_s, float(ref.t[0]))
    t_hi = min(anchor + settings.event_duration_s, float(ref.t[-1]))
    grid = ref.t[(ref.t >= t_lo - 1e-9) & (ref.t <= t_hi + 1e-9)]
    data = {'t_s': grid - anchor, 't_reference_s': grid}
    align_rows = [{'case': 'on-road', 'method': 'reference', 'shift_s': 0.0,
                   'reference_departure_s': anchor, 'departure_s': anchor,
                   'detail': f'reference: departure at {anchor:.1f} s of {example} on-road'}]
    cases = [('on-road', ref, [sig.Alignment(0.0, 'reference', anchor, anchor, '')])]
    others = [('test-track', prepared.get((example, 'test-track'))), ('generated', generated)]
    for name, p in others:
        if p is None:
            continue
        als = sig.align_piecewise(ref.t, ref.proc['y'], ref.stops, anchor, p.t,
                                  p.proc.get('y', np.zeros_like(p.t)), p.stops,
                                  float(t_hi - anchor), settings.max_offset_s, settings.snap_s)
        cases.append((name, p, als))
        for al in als:
            align_rows.append({'case': name, 'method': al.method, 'shift_s': al.shift_s,
                               'reference_departure_s': al.reference_departure_s,
                               'departure_s': al.departure_s, 'detail': al.detail})
    for name, p, als in cases:
        shift = sig.shift_at(grid, als)
        for axis, label in (('x', 'ax_mps2'), ('y', 'ay_mps2'), ('yaw', 'yaw_rate_radps')):
            if axis in p.proc:
                data[f'{name}_{label}'] = np.interp(grid + shift, p.t, p.proc[axis],
                                                    left=np.nan, right=np.nan)
    return pd.DataFrame(data), pd.DataFrame(align_rows)


def _spectra(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
             example: str | None, notes: list[str], study: Study | None = None,
             settings: Settings | None = None) -> pd.DataFrame:
    from motion_sickness.spectra import amplitude_spectrum, weighted_amplitude_spectrum

    cfg = _msdv_config()
    rows = []
    cases: list[tuple[str, tuple[np.ndarray, dict[str, np.ndarray]] | None]] = [
        ('generated', (generated.t, generated.raw) if generated is not None else None)]
    rate = settings.spectra_fs_hz if settings is not None else None
    if example is not None:
        for cond in ('test-track', 'on-road'):
            p = prepared.get((example, cond))
            run = study.run(example, cond) if study is not None else None
            if p is not None and rate and rate != settings.fs_hz and run is not None:
                channels = {a: run.vehicle.channels[AXIS_CHANNEL[a]] for a in TABLE_AXES}
                res = sig.resample_block_average(run.vehicle.t, channels, rate)
                cases.append((cond, (res.t, res.values)))
            else:
                cases.append((cond, (p.t, p.raw) if p is not None else None))
    for name, data in cases:
        if data is None:
            continue
        t, raw = data
        fs = 1.0 / float(np.median(np.diff(t)))
        for axis in TABLE_AXES:
            if axis not in raw:
                continue
            x = raw[axis]
            rot = axis in ROTATIONAL
            f, a_raw = amplitude_spectrum(x, fs, differentiate=rot)
            _, a_w = weighted_amplitude_spectrum(x, fs, weighting=cfg.weighting[axis],
                                                 rotational=rot)
            rows.append(pd.DataFrame({'case': name, 'axis': axis, 'f_hz': f,
                                      'amplitude': a_raw, 'amplitude_weighted': a_w}))
    if not rows:
        notes.append('Spectra left out: no vehicle data and no plan.')
        return pd.DataFrame(columns=['case', 'axis', 'f_hz', 'amplitude', 'amplitude_weighted'])
    return pd.concat(rows, ignore_index=True)


def _msdv_time(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
               settings: Settings) -> pd.DataFrame:
    from motion_sickness.msdv import msdv_over_time

    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {c: [] for c in REPORT_CONDITIONS}
    t_end = 0.0
    items = list(prepared.values()) + ([generated] if generated is not None else [])
    for p in items:
        chosen = {a: p.proc[a] for a in settings.total_axes if a in p.proc}
        if not chosen:
            continue
        series = msdv_over_time(p.t, chosen, _msdv_config())
        curves[p.condition].append((p.t, np.asarray(series.total)))
        t_end = max(t_end, float(p.t[-1]))
    grid = np.arange(0.0, math.floor(t_end) + 1.0, 1.0)
    out = {'t_s': grid}
    for cond in REPORT_CONDITIONS:
        if not curves[cond]:
            continue
        stack = np.vstack([np.interp(grid, t, y, left=np.nan, right=np.nan)
                           for t, y in curves[cond]])
        n = np.sum(np.isfinite(stack), axis=0)
        with np.errstate(invalid='ignore'), _quiet():
            mean = np.nanmean(stack, axis=0)
            sd = np.nanstd(stack, axis=0, ddof=1) if stack.shape[0] > 1 else \
                np.full(grid.size, np.nan)
        out[f'{cond}_mean'] = np.where(n > 0, mean, np.nan)
        out[f'{cond}_sd'] = np.where(n > 1, sd, np.nan)
        out[f'{cond}_n'] = n
    return pd.DataFrame(out)


class _quiet:
    def __enter__(self) -> None:
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter('ignore', RuntimeWarning)

    def __exit__(self, *exc: object) -> None:
        self._w.__exit__(*exc)


# --- MISC ----------------------------------------------------------------------------------

_MISC_SERIES_COLUMNS = ['participant', 'condition', 'minute', 'misc', 'source', 'prompt_time_s']
_MISC_RUN_COLUMNS = [
    'participant', 'condition', 'misc_max', 'time_to_misc_max_s', 'series_max', 'n_ratings',
    'n_prompts', 'n_prompts_answered', 'duration_s', 'end_reason', 'outcome',
    'reached_stop_level']


def _misc(study: Study, settings: Settings, notes: list[str]) -> tuple[pd.DataFrame,
                                                                      pd.DataFrame]:
    series_rows, run_rows = [], []
    for run in study.runs:
        if run.condition == 'generated' or not run.ratings:
            continue
        rows = _misc_of_run(run, study, settings, notes)
        if rows is not None:
            series_rows += rows[0]
            run_rows.append(rows[1])
    series_df = pd.DataFrame(series_rows, columns=_MISC_SERIES_COLUMNS)
    series_df['misc'] = pd.to_numeric(series_df['misc'], errors='coerce')
    runs_df = pd.DataFrame(run_rows, columns=_MISC_RUN_COLUMNS)
    if runs_df.empty:
        notes.append('No MISC ratings in any run: MISC results left out.')
    return series_df, runs_df


def _misc_of_run(run: Run, study: Study, settings: Settings,
                 notes: list[str]) -> tuple[list[dict], dict] | None:
    """One run's per-minute MISC rows and its summary row; None if it has no usable rating."""
    from motion_sickness import misc as msc

    entered = _usable_ratings(run, study)
    if not entered:
        return None
    end_s = run.duration_s
    if run.abort is not None:
        end_s = max(run.abort.t_s, max((r.t_s for r in entered), default=0.0))
    end_s = max(end_s, max((r.t_s for r in entered), default=0.0))
    config = _series_config(run, settings, notes, planned=run.planned_duration_s or end_s)
    prompt_times = _prompt_times(run)
    try:
        series = msc.minute_series(entered, end_s, config, prompt_times)
        reason = _end_reason(run, settings)
        summary = msc.summarize(entered, series, end_s, reason, config, run.ndrt_final)
    except msc.MiscError as e:
        study.problems.append(_problem(run, 'misc', f'MISC ratings not usable ({e})',
                                       'no MISC series for this run'))
        return None
    series_rows = [{'participant': run.participant_id, 'condition': run.condition,
                    'minute': m.minute, 'misc': m.value, 'source': m.source,
                    'prompt_time_s': m.prompt_time_s} for m in series]
    d = summary.to_dict()
    run_row = {'participant': run.participant_id, 'condition': run.condition,
               **{k: d[k] for k in _MISC_RUN_COLUMNS[2:]}}
    return series_rows, run_row


def _usable_ratings(run: Run, study: Study) -> list:
    """The run's entered ratings (``motion_sickness.misc.Rating``) with a valid time and value.

    The others are added to ``study.problems``.
    """
    from motion_sickness import misc as msc

    def valid(r) -> bool:
        return math.isfinite(r.t_s) and r.t_s >= 0 and 0 <= r.value <= 10

    given = [r for r in run.ratings if r.source != MiscSource.CARRIED]
    entered = [msc.Rating(r.t_s, r.value) for r in given if valid(r)]
    bad = [r for r in given if not valid(r)]
    if bad:
        study.problems.append(_problem(
            run, 'misc', f'{len(bad)} rating(s) with a negative run time or a value outside '
            f'0-10 (first: {bad[0].value} at {bad[0].t_s:.1f} s)', 'those ratings not used'))
    return entered


def _series_config(run: Run, settings: Settings, notes: list[str], planned: float):
    """The run's ``motion_sickness.misc.SeriesConfig``: its prompt window and period.

    A run whose prompts came at another period than the settings' uses theirs (with a note).
    """
    from motion_sickness import misc as msc

    windows = [w for _, _, w in run.prompts if math.isfinite(w) and
               0 < w < settings.misc_period_s]
    window = windows[0] if windows else settings.misc_window_s
    period = settings.misc_period_s
    starts = sorted({t for t, _, _ in run.prompts})
    if len(starts) >= 3:
        seen = float(np.median(np.diff(starts)))
        if abs(seen - period) > 0.5 and seen > window:
            notes.append(f'{run.label}: prompts every {seen:.1f} s (not '
                         f'{period:g} s); its MISC series uses {seen:.1f} s minutes.')
            period = seen
    return msc.SeriesConfig(period_s=period, window_s=window, planned_duration_s=planned,
                            stop_level=settings.misc_stop_level)


def _prompt_times(run: Run) -> list[float] | None:
    by_minute: dict[int, float] = {}
    for t, minute, _ in sorted(run.prompts):
        by_minute.setdefault(minute, t)
    out = []
    for k in range(len(by_minute)):
        if k not in by_minute or (out and by_minute[k] < out[-1]):
            break
        out.append(by_minute[k])
    return out or None


def _end_reason(run: Run, settings: Settings) -> str:
    if run.abort is not None:
        return END_REASON_OF_ABORT.get(run.abort.source, END_ABORT)
    if run.planned_duration_s is None or \
            run.duration_s >= run.planned_duration_s - settings.complete_tolerance_s:
        return 'planned_duration'
    return 'shutdown'


def _misc_mean(series: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (cond, minute), g in series.groupby(['condition', 'minute'], sort=True):
        d = stats.describe(g.misc.to_numpy(dtype=float))
        rows.append({'condition': cond, 'minute': int(minute), 'mean': d['mean'],
                     'sd': d['sd'], 'sem': d['sd'] / math.sqrt(d['n']) if d['n'] > 1
                     else math.nan, 'n': d['n']})
    return pd.DataFrame(rows, columns=['condition', 'minute', 'mean', 'sd', 'sem', 'n'])


def _misc_pairs(misc_runs: pd.DataFrame, study: Study) -> pd.DataFrame:
    rows = []
    for pid in study.paired_participants():
        road = misc_runs[(misc_runs.participant == pid) & (misc_runs.condition == 'on-road')]
        track = misc_runs[(misc_runs.participant == pid)
                          & (misc_runs.condition == 'test-track')]
        if len(road) and len(track) and pd.notna(road.misc_max.iloc[0]) and \
                pd.notna(track.misc_max.iloc[0]):
            rows.append({'participant': pid, 'on_road_misc_max': float(road.misc_max.iloc[0]),
                         'test_track_misc_max': float(track.misc_max.iloc[0])})
    return pd.DataFrame(rows, columns=['participant', 'on_road_misc_max',
                                       'test_track_misc_max'])


def _misc_fit(pairs: pd.DataFrame, notes: list[str]) -> tuple[dict[str, float], pd.DataFrame]:
    dup = stats.duplicate_counts(pairs.on_road_misc_max.tolist(),
                                 pairs.test_track_misc_max.tolist())
    dup_df = pd.DataFrame(dup, columns=['on_road_misc_max', 'test_track_misc_max', 'count'])
    try:
        fit = stats.fit_through_origin(pairs.on_road_misc_max.to_numpy(dtype=float),
                                       pairs.test_track_misc_max.to_numpy(dtype=float))
    except AnalysisError as e:
        notes.append(f'MISC_max fit y = a x left out: {e}.')
        fit = {}
    return fit, dup_df


def _anova(series: pd.DataFrame, study: Study, notes: list[str]) -> pd.DataFrame:
    cols = ['effect', 'F', 'df1', 'df2', 'p', 'p_gg', 'eps_gg', 'eta2_partial', 'n_subjects',
            'library']
    paired = set(study.paired_participants())
    df = series[series.participant.isin(paired)
                & series.condition.isin(['on-road', 'test-track'])]
    if df.empty:
        notes.append('Repeated-measures ANOVA left out: no participant has MISC in both '
                     'conditions.')
        return pd.DataFrame(columns=cols)
    # The minutes every run has (the planned durations may differ a little).
    last = df.groupby(['participant', 'condition']).minute.max().min()
    df = df[df.minute <= last]
    cells = df.dropna(subset=['misc']).groupby('participant').misc.count()
    full = 2 * (int(last) + 1)
    left_out = sorted(set(df.participant) - set(cells[cells == full].index), key=natural_key)
    if left_out:
        notes.append(f'Repeated-measures ANOVA: {", ".join(left_out)} left out (a minute '
                     'without any rating yet).')
    try:
        rows = stats.rm_anova(df, dv='misc', within=['minute', 'condition'],
                              subject='participant')
    except AnalysisError as e:
        notes.append(f'Repeated-measures ANOVA left out: {e}.')
        return pd.DataFrame(columns=cols)
    return pd.DataFrame(rows, columns=cols)


def _speed(prepared: dict[tuple[str, str], Prepared],
           generated: Prepared | None) -> pd.DataFrame:
    """Mean speed per run (the paper: 2.9 m/s on the track against 8.8 m/s on the road)."""
    rows = []
    for cond in REPORT_CONDITIONS:
        items = [p for p in prepared.values() if p.condition == cond]
        if cond == 'generated' and generated is not None:
            items = [generated]
        d = stats.describe([float(np.mean(p.speed)) for p in items])
        rows.append({'condition': cond, 'n': d['n'], 'mean_speed_mps': d['mean'],
                     'sd_mps': d['sd']})
    return pd.DataFrame(rows)


def _ndrt(study: Study) -> tuple[pd.DataFrame, pd.DataFrame]:
    rows = []
    for run in study.runs:
        if run.condition == 'generated':
            continue
        rows.append({'participant': run.participant_id, 'condition': run.condition,
                     'ndrt_count': run.ndrt_final, 'complete': run.abort is None and (
                         run.planned_duration_s is None
                         or run.duration_s >= run.planned_duration_s - 5.0)})
    runs = pd.DataFrame(rows, columns=['participant', 'condition', 'ndrt_count', 'complete'])
    summary = []
    for cond in ('on-road', 'test-track'):
        sel = runs[runs.condition == cond]
        d = stats.describe(pd.to_numeric(sel.ndrt_count, errors='coerce').to_numpy(dtype=float))
        summary.append({'condition': cond, **d,
                        'runs_without_ndrt': int(sel.ndrt_count.isna().sum())})
    return runs, pd.DataFrame(summary)


def _tests(msdv_runs: pd.DataFrame, misc_runs: pd.DataFrame, pairs: pd.DataFrame,
           settings: Settings) -> pd.DataFrame:
    rows = []
    tot = msdv_runs[(msdv_runs.axis == 'total') & msdv_runs.complete.astype(bool)]
    road = tot[tot.condition == 'on-road'].set_index('participant').msdv
    track = tot[tot.condition == 'test-track'].set_index('participant').msdv
    label = 'MSDV_total (' + ', '.join(settings.total_axes) + '), complete runs'
    mw = stats.mann_whitney(track.to_numpy(), road.to_numpy())
    rows.append(_test_row(label, 'Mann-Whitney U', mw['U'], mw['p'], mw['r_rank_biserial'],
                          int(mw['n_a']), int(mw['n_b']), float(track.mean()),
                          float(road.mean())))
    common = sorted(set(road.index) & set(track.index), key=natural_key)
    wx = stats.wilcoxon_paired(track[common].to_numpy(), road[common].to_numpy())
    rows.append(_test_row(label + ', paired', 'Wilcoxon signed-rank', wx['W'], wx['p'],
                          wx['r_rank_biserial'], int(wx['n']), int(wx['n']),
                          float(track[common].mean()) if common else math.nan,
                          float(road[common].mean()) if common else math.nan))
    mm = misc_runs.dropna(subset=['misc_max'])
    road_m = mm[mm.condition == 'on-road'].misc_max.to_numpy(dtype=float)
    track_m = mm[mm.condition == 'test-track'].misc_max.to_numpy(dtype=float)
    mw = stats.mann_whitney(track_m, road_m)
    rows.append(_test_row('MISC_max, all runs', 'Mann-Whitney U', mw['U'], mw['p'],
                          mw['r_rank_biserial'], int(mw['n_a']), int(mw['n_b']),
                          float(np.mean(track_m)) if track_m.size else math.nan,
                          float(np.mean(road_m)) if road_m.size else math.nan))
    wx = stats.wilcoxon_paired(pairs.test_track_misc_max.to_numpy(dtype=float),
                               pairs.on_road_misc_max.to_numpy(dtype=float))
    rows.append(_test_row('MISC_max, paired', 'Wilcoxon signed-rank', wx['W'], wx['p'],
                          wx['r_rank_biserial'], int(wx['n']), int(wx['n']),
                          float(pairs.test_track_misc_max.mean()) if len(pairs) else math.nan,
                          float(pairs.on_road_misc_max.mean()) if len(pairs) else math.nan))
    return pd.DataFrame(rows)


def _test_row(variable: str, test: str, statistic: float, p: float, r: float, n_track: int,
              n_road: int, mean_track: float, mean_road: float) -> dict[str, float | str]:
    return {'variable': variable, 'test': test, 'statistic': statistic, 'p': p,
            'r_rank_biserial': r, 'n_test_track': n_track, 'n_on_road': n_road,
            'mean_test_track': mean_track, 'mean_on_road': mean_road,
            'difference_pct': stats.percent_difference(mean_track, mean_road)}
