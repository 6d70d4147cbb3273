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

from motion_sickness import (
    LOWPASS_DESIGNS,
    MsdvConfig,
    amplitude_spectrum,
    compute_msdv,
    msdv_over_time,
    paper_lowpass,
    weighted_amplitude_spectrum,
)
from road2track_core import (
    PAIRED_CONDITIONS,
    REPORT_CONDITIONS,
    Condition,
    Param,
    TrackPlan,
    check_fields,
)
from road2track_report.errors import InputError
from road2track_report.fidelity import fidelity_tables
import road2track_report.ratings as ratings
from road2track_report.runs import Run, Study, is_complete, natural_key
import road2track_report.signals as sig
import road2track_report.stats as stats

TABLE_AXES = ('x', 'y', 'z', 'yaw', 'roll', 'pitch')
"""Rows of the MSDV table, in the paper's order (x, y, z, r, phi, theta)."""

AXIS_CHANNEL = {'x': 'ax', 'y': 'ay', 'z': 'az', 'roll': 'roll_rate', 'pitch': 'pitch_rate',
                'yaw': 'yaw_rate'}
ROTATIONAL = frozenset({'roll', 'pitch', 'yaw'})
AXIS_UNIT = {a: ('rad/s^1.5' if a in ROTATIONAL else 'm/s^1.5') for a in TABLE_AXES}


#: The limits of :class:`Settings`' inclusive ranges (no node declares them; the defaults are
#: the dataclass's: ``test_analysis.py`` checks it). The fields that must be > 0, the optional
#: ``spectra_fs_hz`` and the choices are checked by hand.
SETTINGS_PARAMS = (
    Param('fs_hz', 10.0, 'Analysis rate [Hz] (the weighting filters need at least 10 Hz).',
          min_value=10.0, max_value=1000.0, field='fs_hz'),
    Param('lowpass', False, "Apply the paper's zero-phase low-pass before MSDV and time traces.",
          field='lowpass'),
    Param('event_pre_s', 5.0, 'Time shown before the event anchor [s].', min_value=0.0,
          field='event_pre_s'),
    Param('min_stop_s', 1.0, 'A standstill lasts at least this long [s].', min_value=0.0,
          field='min_stop_s'),
    Param('complete_tolerance_s', 5.0, 'A run is complete if it ends at most this before its '
          'planned duration [s].', min_value=0.0, field='complete_tolerance_s'),
)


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
        check_fields(self, SETTINGS_PARAMS, InputError)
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

    return MsdvConfig()


def _msdv(p: Prepared, axes: tuple[str, ...] | None = None, raw: bool = False):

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
    misc_series, misc_runs = ratings.misc_tables(study, settings, notes)
    misc_mean = ratings.misc_mean(misc_series)
    misc_pairs = ratings.misc_pairs(misc_runs, study)
    misc_fit, duplicates = ratings.misc_fit(misc_pairs, notes)
    anova = ratings.anova(misc_series, study, notes)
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
            study.problems.append(ratings.problem(run, 'signal', f'signals not usable ({e})',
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
            study.problems.append(ratings.problem(run, 'generated-run',
                                           'a run of condition "generated" (a simulated drive)',
                                           f'not used: {why}'))
    return generated


def _pick_example(study: Study, prepared: dict[tuple[str, str], Prepared],
                  settings: Settings, notes: list[str]) -> str | None:
    if settings.example_participant is not None:
        pid = settings.example_participant
        if pid not in study.participants():
            raise InputError(f'--participant {pid}: no run of that participant (participants: '
                             f'{", ".join(study.participants()) or "none"})')
        missing = [cond for cond in PAIRED_CONDITIONS if (pid, cond) not in prepared]
        if missing:
            notes.append(f'Participant {pid} has no vehicle data for {" and ".join(missing)}; '
                         'the one-run table, time traces and spectra show what there is.')
        return pid
    both = [pid for pid in study.paired_participants()
            if all((pid, cond) in prepared for cond in PAIRED_CONDITIONS)]
    complete = [pid for pid in both
                if all(prepared[(pid, cond)].complete for cond in PAIRED_CONDITIONS)]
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
                                                               vals[Condition.ON_ROAD]),
                     Condition.TEST_TRACK: vals[Condition.TEST_TRACK],
                     'test-track_pct': stats.percent_difference(vals[Condition.TEST_TRACK],
                                                                vals[Condition.ON_ROAD]),
                     Condition.ON_ROAD: vals[Condition.ON_ROAD],
                     **{f'{case}_kept_pct': kept[case] for case in REPORT_CONDITIONS}})
    return pd.DataFrame(rows)


def _table_mean(msdv_runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    complete = msdv_runs[msdv_runs.complete.astype(bool)]
    for axis in TABLE_ROWS:
        row: dict[str, float | str] = {'axis': axis, 'unit': AXIS_UNIT.get(axis, 'm/s^1.5')}
        for cond in REPORT_CONDITIONS:
            sel = complete[(complete.condition == cond) & (complete.axis == axis)]
            spread = stats.describe(sel.msdv.to_numpy(dtype=float))
            row[cond] = spread['mean']
            row[f'{cond}_sd'] = spread['sd']
            row[f'{cond}_n'] = spread['n']
            kept = sel.kept_pct.to_numpy(dtype=float)
            row[f'{cond}_kept_pct'] = float(np.nanmean(kept)) if np.isfinite(kept).any() \
                else math.nan
        row['generated_pct'] = stats.percent_difference(float(row['generated']),
                                                        float(row[Condition.ON_ROAD]))
        row['test-track_pct'] = stats.percent_difference(float(row[Condition.TEST_TRACK]),
                                                         float(row[Condition.ON_ROAD]))
        rows.append(row)
    return pd.DataFrame(rows)


def _event_window(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
                  example: str | None, settings: Settings,
                  notes: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    empty = pd.DataFrame(), pd.DataFrame(columns=['case', 'method', 'shift_s',
                                                  'reference_departure_s', 'departure_s',
                                                  'detail'])
    ref = prepared.get((example, Condition.ON_ROAD)) if example else None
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
    align_rows = [{'case': Condition.ON_ROAD, 'method': 'reference', 'shift_s': 0.0,
                   'reference_departure_s': anchor, 'departure_s': anchor,
                   'detail': f'reference: departure at {anchor:.1f} s of {example} on-road'}]
    cases = [(Condition.ON_ROAD, ref, [sig.Alignment(0.0, 'reference', anchor, anchor, '')])]
    others = [(Condition.TEST_TRACK, prepared.get((example, Condition.TEST_TRACK))),
              (Condition.GENERATED, generated)]
    for name, case in others:
        if case is None:
            continue
        als = sig.align_piecewise(ref.t, ref.proc['y'], ref.stops, anchor, case.t,
                                  case.proc.get('y', np.zeros_like(case.t)), case.stops,
                                  float(t_hi - anchor), settings.max_offset_s, settings.snap_s)
        cases.append((name, case, als))
        for piece in als:
            align_rows.append({'case': name, 'method': piece.method, 'shift_s': piece.shift_s,
                               'reference_departure_s': piece.reference_departure_s,
                               'departure_s': piece.departure_s, 'detail': piece.detail})
    for name, case, als in cases:
        shift = sig.shift_at(grid, als)
        for axis, label in (('x', 'ax_mps2'), ('y', 'ay_mps2'), ('yaw', 'yaw_rate_radps')):
            if axis in case.proc:
                data[f'{name}_{label}'] = np.interp(grid + shift, case.t, case.proc[axis],
                                                    left=np.nan, right=np.nan)
    return pd.DataFrame(data), pd.DataFrame(align_rows)


def _spectra(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
             example: str | None, notes: list[str], study: Study | None = None,
             settings: Settings | None = None) -> pd.DataFrame:
    cfg = _msdv_config()
    rows = []
    cases: list[tuple[str, tuple[np.ndarray, dict[str, np.ndarray]] | None]] = [
        ('generated', (generated.t, generated.raw) if generated is not None else None)]
    rate = settings.spectra_fs_hz if settings is not None else None
    if example is not None:
        for cond in (Condition.TEST_TRACK, Condition.ON_ROAD):
            run_data = prepared.get((example, cond))
            run = study.run(example, cond) if study is not None else None
            if run_data is not None and rate and rate != settings.fs_hz and run is not None:
                channels = {key: run.vehicle.channels[AXIS_CHANNEL[key]] for key in TABLE_AXES}
                res = sig.resample_block_average(run.vehicle.t, channels, rate)
                cases.append((cond, (res.t, res.values)))
            else:
                cases.append((cond, (run_data.t, run_data.raw) if run_data is not None else None))
    for name, data in cases:
        if data is None:
            continue
        times, raw = data
        rate_hz = 1.0 / float(np.median(np.diff(times)))
        for axis in TABLE_AXES:
            if axis not in raw:
                continue
            samples = raw[axis]
            rot = axis in ROTATIONAL
            freqs, a_raw = amplitude_spectrum(samples, rate_hz, differentiate=rot)
            _, a_w = weighted_amplitude_spectrum(samples, rate_hz, weighting=cfg.weighting[axis],
                                                 rotational=rot)
            rows.append(pd.DataFrame({'case': name, 'axis': axis, 'f_hz': freqs,
                                      'amplitude': a_raw, 'amplitude_weighted': a_w}))
    if not rows:
        notes.append('Spectra left out: no vehicle data and no plan.')
        return pd.DataFrame(columns=['case', 'axis', 'f_hz', 'amplitude', 'amplitude_weighted'])
    return pd.concat(rows, ignore_index=True)


def _msdv_time(prepared: dict[tuple[str, str], Prepared], generated: Prepared | None,
               settings: Settings) -> pd.DataFrame:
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
    for cond in PAIRED_CONDITIONS:
        sel = runs[runs.condition == cond]
        counts = pd.to_numeric(sel.ndrt_count, errors='coerce').to_numpy(dtype=float)
        spread = stats.describe(counts)
        summary.append({'condition': cond, **spread,
                        'runs_without_ndrt': int(sel.ndrt_count.isna().sum())})
    return runs, pd.DataFrame(summary)


def _tests(msdv_runs: pd.DataFrame, misc_runs: pd.DataFrame, pairs: pd.DataFrame,
           settings: Settings) -> pd.DataFrame:
    rows = []
    tot = msdv_runs[(msdv_runs.axis == 'total') & msdv_runs.complete.astype(bool)]
    road = tot[tot.condition == Condition.ON_ROAD].set_index('participant').msdv
    track = tot[tot.condition == Condition.TEST_TRACK].set_index('participant').msdv
    label = 'MSDV_total (' + ', '.join(settings.total_axes) + '), complete runs'
    u_test = stats.mann_whitney(track.to_numpy(), road.to_numpy())
    rows.append(_test_row(label, 'Mann-Whitney U', u_test['U'], u_test['p'],
                          u_test['r_rank_biserial'], int(u_test['n_a']), int(u_test['n_b']),
                          float(track.mean()), float(road.mean())))
    common = sorted(set(road.index) & set(track.index), key=natural_key)
    w_test = stats.wilcoxon_paired(track[common].to_numpy(), road[common].to_numpy())
    rows.append(_test_row(label + ', paired', 'Wilcoxon signed-rank', w_test['W'], w_test['p'],
                          w_test['r_rank_biserial'], int(w_test['n']), int(w_test['n']),
                          float(track[common].mean()) if common else math.nan,
                          float(road[common].mean()) if common else math.nan))
    rated = misc_runs.dropna(subset=['misc_max'])
    road_m = rated[rated.condition == Condition.ON_ROAD].misc_max.to_numpy(dtype=float)
    track_m = rated[rated.condition == Condition.TEST_TRACK].misc_max.to_numpy(dtype=float)
    u_test = stats.mann_whitney(track_m, road_m)
    rows.append(_test_row('MISC_max, all runs', 'Mann-Whitney U', u_test['U'], u_test['p'],
                          u_test['r_rank_biserial'], int(u_test['n_a']), int(u_test['n_b']),
                          float(np.mean(track_m)) if track_m.size else math.nan,
                          float(np.mean(road_m)) if road_m.size else math.nan))
    w_test = stats.wilcoxon_paired(pairs.test_track_misc_max.to_numpy(dtype=float),
                               pairs.on_road_misc_max.to_numpy(dtype=float))
    rows.append(_test_row('MISC_max, paired', 'Wilcoxon signed-rank', w_test['W'], w_test['p'],
                          w_test['r_rank_biserial'], int(w_test['n']), int(w_test['n']),
                          float(pairs.test_track_misc_max.mean()) if len(pairs) else math.nan,
                          float(pairs.on_road_misc_max.mean()) if len(pairs) else math.nan))
    return pd.DataFrame(rows)


def _test_row(variable: str, test: str, statistic: float, p: float, r: float, n_track: int,
              n_road: int, mean_track: float, mean_road: float) -> dict[str, float | str]:
    return {'variable': variable, 'test': test, 'statistic': statistic, 'p': p,
            'r_rank_biserial': r, 'n_test_track': n_track, 'n_on_road': n_road,
            'mean_test_track': mean_track, 'mean_on_road': mean_road,
            'difference_pct': stats.percent_difference(mean_track, mean_road)}
