"""Build the study report: load the runs, analyse them, write HTML + CSV (+ PDF).

:func:`build_report` writes ``report.html`` and, next to it, a folder ``report_files/`` holding
one CSV per table and figure, the figures as PNG, and ``summary.json`` with the headline
numbers.  The HTML embeds the figures, so it can be mailed on its own.

``pdf=True`` prints the HTML with headless Chromium (``--print-to-pdf``) where a Chromium is
installed, and otherwise writes the figures and the summary with matplotlib's ``PdfPages``;
:attr:`ReportResult.pdf_method` says which.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import datetime as _dt
import html
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import tempfile
from typing import Any

import numpy as np
import pandas as pd

from road2track_core import PAIRED_CONDITIONS, REPORT_CONDITIONS, Condition
from road2track_core.io.files import OutputSet
from road2track_report.analysis import Analysis, Settings, analyse
from road2track_report.errors import Error, InputError
from road2track_report.fidelity import summary as fidelity_summary
import road2track_report.figures as figs
import road2track_report.render as R
from road2track_report.runs import Study, collect, is_complete

CHROMIUM_NAMES = ('chromium', 'chromium-browser', 'google-chrome', 'google-chrome-stable')


@dataclass
class ReportResult:
    """What :func:`build_report` wrote."""

    html_path: Path
    folder: Path
    csv_files: dict[str, Path]
    figure_files: dict[str, Path]
    summary: dict[str, Any]
    analysis: Analysis
    pdf_path: Path | None = None
    pdf_method: str | None = None
    report_id: str = ''


def find_chromium() -> str | None:
    """Return the path of a Chromium/Chrome executable, or None."""
    env = os.environ.get('ROAD2TRACK_CHROMIUM')
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_args(chromium: str, user_data_dir: str) -> list[str]:
    """The headless flags used for printing and screenshots (no network, no sandbox as root)."""
    args = [chromium, '--headless', '--disable-gpu', '--disable-background-networking',
            '--disable-component-update', '--disable-sync', '--no-first-run',
            '--disable-default-apps', '--hide-scrollbars', f'--user-data-dir={user_data_dir}']
    if hasattr(os, 'geteuid') and os.geteuid() == 0:
        args.insert(1, '--no-sandbox')
    return args


def _runs_table(study: Study, tolerance_s: float) -> pd.DataFrame:
    rows = []
    for r in study.runs:
        rows.append({
            'participant': r.participant_id, 'condition': r.condition,
            'session': r.session_number, 'run_id': r.run_id,
            'duration_s': round(r.vehicle.duration_s if r.vehicle else r.duration_s, 1),
            'planned_duration_s': r.planned_duration_s,
            'complete': is_complete(r, tolerance_s),
            'ended': r.abort.describe() if r.abort else '',
            'vehicle_rate_hz': round((r.vehicle.t.size - 1) / r.vehicle.duration_s, 1)
            if r.vehicle is not None and r.vehicle.duration_s > 0 else math.nan,
            'mean_speed_mps': float(np.nanmean(r.vehicle.channels['speed']))
            if r.vehicle is not None else math.nan,
            'misc_ratings': len(r.ratings), 'ndrt_count': r.ndrt_final,
            'identity_from': r.identity_source, 'file': r.path_text})
    return pd.DataFrame(rows, columns=[
        'participant', 'condition', 'session', 'run_id', 'duration_s', 'planned_duration_s',
        'complete', 'ended', 'vehicle_rate_hz', 'mean_speed_mps', 'misc_ratings', 'ndrt_count',
        'identity_from', 'file'])


def _problems_table(study: Study) -> pd.DataFrame:
    return pd.DataFrame([p.as_row() for p in study.problems],
                        columns=['file', 'participant', 'condition', 'problem', 'detail',
                                 'consequence'])


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, 'item') and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def summary_of(a: Analysis) -> dict[str, Any]:
    """The headline numbers as a JSON-ready dict (also written as ``summary.json``)."""
    table_mean = a.table_mean.set_index('axis')
    table_one = a.table_one.set_index('axis')
    out: dict[str, Any] = {
        'participants': a.study.participants(),
        'paired_participants': a.study.paired_participants(),
        'runs': {cond: len(a.study.by_condition(cond)) for cond in PAIRED_CONDITIONS},
        'example_participant': a.example,
        'plan': None if a.study.plan is None else {
            'plan_id': a.study.plan.plan_id, 'sha256': a.study.plan.sha256,
            'source': a.study.plan.source},
        'msdv_mean': {axis: {case: table_mean.loc[axis, case] for case in REPORT_CONDITIONS}
                      | {'test-track_pct': table_mean.loc[axis, 'test-track_pct'],
                         'generated_pct': table_mean.loc[axis, 'generated_pct']}
                      for axis in table_mean.index},
        'msdv_one_run': {axis: {case: table_one.loc[axis, case] for case in REPORT_CONDITIONS}
                         | {'test-track_pct': table_one.loc[axis, 'test-track_pct'],
                            'generated_pct': table_one.loc[axis, 'generated_pct']}
                         for axis in table_one.index},
        'tests': a.tests.to_dict(orient='records'),
        'anova': a.anova.to_dict(orient='records'),
        'misc_max_fit': a.misc_fit,
        'misc_max_pairs': a.misc_pairs.to_dict(orient='records'),
        'misc_max_duplicates': a.duplicates.to_dict(orient='records'),
        'ndrt': a.ndrt_summary.to_dict(orient='records'),
        'speed': a.speed_summary.to_dict(orient='records'),
        'alignment': a.alignments.to_dict(orient='records'),
        'problems': [problem.as_row() for problem in a.study.problems],
        'notes': list(a.notes),
        'settings': {name: (list(value) if isinstance(value, tuple) else value)
                     for name, value in asdict(a.settings).items()},
    }
    return _json_safe(out)


def build_report(runs: list[str | os.PathLike], output: str | os.PathLike = 'report.html',
                 plan: str | os.PathLike | None = None, settings: Settings | None = None,
                 pdf: bool = False, title: str | None = None, jobs: int = 1) -> ReportResult:
    """Load ``runs``, analyse them and write the report.

    :param runs: MCAP files or folders of them.
    :param output: the HTML file to write; its CSVs and PNGs go to ``<stem>_files/`` beside it.
    :param plan: the plan file (the generated case); default: the plan recorded in the runs.
    :param settings: analysis settings (:class:`~road2track_report.analysis.Settings`).
    :param pdf: also write ``<stem>.pdf``.
    :param title: the report's title.
    :param jobs: processes loading the files (0: automatic; see
        :func:`road2track_report.runs.collect`).
    :raises InputError: no usable runs, a path that does not exist, bad settings.
    :raises OSError: the output cannot be written.
    """
    settings = settings or Settings()
    html_path = Path(output)
    if html_path.suffix.lower() not in ('.html', '.htm'):
        raise InputError(f'-o {html_path}: expected an .html file name')
    study = collect(runs, plan_path=plan, partial_tolerance_s=settings.complete_tolerance_s,
                    jobs=jobs)
    a = analyse(study, settings)
    folder = html_path.parent / f'{html_path.stem}_files'
    tables = _tables(a, settings)
    title = title or 'road2track study report'
    # The report is a set: the folder is staged complete (summary.json last), then swapped in
    # atomically, then the HTML and the PDF renamed over theirs; a failure or a crash before
    # that leaves the previous report as it was (road2track_core.io.files.OutputSet). The HTML
    # and summary.json carry the same report_id.
    with OutputSet() as outs:
        stage = outs.folder(folder, command='report')  # a user's file in it: refused
        csv_files = _write_tables(tables, stage, folder)
        pngs, figure_files = _write_figures(a, stage, folder)
        summary = summary_of(a)
        summary['report_id'] = report_id = _new_report_id()
        (stage / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
        html_tmp = outs.file(html_path)
        page = _html(a, tables, pngs, folder.name, title).replace(  # which tables it goes with
            '<meta charset="utf-8">',
            f'<meta charset="utf-8"><meta name="road2track-report-id" content="{report_id}">', 1)
        html_tmp.write_text(page, encoding='utf-8')
        result = ReportResult(html_path, folder, csv_files, figure_files, summary, a,
                              report_id=report_id)
        if pdf:
            pdf_tmp = outs.file(html_path.with_suffix('.pdf'))
            _, result.pdf_method = write_pdf(result, title, html_source=html_tmp,
                                             pdf_target=pdf_tmp)
            result.pdf_path = html_path.with_suffix('.pdf')
    return result


def _write_tables(tables: dict[str, pd.DataFrame], stage: Path,
                  folder: Path) -> dict[str, Path]:
    """Write one CSV a table into ``stage``; return their final paths (in ``folder``)."""
    csv_files = {}
    for name, df in tables.items():
        df.to_csv(stage / f'{name}.csv', index=False, float_format='%.6g')
        csv_files[name] = folder / f'{name}.csv'
    return csv_files


def _write_figures(a: Analysis, stage: Path,
                   folder: Path) -> tuple[dict[str, bytes | None], dict[str, Path]]:
    """Draw every figure, write the PNGs into ``stage``; return (PNG bytes, final paths).

    A figure with nothing to show has ``None`` bytes and no file.
    """
    pngs: dict[str, bytes | None] = {}
    figure_files = {}
    for name, fn in figs.FIGURES.items():
        fig = fn(a)
        pngs[name] = figs.png_bytes(fig) if fig is not None else None
        if pngs[name] is not None:
            (stage / f'{name}.png').write_bytes(pngs[name])
            figure_files[name] = folder / f'{name}.png'
    return pngs, figure_files


def _new_report_id() -> str:
    """A report's id: the UTC time to the microsecond and the process id."""
    return _dt.datetime.now(_dt.UTC).strftime('%Y%m%dT%H%M%S.%fZ') + f'-{os.getpid()}'


def _tables(a: Analysis, settings: Settings) -> dict[str, pd.DataFrame]:
    """The report's tables, one CSV each."""
    study = a.study
    return {
        'runs': _runs_table(study, settings.complete_tolerance_s),
        'problems': _problems_table(study),
        'msdv_runs': a.msdv_runs, 'msdv_table_one_run': a.table_one,
        'msdv_table_mean': a.table_mean, 'event_window': a.event,
        'event_alignment': a.alignments, 'spectra': a.spectra, 'msdv_over_time': a.msdv_time,
        'misc_series': a.misc_series, 'misc_runs': a.misc_runs, 'misc_mean': a.misc_mean,
        'misc_max_pairs': a.misc_pairs, 'misc_max_duplicates': a.duplicates,
        'misc_max_fit': pd.DataFrame([a.misc_fit]) if a.misc_fit else pd.DataFrame(),
        'tests': a.tests, 'anova': a.anova, 'ndrt_runs': a.ndrt_runs,
        'ndrt_summary': a.ndrt_summary, 'speed_summary': a.speed_summary,
        'fidelity_runs': a.fidelity_runs, 'fidelity_bands': a.fidelity_bands,
        'fidelity_running': a.fidelity_running,
        'fidelity_summary': fidelity_summary(a.fidelity_runs, a.fidelity_bands),
    }


Section = tuple[str, str, str]  # (anchor, heading, body HTML)


def _html(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
          folder: str, title: str) -> str:
    sections = [build(a, tables, pngs, folder) for build in _SECTIONS]
    sections.append(('method', 'Method and settings', _method_html(a)))
    return R.page(title, sections, _header_html(a))


def _header_html(a: Analysis) -> str:
    """The page's opening: where the data came from, the results, the notes."""
    study = a.study
    now = _dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')
    n_part = len(study.participants())
    header = (f'<p>Written {now} from {len(study.files)} MCAP file(s): {n_part} participant(s), '
              f'{len(study.by_condition(Condition.ON_ROAD))} on-road and '
              f'{len(study.by_condition(Condition.TEST_TRACK))} test-track run(s); '
              f'{len(study.paired_participants())} participant(s) with both conditions. '
              f'Generated case: {html.escape(_plan_text(a))}.</p>')
    items = ''.join(f'<li>{s}</li>' for s in R.summary_items(a))
    problems_note = (f'<p class="note"><b>{len(study.problems)} problem(s) with the runs</b> '
                     'are listed in <a href="#problems">Missing and partial runs</a>.</p>'
                     if study.problems else
                     '<p class="ok">Every run was complete and readable.</p>')
    header += f'<div class="summary"><h3>Results</h3><ul>{items}</ul>{problems_note}</div>'
    if a.notes:
        header += '<ul>' + ''.join(f'<li class="note">{html.escape(n)}</li>'
                                   for n in a.notes) + '</ul>'
    return header


def _runs_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                  folder: str) -> Section:
    f3 = R.fmt
    study = a.study
    runs_df = tables['runs'].assign(file=[Path(f.split('; ')[0]).name for f in
                                          tables['runs']['file']])
    runs_table = R.table(runs_df, [
        ('participant', 'participant', None), ('condition', 'condition', None),
        ('session', 'session', f3),
        ('duration_s', 'duration [s]', f3), ('planned_duration_s', 'planned [s]', f3),
        ('complete', 'complete', R.fmt), ('ended', 'ended early', None),
        ('vehicle_rate_hz', 'bus rate [Hz]', f3), ('mean_speed_mps', 'mean speed [m/s]', f3),
        ('misc_ratings', 'MISC ratings', f3),
        ('ndrt_count', 'NDRT', f3), ('identity_from', 'identity from', None),
        ('file', 'file', None)])
    n_complete = int(tables['runs'].complete.sum()) if len(tables['runs']) else 0
    return ('runs', 'Runs by participant and condition', (
        f'<p>{len(study.runs)} run(s), {n_complete} complete (vehicle data to the planned '
        'duration). Full paths in the CSV.' + R.csv_link('runs', folder) + '</p>'
        f'<details{" open" if len(study.runs) <= 24 else ""}><summary>Every run</summary>'
        + runs_table + '</details>'
        + R.figure_html('track_path', pngs.get('track_path'), "The generated case's path on "
                        'its test area (edge, no-go zones hatched, the 1 m margin dashed).',
                        folder, [])))


def _problems_section(a: Analysis, tables: dict[str, pd.DataFrame],
                      pngs: dict[str, bytes | None], folder: str) -> Section:
    if a.study.problems:
        body = ('<p>Runs that could not be used, or were used only in part. Nothing is left out '
                'without a line here.</p>' + R.csv_link('problems', folder)
                + R.table(tables['problems'], [
                    ('participant', 'participant', None), ('condition', 'condition', None),
                    ('problem', 'problem', None), ('detail', 'detail', None),
                    ('consequence', 'consequence', None), ('file', 'file', None)],
                    css_class='problems'))
    else:
        body = '<p class="ok">None: every run found was readable, identified and complete.</p>'
    return ('problems', 'Missing and partial runs', body)


def _msdv_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                  folder: str) -> Section:
    total = ', '.join(a.settings.total_axes)
    one = (f'<h3>One run: participant {html.escape(str(a.example))}</h3>'
           + R.csv_link('msdv_table_one_run', folder)
           + R.msdv_table_html(a.table_one, a.settings.total_axes, mean=False,
                             filtered=a.settings.lowpass)
           if a.example else '<p class="note">No participant with vehicle data.</p>')
    mean = ('<h3>Averaged over participants (complete runs; mean &plusmn; SD)</h3>'
            + R.csv_link('msdv_table_mean', folder) + R.csv_link('msdv_runs', folder)
            + R.msdv_table_html(a.table_mean, a.settings.total_axes, mean=True,
                             filtered=a.settings.lowpass))
    return ('msdv', 'Objective assessment: MSDV per axis', (
        '<p>MSDV per acceleration signal and the difference of each case from on-road '
        '(negative: lower than on-road). "x": the case has no such signal (the plan has no '
        'vertical, roll or pitch motion). Shaded rows: the signals the planner matches. '
        f'The study-wide comparisons use MSDV<sub>total</sub> over {total}.</p>'
        + one + mean + R.figure_html('msdv_bars', pngs['msdv_bars'],
                                     'MSDV per axis, mean and SD over complete runs.',
                                     folder, ['msdv_table_mean'])))


def _time_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                  folder: str) -> Section:
    f3 = R.fmt
    align = R.table(a.alignments, [('case', 'case', None), ('method', 'synchronised by', None),
                                   ('shift_s', 'shift [s]', f3), ('detail', 'detail', None)]) \
        if not a.alignments.empty else ''
    return ('time', 'Time domain: event window synchronised on standstills', (
        '<p>Longitudinal and lateral acceleration and yaw rate of the example participant\'s '
        'on-road and test-track runs and of the generated plan. The track\'s path follower '
        'holds standstills longer than planned and the road meets traffic, so each signal is '
        'shifted so that its departure from a standstill shared with the on-road run '
        'coincides with the on-road departure (coarse alignment by cross-correlating '
        'a<sub>y</sub>, then the nearest standstill).</p>' + align
        + R.figure_html('event_window', pngs['event_window'],
                        'Event-based synchronised time traces (low-passed signals).', folder,
                        ['event_window', 'event_alignment'])))


def _spectra_section(a: Analysis, tables: dict[str, pd.DataFrame],
                     pngs: dict[str, bytes | None], folder: str) -> Section:
    return ('spectra', 'Frequency domain: single-sided amplitude spectra', (
        '<p>Spectra of the block-averaged (moving-average) signals, unweighted and '
        'MS-weighted with the MSDV filters; rotational axes as angular accelerations.</p>'
        + R.figure_html('spectra_unweighted', pngs['spectra_unweighted'],
                        'Unweighted single-sided amplitude spectra.', folder, ['spectra'])
        + R.figure_html('spectra_weighted', pngs['spectra_weighted'],
                        'MS-weighted single-sided amplitude spectra.', folder, ['spectra'])))


def _msdv_time_section(a: Analysis, tables: dict[str, pd.DataFrame],
                       pngs: dict[str, bytes | None], folder: str) -> Section:
    total = ', '.join(a.settings.total_axes)
    return ('msdv-time', 'MSDV over time', (
        f'<p>Cumulative MSDV<sub>total</sub> ({total}) of every run with vehicle data, mean and '
        'standard deviation per condition; runs ended early count until they end (column '
        '<code>n</code> of the CSV).</p>'
        + R.figure_html('msdv_over_time', pngs['msdv_over_time'],
                        'Motion sickness exposure (MSDV) over the runs, with the generated plan.',
                        folder, ['msdv_over_time'])))


def _misc_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                  folder: str) -> Section:
    return ('misc', 'Subjective assessment: MISC over time', (
        '<p>Per-minute MISC series by the paper\'s rules (motion_sickness.misc: the answer to '
        'each prompt, else the last rating carried forward; after the run ended, filled with '
        'the last rating to the planned duration).</p>'
        + R.figure_html('misc_over_time', pngs['misc_over_time'],
                        'MISC over time, mean per minute and condition.', folder,
                        ['misc_mean', 'misc_series', 'misc_runs'])))


def _misc_max_section(a: Analysis, tables: dict[str, pd.DataFrame],
                      pngs: dict[str, bytes | None], folder: str) -> Section:
    f3, p = R.fmt, R.fmt_p
    fit_text = ''
    if a.misc_fit:
        f = a.misc_fit
        fit_text = (f'<p>Fit y = a x through the origin: a = {f3(f["a"])} (SE {f3(f["a_se"])}, '
                    f'95 % CI {f3(f["a_ci_low"])} to {f3(f["a_ci_high"])}), p = {p(f["p"])}, '
                    f'adjusted R<sup>2</sup> = {f3(f["r2_adj"], 2)} (uncentred, R<sup>2</sup> = '
                    f'{f3(f["r2"], 2)}; centred R<sup>2</sup> = {f3(f["r2_centered"], 2)}), '
                    f'n = {int(f["n"])}.</p>')
    dup = R.table(a.duplicates, [('on_road_misc_max', 'MISC_max on-road', f3),
                                 ('test_track_misc_max', 'MISC_max test-track', f3),
                                 ('count', 'participants', f3)]) if len(a.duplicates) else ''
    return ('misc-max', 'Individual MISC_max: on-road vs test-track', (
        R.figure_html('misc_max_correlation', pngs['misc_max_correlation'],
                      'Correlation of individual MISC_max between the conditions; point size '
                      'and numbers: participants per coordinate.', folder,
                      ['misc_max_pairs', 'misc_max_duplicates', 'misc_max_fit'])
        + fit_text + '<h3>Duplicates per coordinate</h3>' + dup))


def _stats_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                   folder: str) -> Section:
    f3, p = R.fmt, R.fmt_p
    tests = R.table(a.tests, [
        ('variable', 'variable', None), ('test', 'test', None),
        ('statistic', 'U / W', f3), ('p', 'p', p), ('r_rank_biserial', 'r (rank-biserial)', f3),
        ('n_test_track', 'n track', f3), ('n_on_road', 'n road', f3),
        ('mean_test_track', 'mean track', f3), ('mean_on_road', 'mean road', f3),
        ('difference_pct', 'track vs road', R.fmt_pct)])
    anova = R.table(a.anova, [
        ('effect', 'effect', None), ('F', 'F', f3), ('df1', 'df1', R.fmt_df),
        ('df2', 'df2', R.fmt_df),
        ('p', 'p', p), ('p_gg', 'p (Greenhouse-Geisser)', p), ('eps_gg', 'epsilon', f3),
        ('eta2_partial', 'partial eta^2', f3), ('n_subjects', 'participants', f3),
        ('library', 'computed with', None)]) if len(a.anova) else \
        '<p class="note">Not computed (see the notes at the top).</p>'
    return ('stats', 'Statistical tests', (
        '<p>Two-sided tests of test-track against on-road. r: rank-biserial correlation, '
        'negative when the track is lower. The Mann-Whitney U test is the paper\'s; the '
        'Wilcoxon signed-rank test is its paired counterpart for the within-subject design.</p>'
        + R.csv_link('tests', folder) + tests
        + '<h3>Repeated-measures ANOVA of MISC with time (minute) and condition</h3>'
        + R.csv_link('anova', folder) + anova))


def _ndrt_section(a: Analysis, tables: dict[str, pd.DataFrame], pngs: dict[str, bytes | None],
                  folder: str) -> Section:
    f3 = R.fmt
    return ('ndrt', 'NDRT counts per condition', (
        R.csv_link('ndrt_summary', folder) + R.csv_link('ndrt_runs', folder)
        + R.table(a.ndrt_summary, [('condition', 'condition', None), ('n', 'runs', f3),
                                   ('mean', 'mean', f3), ('sd', 'SD', f3),
                                   ('median', 'median', f3), ('min', 'min', f3),
                                   ('max', 'max', f3),
                                   ('runs_without_ndrt', 'runs without NDRT', f3)])
        + R.figure_html('ndrt_counts', pngs['ndrt_counts'], 'NDRT count per run.', folder,
                        ['ndrt_runs'])))


#: The report's sections in page order (the method section comes last, from the analysis).
def _fidelity_section(a: Analysis, tables: dict[str, pd.DataFrame],
                      pngs: dict[str, bytes | None], folder: str) -> Section:
    s = tables['fidelity_summary']
    if s.empty:
        body = '<p class="note">No participant with both an on-road and a test-track run.</p>'
    else:
        cols = [('axis', 'axis', None), ('n', 'n', R.fmt),
                ('difference_pct_median', 'MSDV diff % (median)', R.fmt_pct),
                ('correlation_median', 'correlation (median)', R.fmt),
                ('correlation_min', 'correlation (lowest)', R.fmt),
                ('lag_s_median', 'lag s (median)', R.fmt),
                ('running_worst_pct_median', 'worst running diff % (median)', R.fmt_pct)]
        cols += [(c, f'{c[5:]} diff % (median)', R.fmt_pct) for c in s.columns
                 if c.startswith('diff_')]
        body = R.table(s, cols)
    return ('fidelity', 'Fidelity beyond the total dose', (
        '<p>Per participant, the test-track run against the same participant&#39;s on-road run '
        '(ISO 2631-1 Wf, unfiltered): the dose per octave band (0.0625-1 Hz; its share of the '
        'on-road dose and the difference), the running MSDV against the on-road one and its '
        'worst difference from the third minute on, and the correlation of the weighted '
        'signals at the best lag (searched within 5 s; positive: the test-track run later). '
        'Yaw: MSDV of the yaw acceleration. The median over participants is shown; every '
        'participant is in the CSV.</p>'
        + R.csv_link('fidelity_summary', folder) + R.csv_link('fidelity_runs', folder)
        + R.csv_link('fidelity_bands', folder) + R.csv_link('fidelity_running', folder) + body
        + R.figure_html('fidelity', pngs.get('fidelity'),
                        'Test-track vs on-road per participant: dose per octave band, '
                        'correlation at the best lag, running MSDV.', folder,
                        ['fidelity_bands', 'fidelity_runs', 'fidelity_running'])))


_SECTIONS = (_runs_section, _problems_section, _msdv_section, _time_section, _spectra_section,
             _msdv_time_section, _fidelity_section, _misc_section, _misc_max_section,
             _stats_section, _ndrt_section)


def _plan_text(a: Analysis) -> str:
    plan = a.study.plan
    if plan is None:
        return 'none (no plan given or recorded)'
    sha = f', sha256 {plan.sha256[:12]}' if plan.sha256 else ''
    return f'plan {plan.plan_id}{sha} from {plan.source}'


def _method_html(a: Analysis) -> str:
    import matplotlib
    import numpy
    import scipy
    import statsmodels

    versions = {'numpy': numpy.__version__, 'scipy': scipy.__version__,
                'pandas': pd.__version__, 'statsmodels': statsmodels.__version__,
                'matplotlib': matplotlib.__version__}
    try:
        import pingouin

        versions['pingouin'] = pingouin.__version__
    except ImportError:
        versions['pingouin'] = 'not installed (statsmodels AnovaRM used)'
    suite = sorted({r.metadata.get('road2track.session', {}).get('suite_version', '')
                    for r in a.study.runs} - {''})
    s = a.settings
    steps = [
        f'vehicle/state block-averaged to {s.fs_hz:g} Hz (a moving average over each sample '
        'period); the plan interpolated to the same rate.',
        f'MSDV, time traces and MSDV over time: the paper\'s zero-phase low-pass '
        f'(motion_sickness.filters.paper_lowpass, {s.lowpass_design} design) on every case; '
        'the MSDV tables give the share of the unfiltered MSDV each case kept (CSV: kept_pct)'
        if s.lowpass else
        'MSDV is ISO 2631-1\'s, on the unfiltered signals (the paper\'s low-pass: --lowpass).',
        'MSDV per axis by motion_sickness.msdv.compute_msdv (Wf, k = 1; rotational axes from '
        f'rates, weighted as angular accelerations); study-wide MSDV_total over '
        f'{", ".join(s.total_axes)}.',
        f'A run is complete when its vehicle data reach the planned duration within '
        f'{s.complete_tolerance_s:g} s; only complete runs enter the MSDV averages and tests.',
        f'Standstill: speed below {s.v_stop_mps:g} m/s for at least {s.min_stop_s:g} s; '
        f'event window {s.event_pre_s:g} s before to {s.event_duration_s:g} s after the '
        'anchor departure.',
        f'MISC prompts every {s.misc_period_s:g} s; stop level {s.misc_stop_level}.',
    ]
    rows = ''.join(f'<li>{html.escape(t)}</li>' for t in steps)
    vers = ', '.join(f'{k} {html.escape(str(v))}' for k, v in versions.items())
    files = ''.join(f'<li><code>{html.escape(str(f))}</code></li>' for f in a.study.files)
    return (f'<ol>{rows}</ol><p>Libraries: {vers}. Suite version(s) in the recordings: '
            f'{html.escape(", ".join(suite) or "not recorded")}.</p>'
            f'<details><summary>{len(a.study.files)} input file(s)</summary><ul>{files}</ul>'
            '</details>')


def write_pdf(result: ReportResult, title: str, chromium: str | None = 'auto',
              html_source: Path | None = None,
              pdf_target: Path | None = None) -> tuple[Path, str]:
    """Write ``<stem>.pdf`` next to the HTML; return (path, method).

    :param chromium: the Chromium executable; ``'auto'``: :func:`find_chromium`; None: use
        matplotlib only.
    :param html_source: the HTML to print (default: the report's HTML).
    :param pdf_target: the file to write (default: ``<stem>.pdf``), written in place:
        :func:`build_report` gives a temporary that it renames with the rest of the report.
    :raises Error: neither Chromium nor matplotlib could write the PDF.
    """
    pdf_path = pdf_target or result.html_path.with_suffix('.pdf')
    source = html_source or result.html_path
    if chromium == 'auto':
        chromium = find_chromium()
    if chromium is not None:
        with tempfile.TemporaryDirectory(prefix='r2t-chromium-') as profile:
            cmd = chromium_args(chromium, profile) + [
                '--no-pdf-header-footer', f'--print-to-pdf={pdf_path}',
                source.resolve().as_uri()]
            try:
                proc = subprocess.run(cmd, capture_output=True, timeout=180, check=False)
                if proc.returncode == 0 and pdf_path.is_file() and pdf_path.stat().st_size:
                    return pdf_path, f'chromium --headless --print-to-pdf ({chromium})'
            except (OSError, subprocess.TimeoutExpired):
                pass
    try:
        _pdf_matplotlib(result, pdf_path, title)
    except (OSError, ValueError) as e:
        raise Error(f'cannot write {pdf_path}: {e}') from e
    return pdf_path, 'matplotlib PdfPages (summary and figures; no usable Chromium)'


def _pdf_matplotlib(result: ReportResult, pdf_path: Path, title: str) -> None:
    import re

    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    a = result.analysis
    lines = [title, ''] + [re.sub(r'<[^>]+>', '', html.unescape(s))
                           for s in R.summary_items(a)]
    lines += ['', f'{len(a.study.problems)} problem(s) with the runs:']
    lines += [f'- {p.participant_id or "?"} / {p.condition or "?"}: {p.kind}: {p.detail}'
              for p in a.study.problems]
    with PdfPages(pdf_path) as pdf:
        fig = Figure(figsize=(8.27, 11.69))
        import textwrap

        text = '\n'.join(textwrap.fill(s, 100) if s else '' for s in lines)
        fig.text(0.05, 0.97, text, va='top', ha='left', family='monospace', fontsize=7)
        pdf.savefig(fig)
        for fn in figs.FIGURES.values():
            f = fn(a)
            if f is not None:
                pdf.savefig(f)
