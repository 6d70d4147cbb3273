"""The statistics the paper reports, with effect sizes.

- :func:`mann_whitney`: Mann-Whitney U (two-sided, scipy) with the rank-biserial correlation
  ``r = 1 - 2 U_b / (n_a n_b)`` (positive when ``a`` tends to be larger), as the paper uses for
  MSDV and MISC_max between conditions;
- :func:`wilcoxon_paired`: the Wilcoxon signed-rank test on participants with both conditions,
  with the matched-pairs rank-biserial correlation; the within-subject design makes it the
  paired companion of the paper's Mann-Whitney test;
- :func:`rm_anova`: repeated-measures ANOVA with two within factors (MISC ~ minute x
  condition) by pingouin, with Greenhouse-Geisser corrected p and partial eta squared
  (statsmodels ``AnovaRM`` as the fallback, without the correction);
- :func:`fit_through_origin`: the paper's fit ``y = a x`` of MISC_max on the track against
  on-road, by least squares through the origin (statsmodels OLS), with the slope's 95 %
  confidence interval and p, R^2 and adjusted R^2 (uncentred, as for any model without an
  intercept) and the centred R^2 for comparison;
- :func:`duplicate_counts`: how many participants share each (x, y) coordinate.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
import math
import warnings

import numpy as np

from road2track_report.errors import AnalysisError


def _finite(values: Sequence[float], what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise AnalysisError(f'{what}: expected a list of numbers, got shape {x.shape}')
    return x[np.isfinite(x)]


def mann_whitney(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """Two-sided Mann-Whitney U test of ``a`` against ``b`` (NaNs dropped).

    :returns: ``U`` (of ``a``), ``p``, ``n_a``, ``n_b``, ``median_a``, ``median_b``,
        ``r_rank_biserial`` (``2 U / (n_a n_b) - 1``: +1 when every ``a`` exceeds every ``b``).
        With fewer than two values on a side, the test values are NaN.
    """
    from scipy.stats import mannwhitneyu

    x, y = _finite(a, 'mann_whitney a'), _finite(b, 'mann_whitney b')
    out = {'n_a': float(x.size), 'n_b': float(y.size),
           'median_a': float(np.median(x)) if x.size else math.nan,
           'median_b': float(np.median(y)) if y.size else math.nan,
           'U': math.nan, 'p': math.nan, 'r_rank_biserial': math.nan}
    if x.size < 2 or y.size < 2:
        return out
    if np.ptp(np.concatenate([x, y])) == 0:
        out.update(U=x.size * y.size / 2.0, p=1.0, r_rank_biserial=0.0)
        return out
    res = mannwhitneyu(x, y, alternative='two-sided', method='auto')
    u = float(res.statistic)
    out.update(U=u, p=float(res.pvalue), r_rank_biserial=2.0 * u / (x.size * y.size) - 1.0)
    return out


def wilcoxon_paired(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """Two-sided Wilcoxon signed-rank test of paired ``a - b`` (pairs with a NaN dropped).

    :returns: ``W``, ``p``, ``n`` (pairs), ``n_nonzero`` (pairs that differ),
        ``median_difference``, ``r_rank_biserial`` (matched pairs: ``(R+ - R-) / (R+ + R-)``
        over the non-zero differences; +1 when every ``a`` exceeds its ``b``).
    :raises AnalysisError: ``a`` and ``b`` differ in length.
    """
    from scipy.stats import rankdata, wilcoxon

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise AnalysisError(f'wilcoxon_paired: {x.size} values against {y.size}; expected pairs')
    ok = np.isfinite(x) & np.isfinite(y)
    d = x[ok] - y[ok]
    nz = d[d != 0]
    out = {'n': float(d.size), 'n_nonzero': float(nz.size),
           'median_difference': float(np.median(d)) if d.size else math.nan,
           'W': math.nan, 'p': math.nan, 'r_rank_biserial': math.nan}
    if nz.size == 0:
        if d.size:
            out.update(p=1.0, r_rank_biserial=0.0, W=0.0)
        return out
    ranks = rankdata(np.abs(nz))
    r_plus, r_minus = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
    out['r_rank_biserial'] = (r_plus - r_minus) / (r_plus + r_minus)
    if nz.size < 2:
        return out
    res = wilcoxon(d, zero_method='wilcox', alternative='two-sided')
    out.update(W=float(res.statistic), p=float(res.pvalue))
    return out


def rm_anova(data, dv: str, within: Sequence[str], subject: str) -> list[dict[str, float | str]]:
    """Repeated-measures ANOVA of ``dv`` with the ``within`` factors (long-format DataFrame).

    Only subjects with a value in every cell are used (the design must be balanced).

    :returns: one row per effect: ``effect``, ``F``, ``df1``, ``df2``, ``p``, ``p_gg``
        (Greenhouse-Geisser, NaN where not computed), ``eps_gg``, ``eta2_partial``
        (``F df1 / (F df1 + df2)``), ``n_subjects``, ``library``.
    :raises AnalysisError: fewer than two complete subjects, or a factor with one level.
    """
    df, n_subjects = _balanced(data, dv, within, subject)
    if np.ptp(df[dv].to_numpy(dtype=float)) == 0:
        raise AnalysisError(f'rm_anova: {dv} is constant; nothing to test')
    try:
        return _rm_anova_pingouin(df, dv, within, subject, n_subjects)
    except Exception as e:  # noqa: BLE001 - any pingouin failure: statsmodels instead
        why = f' (pingouin failed: {type(e).__name__})'
    return _rm_anova_statsmodels(df, dv, within, subject, n_subjects, why)


def _balanced(data, dv: str, within: Sequence[str], subject: str):
    """``data``'s rows of the subjects with a value in every cell, and how many subjects.

    :raises AnalysisError: a factor with one level, or fewer than two such subjects.
    """
    df = data[[subject, *within, dv]].dropna()
    levels = [df[w].nunique() for w in within]
    if any(n < 2 for n in levels):
        raise AnalysisError(f'rm_anova: every factor needs two levels; got '
                            f'{dict(zip(within, levels, strict=True))}')
    cells = int(np.prod(levels))
    counts = df.groupby(subject)[dv].count()
    complete = counts[counts == cells].index
    df = df[df[subject].isin(complete)]
    if len(complete) < 2:
        raise AnalysisError(f'rm_anova: need two subjects with all {cells} cells, got '
                            f'{len(complete)}')
    return df, len(complete)


def _rm_anova_pingouin(df, dv: str, within: Sequence[str], subject: str,
                       n_subjects: int) -> list[dict[str, float | str]]:
    import pingouin as pg

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        res = pg.rm_anova(data=df, dv=dv, within=list(within), subject=subject,
                          detailed=True, effsize='np2')
    p_gg_col = next((c for c in ('p_GG_corr', 'p-GG-corr') if c in res.columns), None)
    p_col = next(c for c in ('p_unc', 'p-unc') if c in res.columns)
    rows: list[dict[str, float | str]] = []
    for _, r in res.iterrows():
        f, d1, d2 = float(r['F']), float(r['ddof1']), float(r['ddof2'])
        rows.append({'effect': str(r['Source']).replace(' * ', ' x '), 'F': f,
                     'df1': d1, 'df2': d2, 'p': float(r[p_col]),
                     'p_gg': float(r[p_gg_col]) if p_gg_col else math.nan,
                     'eps_gg': float(r['eps']) if 'eps' in res.columns else math.nan,
                     'eta2_partial': _np2(f, d1, d2), 'n_subjects': float(n_subjects),
                     'library': f'pingouin {pg.__version__}'})
    return rows


def _rm_anova_statsmodels(df, dv: str, within: Sequence[str], subject: str, n_subjects: int,
                          why: str) -> list[dict[str, float | str]]:
    import pandas as pd
    import statsmodels
    from statsmodels.stats.anova import AnovaRM

    table = AnovaRM(pd.DataFrame(df), dv, subject, within=list(within)).fit().anova_table
    rows: list[dict[str, float | str]] = []
    for effect, r in table.iterrows():
        f, d1, d2 = float(r['F Value']), float(r['Num DF']), float(r['Den DF'])
        rows.append({'effect': str(effect).replace(':', ' x '), 'F': f, 'df1': d1, 'df2': d2,
                     'p': float(r['Pr > F']), 'p_gg': math.nan, 'eps_gg': math.nan,
                     'eta2_partial': _np2(f, d1, d2), 'n_subjects': float(n_subjects),
                     'library': f'statsmodels {statsmodels.__version__} AnovaRM{why}'})
    return rows


def _np2(f: float, d1: float, d2: float) -> float:
    den = f * d1 + d2
    return f * d1 / den if math.isfinite(f) and den > 0 else math.nan


def fit_through_origin(x: Sequence[float], y: Sequence[float]) -> dict[str, float]:
    """Least-squares fit ``y = a x`` (pairs with a NaN dropped).

    :returns: ``a``, ``a_se``, ``a_ci_low``, ``a_ci_high`` (95 %), ``p`` (slope = 0),
        ``r2`` and ``r2_adj`` (uncentred, statsmodels' values for a model without intercept),
        ``r2_centered`` (``1 - SSE / sum((y - mean y)^2)``, can be negative), ``n``.
    :raises AnalysisError: fewer than two pairs, or every ``x`` is zero.
    """
    import statsmodels.api as sm

    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xa.shape != ya.shape:
        raise AnalysisError(f'fit_through_origin: {xa.size} x values against {ya.size} y')
    ok = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[ok], ya[ok]
    if xa.size < 2:
        raise AnalysisError(f'fit_through_origin: need two pairs, got {xa.size}')
    if not np.any(xa != 0):
        raise AnalysisError('fit_through_origin: every x is 0; the slope is undefined')
    res = sm.OLS(ya, xa[:, None]).fit()
    a = float(res.params[0])
    lo, hi = (float(v) for v in res.conf_int(0.05)[0])
    sse = float(np.sum((ya - a * xa) ** 2))
    sst = float(np.sum((ya - ya.mean()) ** 2))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        p = float(res.pvalues[0])
        se = float(res.bse[0])
    return {'a': a, 'a_se': se, 'a_ci_low': lo, 'a_ci_high': hi, 'p': p,
            'r2': float(res.rsquared), 'r2_adj': float(res.rsquared_adj),
            'r2_centered': 1.0 - sse / sst if sst > 0 else math.nan, 'n': float(xa.size)}


def duplicate_counts(x: Sequence[float], y: Sequence[float]) -> list[tuple[float, float, int]]:
    """Return ``(x, y, count)`` for every distinct coordinate, most frequent first."""
    pairs = Counter((float(a), float(b)) for a, b in zip(x, y, strict=True)
                    if math.isfinite(a) and math.isfinite(b))
    return sorted(((a, b, n) for (a, b), n in pairs.items()), key=lambda r: (-r[2], r[0], r[1]))


def describe(values: Sequence[float]) -> dict[str, float]:
    """``n``, ``mean``, ``sd`` (ddof 1), ``median``, ``min``, ``max`` of the finite values."""
    x = _finite(values, 'describe')
    if x.size == 0:
        return {'n': 0.0, 'mean': math.nan, 'sd': math.nan, 'median': math.nan,
                'min': math.nan, 'max': math.nan}
    return {'n': float(x.size), 'mean': float(x.mean()),
            'sd': float(x.std(ddof=1)) if x.size > 1 else math.nan,
            'median': float(np.median(x)), 'min': float(x.min()), 'max': float(x.max())}


def percent_difference(value: float, reference: float) -> float:
    """``100 (value - reference) / reference``; NaN where the reference is 0 or missing."""
    if not (math.isfinite(value) and math.isfinite(reference)) or reference == 0:
        return math.nan
    return 100.0 * (value - reference) / reference
