import math

import numpy as np
import pandas as pd
import pytest

from road2track_report import AnalysisError, stats


def test_mann_whitney_rank_biserial_by_hand():
    # a > b in 3 of the 9 pairs: U_a = 3, r = 2 * 3 / 9 - 1 = -1/3.
    res = stats.mann_whitney([1, 3, 5], [2, 4, 6])
    assert res['U'] == 3.0
    assert res['r_rank_biserial'] == pytest.approx(-1 / 3)
    assert res['n_a'] == 3 and res['n_b'] == 3
    assert res['p'] == pytest.approx(0.7, abs=1e-9)  # exact: 14 of 20 arrangements as extreme
    separated = stats.mann_whitney([10, 11, 12, 13], [1, 2, 3, 4])
    assert separated['r_rank_biserial'] == 1.0
    assert separated['p'] == pytest.approx(2 / 70)  # two-sided exact, C(8, 4) = 70


def test_mann_whitney_small_and_constant_samples():
    assert math.isnan(stats.mann_whitney([1.0], [2.0, 3.0])['p'])
    same = stats.mann_whitney([2, 2, 2], [2, 2])
    assert same['p'] == 1.0 and same['r_rank_biserial'] == 0.0
    with_nan = stats.mann_whitney([1, np.nan, 3], [2, 4])
    assert with_nan['n_a'] == 2


def test_wilcoxon_paired_matched_rank_biserial():
    # Differences 1, 2, -3, 4: ranks 1, 2, 3, 4; R+ = 7, R- = 3, r = 4 / 10.
    res = stats.wilcoxon_paired([2, 4, 0, 9], [1, 2, 3, 5])
    assert res['r_rank_biserial'] == pytest.approx(0.4)
    assert res['n'] == 4 and res['W'] == 3.0
    none = stats.wilcoxon_paired([1, 2], [1, 2])
    assert none['p'] == 1.0 and none['n_nonzero'] == 0
    with pytest.raises(AnalysisError, match='pairs'):
        stats.wilcoxon_paired([1, 2, 3], [1, 2])


def test_fit_through_origin_by_hand():
    x, y = [1.0, 2.0, 3.0], [2.0, 3.0, 7.0]
    res = stats.fit_through_origin(x, y)
    a = 29.0 / 14.0  # sum xy / sum x^2
    assert res['a'] == pytest.approx(a)
    sse = sum((yi - a * xi) ** 2 for xi, yi in zip(x, y, strict=True))
    r2 = 1 - sse / sum(v * v for v in y)  # uncentred: no intercept
    assert res['r2'] == pytest.approx(r2)
    assert res['r2_adj'] == pytest.approx(1 - (1 - r2) * 3 / 2)
    assert res['r2_centered'] == pytest.approx(1 - sse / sum((v - 4.0) ** 2 for v in y))
    assert res['a_ci_low'] < a < res['a_ci_high']
    assert res['n'] == 3
    exact = stats.fit_through_origin([1, 2, 3, 4], [2, 4, 6, 8.0001])
    assert exact['a'] == pytest.approx(2.0, abs=1e-4) and exact['p'] < 1e-6


def test_fit_through_origin_refuses_degenerate_input():
    with pytest.raises(AnalysisError, match='every x is 0'):
        stats.fit_through_origin([0, 0, 0], [1, 2, 3])
    with pytest.raises(AnalysisError, match='two pairs'):
        stats.fit_through_origin([1, np.nan], [1, 2])


def test_duplicate_counts():
    out = stats.duplicate_counts([0, 0, 6, 6, 6, 1, 2], [0, 0, 6, 6, 6, 1, 3])
    assert out[0] == (6.0, 6.0, 3)
    assert out[1] == (0.0, 0.0, 2)
    assert sum(n for *_, n in out) == 7


def _misc_frame(time_effect: float, cond_effect: float, n: int = 10, seed: int = 3,
                minutes: int = 6):
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n):
        base = rng.normal(0, 0.7)
        for cond in ('on-road', 'test-track'):
            for m in range(minutes):
                rows.append((f'P{s}', cond, m, base + time_effect * m
                             + (cond_effect if cond == 'on-road' else 0.0)
                             + rng.normal(0, 0.4)))
    return pd.DataFrame(rows, columns=['participant', 'condition', 'minute', 'misc'])


def test_rm_anova_finds_time_not_condition():
    rows = stats.rm_anova(_misc_frame(0.5, 0.0), 'misc', ['minute', 'condition'],
                          'participant')
    by = {r['effect']: r for r in rows}
    assert set(by) == {'minute', 'condition', 'minute x condition'}
    assert by['minute']['p'] < 1e-6
    assert by['condition']['p'] > 0.05
    assert by['minute']['df1'] == 5 and by['minute']['df2'] == 45
    f, d1, d2 = by['minute']['F'], by['minute']['df1'], by['minute']['df2']
    assert by['minute']['eta2_partial'] == pytest.approx(f * d1 / (f * d1 + d2))
    assert by['minute']['n_subjects'] == 10


def test_rm_anova_finds_a_condition_effect_and_drops_incomplete_subjects():
    df = _misc_frame(0.3, 1.0)
    df = df[~((df.participant == 'P0') & (df.minute == 3) & (df.condition == 'on-road'))]
    rows = stats.rm_anova(df, 'misc', ['minute', 'condition'], 'participant')
    by = {r['effect']: r for r in rows}
    assert by['condition']['p'] < 0.001
    assert by['condition']['n_subjects'] == 9


def test_rm_anova_refuses_constant_or_single_level_data():
    df = _misc_frame(0.0, 0.0).assign(misc=2.0)
    with pytest.raises(AnalysisError, match='constant'):
        stats.rm_anova(df, 'misc', ['minute', 'condition'], 'participant')
    one = _misc_frame(0.5, 0.0)
    one = one[one.condition == 'on-road']
    with pytest.raises(AnalysisError, match='two levels'):
        stats.rm_anova(one, 'misc', ['minute', 'condition'], 'participant')


def test_describe_and_percent_difference():
    d = stats.describe([1.0, 2.0, 3.0, np.nan])
    assert d == {'n': 3.0, 'mean': 2.0, 'sd': 1.0, 'median': 2.0, 'min': 1.0, 'max': 3.0}
    assert stats.percent_difference(88.0, 100.0) == pytest.approx(-12.0)
    assert math.isnan(stats.percent_difference(1.0, 0.0))


def test_rm_anova_falls_back_to_statsmodels_where_pingouin_cannot(monkeypatch):
    # Two subjects, three minutes: pingouin 0.7's sphericity test divides by zero here, while
    # 0.5.5 (the vehicle PC's, requirements/vehicle-pc.txt) computes it; so pingouin is made to
    # raise as 0.7 does, and both versions test the fallback.
    pg = pytest.importorskip('pingouin')
    df = _misc_frame(0.5, 0.0, n=2, minutes=3)
    real = {r['effect']: r for r in stats.rm_anova(df, 'misc', ['minute', 'condition'],
                                                   'participant')}

    def divides_by_zero(*args, **kwargs):
        raise ZeroDivisionError('float division by zero')

    monkeypatch.setattr(pg, 'rm_anova', divides_by_zero)
    rows = stats.rm_anova(df, 'misc', ['minute', 'condition'], 'participant')
    by = {r['effect']: r for r in rows}
    assert by['minute']['library'].startswith('statsmodels')
    assert 'pingouin failed' in by['minute']['library']
    assert by['minute']['df1'] == 2 and by['minute']['df2'] == 2
    assert math.isnan(by['minute']['p_gg'])
    assert 0 < by['minute']['eta2_partial'] < 1
    # whichever library computed it unpatched, the uncorrected F test is the same
    assert real['minute']['F'] == pytest.approx(by['minute']['F'], rel=1e-9)
    assert real['minute']['p'] == pytest.approx(by['minute']['p'], rel=1e-9)
