"""The MISC ratings of a study: per-minute series, run summaries, pairs, the fit and the ANOVA.

Step 5 of :func:`road2track_report.analysis.analyse` (the paper's MISC results), on the rules of
:mod:`motion_sickness.misc`: a run's entered ratings with a valid time and value, its prompt
window and period (the run's own where it differs from the settings', with a note), how it ended
(:data:`END_REASON_OF_ABORT`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from motion_sickness import END_ABORT, END_STOP_KEY, END_STOP_LEVEL
from motion_sickness import misc as msc
from road2track_core import PAIRED_CONDITIONS, AbortSource, Condition, MiscSource
from road2track_report.errors import AnalysisError
from road2track_report.runs import Run, RunProblem, Study, natural_key
import road2track_report.stats as stats

if TYPE_CHECKING:  # the settings type only (analysis imports this module)
    from road2track_report.analysis import Settings

#: How a run that was aborted ended, by the abort's source (motion_sickness.misc END_*).
END_REASON_OF_ABORT = {AbortSource.MISC: END_STOP_LEVEL, AbortSource.STOP_KEY: END_STOP_KEY,
                       AbortSource.BRIDGE: END_ABORT, AbortSource.OPERATOR: END_ABORT}


def problem(run: Run, kind: str, detail: str, consequence: str) -> RunProblem:
    """A :class:`~road2track_report.runs.RunProblem` of ``run``."""
    return RunProblem(run.path_text, run.participant_id, run.condition, kind, detail,
                      consequence)


_MISC_SERIES_COLUMNS = ['participant', 'condition', 'minute', 'misc', 'source', 'prompt_time_s']
_MISC_RUN_COLUMNS = [
    'participant', 'condition', 'misc_max', 'time_to_misc_max_s', 'series_max', 'n_ratings',
    'n_prompts', 'n_prompts_answered', 'duration_s', 'end_reason', 'outcome',
    'reached_stop_level']


def misc_tables(study: Study, settings: Settings,
                notes: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The per-minute MISC series and one summary row per run.

    ``study.problems`` gains the runs whose ratings are unusable, ``notes`` what was left out.
    """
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
        study.problems.append(problem(run, 'misc', f'MISC ratings not usable ({e})',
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

    def valid(r) -> bool:
        return math.isfinite(r.t_s) and r.t_s >= 0 and 0 <= r.value <= 10

    given = [r for r in run.ratings if r.source != MiscSource.CARRIED]
    entered = [msc.Rating(r.t_s, r.value) for r in given if valid(r)]
    bad = [r for r in given if not valid(r)]
    if bad:
        study.problems.append(problem(
            run, 'misc', f'{len(bad)} rating(s) with a negative run time or a value outside '
            f'0-10 (first: {bad[0].value} at {bad[0].t_s:.1f} s)', 'those ratings not used'))
    return entered


def _series_config(run: Run, settings: Settings, notes: list[str], planned: float):
    """The run's ``motion_sickness.misc.SeriesConfig``: its prompt window and period.

    A run whose prompts came at another period than the settings' uses theirs (with a note).
    """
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


def misc_mean(series: pd.DataFrame) -> pd.DataFrame:
    """The mean, SD, SEM and count of MISC per condition and minute."""
    rows = []
    for (cond, minute), g in series.groupby(['condition', 'minute'], sort=True):
        d = stats.describe(g.misc.to_numpy(dtype=float))
        rows.append({'condition': cond, 'minute': int(minute), 'mean': d['mean'],
                     'sd': d['sd'], 'sem': d['sd'] / math.sqrt(d['n']) if d['n'] > 1
                     else math.nan, 'n': d['n']})
    return pd.DataFrame(rows, columns=['condition', 'minute', 'mean', 'sd', 'sem', 'n'])


def misc_pairs(misc_runs: pd.DataFrame, study: Study) -> pd.DataFrame:
    """``MISC_max`` of each participant with both conditions, on-road beside test-track."""
    rows = []
    for pid in study.paired_participants():
        road = misc_runs[(misc_runs.participant == pid)
                         & (misc_runs.condition == Condition.ON_ROAD)]
        track = misc_runs[(misc_runs.participant == pid)
                          & (misc_runs.condition == Condition.TEST_TRACK)]
        if len(road) and len(track) and pd.notna(road.misc_max.iloc[0]) and \
                pd.notna(track.misc_max.iloc[0]):
            rows.append({'participant': pid, 'on_road_misc_max': float(road.misc_max.iloc[0]),
                         'test_track_misc_max': float(track.misc_max.iloc[0])})
    return pd.DataFrame(rows, columns=['participant', 'on_road_misc_max',
                                       'test_track_misc_max'])


def misc_fit(pairs: pd.DataFrame, notes: list[str]) -> tuple[dict[str, float], pd.DataFrame]:
    """The fit ``test-track = a * on-road`` of the paired ``MISC_max``, and duplicate counts."""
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


def anova(series: pd.DataFrame, study: Study, notes: list[str]) -> pd.DataFrame:
    """The repeated-measures ANOVA of MISC over minute x condition, paired participants only."""
    cols = ['effect', 'F', 'df1', 'df2', 'p', 'p_gg', 'eps_gg', 'eta2_partial', 'n_subjects',
            'library']
    paired = set(study.paired_participants())
    kept = series[series.participant.isin(paired)
                & series.condition.isin(list(PAIRED_CONDITIONS))]
    if kept.empty:
        notes.append('Repeated-measures ANOVA left out: no participant has MISC in both '
                     'conditions.')
        return pd.DataFrame(columns=cols)
    # The minutes every run has (the planned durations may differ a little).
    last = kept.groupby(['participant', 'condition']).minute.max().min()
    kept = kept[kept.minute <= last]
    cells = kept.dropna(subset=['misc']).groupby('participant').misc.count()
    full = 2 * (int(last) + 1)
    left_out = sorted(set(kept.participant) - set(cells[cells == full].index), key=natural_key)
    if left_out:
        notes.append(f'Repeated-measures ANOVA: {", ".join(left_out)} left out (a minute '
                     'without any rating yet).')
    try:
        rows = stats.rm_anova(kept, dv='misc', within=['minute', 'condition'],
                              subject='participant')
    except AnalysisError as e:
        notes.append(f'Repeated-measures ANOVA left out: {e}.')
        return pd.DataFrame(columns=cols)
    return pd.DataFrame(rows, columns=cols)
