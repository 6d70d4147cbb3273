"""The paper's per-minute MISC rules (motion_sickness.misc)."""

import json
import math

import pytest

from motion_sickness import misc
from motion_sickness.misc import MiscError, Rating, SeriesConfig

CFG = SeriesConfig(period_s=60.0, window_s=20.0, planned_duration_s=1500.0, stop_level=6)


def values(series):
    return [m.value for m in series]


def sources(series):
    return [m.source for m in series]


def test_regular_answers_give_one_value_per_minute_0_to_25():
    ratings = [(60.0 * k + 3.0, min(k // 5, 10)) for k in range(26)]
    s = misc.minute_series(ratings, end_s=1520.0, config=CFG)
    assert [m.minute for m in s] == list(range(26))
    assert values(s) == [k // 5 for k in range(26)]
    assert set(sources(s)) == {'prompt'}
    assert s[7].prompt_time_s == 420.0 and s[7].rating_time_s == 423.0


def test_missed_prompt_takes_the_last_rating_before_it():
    ratings = [(2.0, 0), (62.0, 1), (182.0, 2)]   # prompt 2 (120 s) not answered
    s = misc.minute_series(ratings, end_s=200.0,
                           config=SeriesConfig(planned_duration_s=180.0))
    assert values(s) == [0, 1, 1, 2]
    assert sources(s) == ['prompt', 'prompt', 'carried', 'prompt']
    assert s[2].rating_time_s == 62.0


def test_self_report_between_prompts_is_used_for_an_unanswered_minute():
    # answer 1 at minute 1, self-report 3 at 95 s, minute 2 unanswered, minute 3 unanswered
    ratings = [(1.0, 0), (61.0, 1), (95.0, 3)]
    s = misc.minute_series(ratings, end_s=200.0, config=SeriesConfig(planned_duration_s=180.0))
    assert values(s) == [0, 1, 3, 3]
    assert sources(s) == ['prompt', 'prompt', 'self_report', 'carried']


def test_answer_wins_over_earlier_self_report_but_max_counts_the_self_report():
    ratings = [(1.0, 0), (61.0, 1), (95.0, 4), (121.0, 2)]
    s = misc.minute_series(ratings, end_s=200.0, config=SeriesConfig(planned_duration_s=180.0))
    assert values(s) == [0, 1, 2, 2]
    summary = misc.summarize(ratings, s, 200.0, misc.END_PLANNED_DURATION,
                             SeriesConfig(planned_duration_s=180.0))
    assert summary.misc_max == 4 and summary.time_to_misc_max_s == 95.0
    assert summary.series_max == 2 and summary.minute_of_series_max == 2


def test_last_rating_in_the_window_is_the_answer_correction():
    ratings = [(1.0, 0), (61.0, 5), (66.0, 3)]
    s = misc.minute_series(ratings, end_s=100.0, config=SeriesConfig(planned_duration_s=60.0))
    assert values(s) == [0, 3]
    assert s[1].rating_time_s == 66.0


def test_rating_after_the_window_belongs_to_the_next_minute_as_self_report():
    ratings = [(1.0, 0), (81.0, 2)]       # 21 s after prompt 1: outside the 20 s window
    s = misc.minute_series(ratings, end_s=130.0, config=SeriesConfig(planned_duration_s=120.0))
    assert values(s) == [0, 0, 2]
    assert sources(s) == ['prompt', 'carried', 'self_report']


def test_window_edges_are_inclusive():
    cfg = SeriesConfig(planned_duration_s=60.0)
    s = misc.minute_series([(0.0, 1), (80.0, 2)], end_s=90.0, config=cfg)
    assert sources(s) == ['prompt', 'prompt']


def test_minute_zero_without_rating_is_missing_not_invented():
    s = misc.minute_series([(30.0, 1)], end_s=130.0, config=SeriesConfig(planned_duration_s=120.0))
    assert values(s) == [None, 1, 1]
    assert sources(s) == ['missing', 'self_report', 'carried']
    assert math.isnan(misc.series_values(s)[0]) and misc.series_values(s)[1:] == [1.0, 1.0]


def test_misc6_at_minute_11_fills_the_rest_with_6():
    ratings = [(60.0 * k + 4.0, k // 2) for k in range(11)] + [(664.0, 6)]
    s = misc.minute_series(ratings, end_s=664.0, config=CFG)
    assert len(s) == 26
    assert values(s)[:11] == [k // 2 for k in range(11)]
    assert values(s)[11:] == [6] * 15
    assert sources(s)[11] == 'prompt' and set(sources(s)[12:]) == {'filled'}
    summary = misc.summarize(ratings, s, 664.0, misc.END_STOP_LEVEL, CFG, ndrt_count=7)
    assert summary.misc_max == 6 and summary.time_to_misc_max_s == 664.0
    assert summary.minute_of_series_max == 11
    assert summary.outcome == 'terminated' and summary.terminated
    assert summary.reached_stop_level
    assert summary.n_prompts == 12 and summary.n_prompts_answered == 12
    d = summary.to_dict()
    assert json.loads(json.dumps(d))['ndrt_count'] == 7 and d['terminated'] is True


def test_stop_between_prompts_fills_with_last_rating():
    ratings = [(2.0, 0), (62.0, 2), (122.0, 3)]
    s = misc.minute_series(ratings, end_s=150.0, config=SeriesConfig(planned_duration_s=300.0))
    assert values(s) == [0, 2, 3, 3, 3, 3]
    assert sources(s) == ['prompt'] * 3 + ['filled'] * 3
    summary = misc.summarize(ratings, s, 150.0, misc.END_STOP_KEY,
                             SeriesConfig(planned_duration_s=300.0))
    assert summary.outcome == 'terminated' and not summary.reached_stop_level
    assert summary.n_prompts == 3


def test_run_without_ratings_is_all_missing():
    s = misc.minute_series([], end_s=30.0, config=SeriesConfig(planned_duration_s=120.0))
    assert sources(s) == ['missing'] * 3
    summary = misc.summarize([], s, 30.0, misc.END_SHUTDOWN)
    assert summary.misc_max is None and summary.series_max is None
    assert summary.outcome == 'incomplete'


def test_run_longer_than_planned_keeps_its_extra_prompts():
    ratings = [(60.0 * k + 1, 1) for k in range(5)]
    s = misc.minute_series(ratings, end_s=250.0, config=SeriesConfig(planned_duration_s=120.0))
    assert len(s) == 5 and set(sources(s)) == {'prompt'}


def test_issued_prompt_times_are_used_and_late_prompts_share_a_time():
    # prompts 2 and 3 issued together at 190 s after a stall; one answer at 192 s.
    ratings = [(1.0, 0), (61.0, 1), (192.0, 2)]
    s = misc.minute_series(ratings, end_s=240.0, config=SeriesConfig(planned_duration_s=240.0),
                           prompt_times=[0.0, 60.0, 190.0, 190.0, 240.0])
    assert values(s) == [0, 1, 1, 2, 2]
    assert sources(s) == ['prompt', 'prompt', 'carried', 'prompt', 'carried']


def test_unsorted_input_and_rating_objects():
    ratings = [Rating(61.0, 2, 'keypad'), Rating(1.0, 1, 'keyboard')]
    s = misc.minute_series(ratings, end_s=70.0, config=SeriesConfig(planned_duration_s=60.0))
    assert values(s) == [1, 2]


def test_rating_from_msg_dict_and_object():
    r = Rating.from_msg({'value': 3, 'run_time_s': 12.5, 'header': {'frame_id': 'keypad'}})
    assert r == Rating(12.5, 3, 'keypad')

    class Msg:
        value = 4
        run_time_s = 1.0
        header = type('H', (), {'frame_id': 'service'})()
    assert Rating.from_msg(Msg()) == Rating(1.0, 4, 'service')


@pytest.mark.parametrize('bad', [-1, 11, 3.5, True, 'x', None])
def test_bad_rating_value_is_refused_with_the_value(bad):
    with pytest.raises(MiscError, match='expected an integer 0-10'):
        Rating(1.0, bad)


@pytest.mark.parametrize('bad', [-0.1, math.nan, math.inf])
def test_bad_rating_time_is_refused(bad):
    with pytest.raises(MiscError, match='run time'):
        Rating(bad, 1)


def test_rating_after_end_is_refused():
    with pytest.raises(MiscError, match='after the end of the run'):
        misc.minute_series([(100.0, 2)], end_s=50.0)


def test_decreasing_prompt_times_are_refused():
    with pytest.raises(MiscError, match='must not decrease'):
        misc.minute_series([], end_s=200.0, prompt_times=[0.0, 60.0, 50.0])


@pytest.mark.parametrize('kwargs, match', [
    ({'window_s': 60.0}, 'window_s'),
    ({'window_s': 0.0}, 'window_s'),
    ({'period_s': 0.5}, 'period_s'),
    ({'planned_duration_s': -1.0}, 'planned_duration_s'),
    ({'stop_level': 11}, 'stop_level'),
    ({'stop_level': 0}, 'stop_level'),
])
def test_bad_config_is_refused(kwargs, match):
    with pytest.raises(MiscError, match=match):
        SeriesConfig(**kwargs)


def test_the_config_checks_the_loggers_rows():
    with pytest.raises(MiscError, match=r'^period_s \(parameter prompt\.period_s\): expected >= '
                                        r'1, got 0\.5 \(range 1 to 3600\)$'):
        SeriesConfig(period_s=0.5)
    with pytest.raises(MiscError, match=r"^window_s .*: expected float, got '20'$"):
        SeriesConfig(window_s='20')
    with pytest.raises(MiscError, match=r'^stop_level \(parameter stop\.level\): expected >= 1'):
        SeriesConfig(stop_level=0)
    assert SeriesConfig(stop_level=6.0).stop_level == 6
    assert SeriesConfig(period_s=60).period_s == 60.0
    assert SeriesConfig(planned_duration_s=0).planned_duration_s == 0.0  # not known


def test_unknown_end_reason_is_refused():
    with pytest.raises(MiscError, match='end reason'):
        misc.summarize([], [], 0.0, 'tired')


def test_planned_minutes():
    assert SeriesConfig(planned_duration_s=1500.0).planned_minutes == 25
    assert SeriesConfig(planned_duration_s=1530.0).planned_minutes == 25
    assert SeriesConfig(planned_duration_s=59.0).planned_minutes == 0
