"""The report as one self-contained HTML page (figures embedded as base64 PNG).

The page links every figure and table to its CSV in the folder next to it, so the numbers behind
each result can be re-used directly.  Text is escaped; nothing is fetched from the network.
"""

from __future__ import annotations

import base64
from collections.abc import Callable, Sequence
import html
import math
from typing import Any

import pandas as pd

from road2track_core import PAIRED_CONDITIONS, Condition
from road2track_report.analysis import AXIS_UNIT, Analysis

CSS = """
body { font-family: 'DejaVu Sans', Arial, sans-serif; margin: 24px auto; max-width: 1100px;
       color: #222; line-height: 1.4; padding: 0 16px; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 2px solid #1f4e9c; padding-bottom: 2px;
     margin-top: 1.8em; }
h3 { font-size: 1.05em; margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 8px 0 12px; font-size: 0.86em; }
th, td { border: 1px solid #bbb; padding: 3px 7px; text-align: right; }
th { background: #e8edf5; }
td.text, th.text { text-align: left; }
td { white-space: nowrap; }
td.text { white-space: normal; }
tr.matched td { background: #f0f0f0; }
.summary { background: #f5f8fc; border: 1px solid #c6d3e6; padding: 8px 16px; }
.problems td { background: #fff6e5; }
.ok { color: #2a7a2a; }
.note { color: #7a4a00; }
figure { margin: 10px 0 18px; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #444; }
a.csv { font-size: 0.8em; margin-left: 6px; }
code { background: #f2f2f2; padding: 0 3px; }
"""


def fmt(value: Any, digits: int = 3) -> str:
    """Format a number for a table with ``digits`` significant digits ('' for NaN/None)."""
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, int):
        return str(value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return html.escape(str(value))
    if not math.isfinite(v):
        return ''
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    mag = math.floor(math.log10(abs(v)))
    if mag < -3 or mag >= 6:
        return f'{v:.{max(digits - 1, 0)}e}'
    return f'{v:.{max(digits - 1 - mag, 0)}f}'


def _finite(value: Any) -> float | None:
    """``value`` as a finite float, or None (not a number, NaN or infinite)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def fmt_p(p: Any) -> str:
    """Format a p-value the APA way for a table cell (``&lt; .001``, ``.530``)."""
    v = _finite(p)
    if v is None:
        return ''
    if v < 0.001:
        return '&lt; .001'
    return f'{v:.3f}'.lstrip('0') if v < 1 else '1'


def p_text(p: Any) -> str:
    """``p &lt; .001`` or ``p = .042`` for running text."""
    cell = fmt_p(p)
    if not cell:
        return 'p n/a'
    return f'p {cell}' if cell.startswith('&lt;') else f'p = {cell}'


def fmt_df(v: Any) -> str:
    """Degrees of freedom: an integer where whole, else one decimal."""
    x = _finite(v)
    if x is None:
        return ''
    return str(int(round(x))) if abs(x - round(x)) < 1e-9 else f'{x:.1f}'


def fmt_pct(v: Any) -> str:
    """Signed percentage with no decimals, '' for NaN."""
    x = _finite(v)
    return '' if x is None else f'{x:+.0f} %'


def table(df: pd.DataFrame, columns: Sequence[tuple[str, str, Callable[[Any], str] | None]],
          css_class: str = '', row_class: Callable[[pd.Series], str] | None = None) -> str:
    """An HTML table of ``df``: ``columns`` are (column, heading, formatter or None = text)."""
    head = ''.join(f'<th class="{"text" if f is None else ""}">{html.escape(h)}</th>'
                   for _, h, f in columns)
    body = []
    for _, row in df.iterrows():
        cells = []
        for col, _, f in columns:
            v = row.get(col)
            if f is None:
                cells.append(f'<td class="text">{html.escape("" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v))}</td>')  # noqa: E501
            else:
                cells.append(f'<td>{f(v)}</td>')
        cls = row_class(row) if row_class else ''
        body.append(f'<tr class="{cls}">' + ''.join(cells) + '</tr>')
    return (f'<table class="{css_class}"><thead><tr>{head}</tr></thead><tbody>'
            + ''.join(body) + '</tbody></table>')


def csv_link(name: str, folder: str) -> str:
    """Link to ``folder/name.csv``."""
    return (f'<a class="csv" href="{html.escape(folder)}/{html.escape(name)}.csv">'
            f'[{html.escape(name)}.csv]</a>')


def figure_html(name: str, png: bytes | None, caption: str, folder: str,
                csv_names: Sequence[str]) -> str:
    """An embedded figure with its caption and CSV links (or a note that it is missing)."""
    links = ''.join(csv_link(c, folder) for c in csv_names)
    if png is None:
        return f'<p class="note">Figure "{html.escape(name)}" not drawn: no data.</p>'
    data = base64.b64encode(png).decode()
    return (f'<figure id="fig-{html.escape(name)}"><img alt="{html.escape(caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(caption)}'
            f'{links}</figcaption></figure>')


_AXIS_NAME = {'x': 'MSDV<sub>x</sub>', 'y': 'MSDV<sub>y</sub>', 'z': 'MSDV<sub>z</sub>',
              'yaw': 'MSDV<sub>r</sub> (yaw)', 'roll': 'MSDV<sub>&phi;</sub> (roll)',
              'pitch': 'MSDV<sub>&theta;</sub> (pitch)'}


def msdv_table_html(df: pd.DataFrame, total_axes: Sequence[str], mean: bool,
                    filtered: bool = False) -> str:
    """The paper's MSDV table: rows per axis, columns generated / % / test-track / % / on-road.

    Rows of the axes the planner matches (x, y, yaw) are shaded as in the paper.  ``filtered``:
    the MSDV are of low-passed signals; each cell then shows the share of the unfiltered MSDV
    the filter kept.
    """
    def cell(row: pd.Series, cond: str) -> str:
        value = row[cond]
        if not (isinstance(value, float) and math.isfinite(value)):
            return '<td>x</td>'
        text = fmt(value)
        if mean and cond != 'generated':
            spread, count = row[f'{cond}_sd'], row[f'{cond}_n']
            text += f' &plusmn; {fmt(spread, 2)}' if math.isfinite(spread) else ''
            text += f' <small>(n={int(count)})</small>'
        kept = row.get(f'{cond}_kept_pct', math.nan)
        if filtered and isinstance(kept, float) and math.isfinite(kept):
            text += f' <small>(kept {kept:.0f} %)</small>'
        return f'<td>{text}</td>'

    head = ('<tr><th class="text"></th><th>Generated</th><th>%</th><th>Test-track</th>'
            '<th>%</th><th>On-road</th></tr>')
    rows = []
    for _, table_row in df.iterrows():
        axis = table_row['axis']
        if axis == 'total_all':
            name = 'MSDV<sub>total</sub> (all axes of the case)'
        elif axis == 'total':
            name = f'MSDV<sub>total</sub> ({", ".join(total_axes)})'
        else:
            name = _AXIS_NAME.get(axis, axis)
        unit = AXIS_UNIT.get(axis, 'm/s^1.5').replace('^1.5', '<sup>1.5</sup>')
        cls = 'matched' if axis in ('x', 'y', 'yaw') else ''
        rows.append(f'<tr class="{cls}"><td class="text">{name} [{unit}]</td>'
                    + cell(table_row, 'generated')
                    + f'<td>{fmt_pct(table_row["generated_pct"]) or "x"}</td>'
                    + cell(table_row, Condition.TEST_TRACK)
                    + f'<td>{fmt_pct(table_row["test-track_pct"]) or "x"}</td>'
                    + cell(table_row, Condition.ON_ROAD) + '</tr>')
    return f'<table><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


def page(title: str, sections: Sequence[tuple[str, str, str]], header_html: str) -> str:
    """The whole page: ``sections`` are (anchor, heading, body html)."""
    toc = ''.join(f'<li><a href="#{a}">{html.escape(h)}</a></li>' for a, h, _ in sections)
    body = ''.join(f'<h2 id="{a}">{html.escape(h)}</h2>{b}' for a, h, b in sections)
    return ('<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f'<title>{html.escape(title)}</title><style>{CSS}</style></head><body>'
            f'<h1>{html.escape(title)}</h1>{header_html}<ol>{toc}</ol>{body}</body></html>')


def summary_items(a: Analysis) -> list[str]:
    """One line per headline result (HTML), in the order of the paper's results."""
    out = []
    tm = a.table_mean
    tot = tm[tm.axis == 'total']
    if len(tot):
        r = tot.iloc[0]
        axes = ', '.join(a.settings.total_axes)
        out.append(f'MSDV<sub>total</sub> ({axes}), mean over complete '
                   f'runs: test-track {fmt(r[Condition.TEST_TRACK])}, '
                   f'on-road {fmt(r[Condition.ON_ROAD])} '
                   f'm/s<sup>1.5</sup> ({fmt_pct(r["test-track_pct"]) or "n/a"} on the track); '
                   f'generated {fmt(r["generated"])} ({fmt_pct(r["generated_pct"]) or "n/a"}).')
    for _, t in a.tests.iterrows():
        if t['test'] == 'Mann-Whitney U':
            out.append(f'{html.escape(t["variable"])}: Mann-Whitney U = {fmt(t["statistic"])}, '
                       f'{p_text(t["p"])}, r = {fmt(t["r_rank_biserial"], 2)} '
                       f'(n = {int(t["n_test_track"])} track, {int(t["n_on_road"])} road; '
                       f'means {fmt(t["mean_test_track"])} vs {fmt(t["mean_on_road"])}).')
    for _, r in a.anova.iterrows():
        gg = f', Greenhouse-Geisser {p_text(r["p_gg"])}' if math.isfinite(r['p_gg']) else ''
        out.append(f'rm-ANOVA MISC, {html.escape(r["effect"])}: F({fmt_df(r["df1"])}, '
                   f'{fmt_df(r["df2"])}) = {fmt(r["F"])}, {p_text(r["p"])}{gg}, '
                   f'partial &eta;<sup>2</sup> = {fmt(r["eta2_partial"], 2)}.')
    if a.misc_fit:
        f = a.misc_fit
        out.append(f'MISC<sub>max</sub> test-track = a &times; on-road: a = {fmt(f["a"])} '
                   f'(95 % CI {fmt(f["a_ci_low"])} to {fmt(f["a_ci_high"])}), adjusted '
                   f'R<sup>2</sup> = {fmt(f["r2_adj"], 2)}, {p_text(f["p"])}, '
                   f'n = {int(f["n"])}.')
    sp = a.speed_summary
    if len(sp):
        parts = [f'{c} {fmt(r["mean_speed_mps"])}'
                 + (f' &plusmn; {fmt(r["sd_mps"], 2)}' if math.isfinite(r['sd_mps']) else '')
                 for c, (_, r) in zip(sp.condition, sp.iterrows(), strict=True)
                 if r['n'] > 0]
        if parts:
            out.append('Mean speed [m/s]: ' + ', '.join(parts) + '.')
    mr = a.misc_runs
    if len(mr):
        stops = [f'{cond} {int(mr[(mr.condition == cond)].reached_stop_level.sum())} of '
                 f'{int((mr.condition == cond).sum())}' for cond in PAIRED_CONDITIONS]
        out.append(f'Runs reaching the MISC stop level ({a.settings.misc_stop_level}): '
                   + ', '.join(stops) + '.')
    for _, r in a.ndrt_summary.iterrows():
        if r['n'] > 0:
            out.append(f'NDRT count {r["condition"]}: mean {fmt(r["mean"])} (SD '
                       f'{fmt(r["sd"], 2)}, n = {int(r["n"])}).')
    return out
