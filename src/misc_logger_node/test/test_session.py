"""Scripted MISC sessions on a fake clock: series, summaries, bad input, clock trouble."""

import csv
import json

import pytest

from misc_logger_node.output import RunRecorder, rebuild_from_events
from misc_logger_node.session import (
    LOGGER_PARAMS,
    SESSION_PARAMS,
    ConfigError,
    FakeClock,
    LoggerSettings,
    MiscSession,
    SessionMeta,
)

META = SessionMeta('P07', 'test-track', 1, 1500.0, run_id='P07-s1-test')


class Script:
    """Run a session tick by tick (0.05 s steps near actions, 1 s otherwise)."""

    def __init__(self, meta=META, settings=None, sinks=()):
        self.clock = FakeClock()
        self.events = []
        self.session = MiscSession(meta, settings or LoggerSettings(), self.clock,
                                   sinks=[self.events.append, *sinks])

    def t(self):
        return self.session.run_time()

    def until(self, t_run, step=1.0):
        while self.session.running and self.t() < t_run - 1e-9:
            self.clock.advance(min(step, t_run - self.t()))
            self.session.tick()

    def keys(self, t_run, text):
        self.until(t_run)
        for ch in text:
            self.session.key(ch)
            self.clock.advance(0.4)      # a human's key rate
            self.session.tick()

    def kinds(self, kind):
        return [e for e in self.events if e.kind == kind]

    def notices(self):
        return [e.text for e in self.kinds('notice')]

    def end(self):
        return self.session.end_event


def answered(script, minutes_values, delay=4.0):
    for k, v in minutes_values:
        script.keys(60.0 * k + delay, 't' if v == 10 else str(v))


def test_regular_answers_for_a_whole_ride_complete_the_run():
    s = Script()
    s.session.start()
    answered(s, [(k, min(k // 5, 5)) for k in range(26)])
    s.until(1600.0)
    end = s.end()
    assert end is not None and end.end_reason == 'planned_duration'
    assert end.run_time_s == pytest.approx(1520.0, abs=1.0)
    assert [m.value for m in end.series] == [min(k // 5, 5) for k in range(26)]
    assert {m.source for m in end.series} == {'prompt'}
    assert [e.minute for e in s.kinds('prompt')] == list(range(26))
    assert {e.role for e in s.kinds('rating')} == {'prompt'}
    assert end.summary.outcome == 'completed' and end.summary.misc_max == 5
    assert end.summary.time_to_misc_max_s == pytest.approx(25 * 60 + 4.0)
    assert not s.kinds('abort')


def test_missed_prompts_carry_the_last_rating():
    s = Script()
    s.session.start()
    answered(s, [(0, 0), (1, 1), (4, 2)])     # prompts 2 and 3 missed
    s.until(290.0)
    s.session.shutdown()
    series = s.end().series
    assert [m.value for m in series[:5]] == [0, 1, 1, 1, 2]
    assert [m.source for m in series[:5]] == ['prompt', 'prompt', 'carried', 'carried',
                                              'prompt']
    assert s.end().summary.outcome == 'incomplete'
    assert s.end().summary.n_prompts == 5 and s.end().summary.n_prompts_answered == 3


def test_self_reports_between_prompts():
    s = Script()
    s.session.start()
    answered(s, [(0, 0), (1, 1)])
    s.keys(100.0, '3')                         # self-report in minute 1
    s.until(185.0)                             # prompts 2 and 3 not answered
    s.keys(205.0, '2')                         # self-report in minute 3
    s.session.shutdown()
    ratings = s.kinds('rating')
    assert [(r.value, r.role, r.minute) for r in ratings] == [
        (0, 'prompt', 0), (1, 'prompt', 1), (3, 'self_report', 1), (2, 'self_report', 3)]
    series = s.end().series
    assert [m.value for m in series[:4]] == [0, 1, 3, 3]
    assert [m.source for m in series[:4]] == ['prompt', 'prompt', 'self_report', 'carried']
    assert [m.value for m in series[4:]] == [2] * 22          # filled after the end
    assert s.end().summary.misc_max == 3


def test_misc6_at_minute_11_aborts_and_fills_with_6():
    s = Script()
    s.session.start()
    answered(s, [(k, k // 2) for k in range(11)] + [(11, 6)])
    end = s.end()
    assert end is not None and end.end_reason == 'misc_stop_level'
    aborts = s.kinds('abort')
    assert len(aborts) == 1 and aborts[0].source == 'misc'
    assert '6' in aborts[0].text
    assert [m.value for m in end.series] == [k // 2 for k in range(11)] + [6] * 15
    assert end.summary.outcome == 'terminated' and end.summary.time_to_misc_max_s == \
        pytest.approx(664.0)
    # nothing after the end: no further prompt, later keys refused with a message
    n_prompts = len(s.kinds('prompt'))
    s.clock.advance(120.0)
    s.session.tick()
    s.session.key('2')
    s.clock.advance(0.2)
    s.session.tick()
    assert len(s.kinds('prompt')) == n_prompts == 12
    assert len(s.kinds('rating')) == 12
    assert any('MISC 2 from keyboard not logged: the run has ended' in t for t in s.notices())
    s.session.submit(3, 'keypad')
    assert any('not logged: the run has ended' in t for t in s.notices())


def test_stop_key_pressed_twice_stops_once_pressed_once_only_arms():
    s = Script()
    s.session.start()
    answered(s, [(0, 1), (1, 2)])
    s.keys(90.0, 's')
    assert s.session.running and s.session.stop_armed
    assert any('press s again' in t for t in s.notices())
    s.until(95.0)                               # confirmation window (3 s) has passed
    assert not s.session.stop_armed
    s.keys(130.0, 'ss')
    end = s.end()
    assert end.end_reason == 'stop_key' and end.summary.outcome == 'terminated'
    assert [a.source for a in s.kinds('abort')] == ['stop_key']
    assert [m.value for m in end.series] == [1, 2, 2] + [2] * 23
    assert end.series[3].source == 'filled'


def test_stop_key_bounce_does_not_confirm():
    s = Script()
    s.session.start()
    s.until(10.0)
    s.session.key('s')
    s.clock.advance(0.05)
    s.session.key('s')                          # bounce, not a confirmation
    assert s.session.running
    assert any('key bounce' in t for t in s.notices())
    s.clock.advance(0.5)
    s.session.key('s')
    assert s.end().end_reason == 'stop_key'


def test_late_ndrt_events_are_counted_until_the_end():
    s = Script()
    s.session.start()
    for k in range(16):
        s.keys(90.0 * k + 30.0, 'n')
    s.keys(1510.0, ' ')                         # last event in the final prompt's window
    s.until(1600.0)
    assert s.end().summary.ndrt_count == 17
    assert [e.count for e in s.kinds('ndrt')] == list(range(1, 18))
    s.session.key('n')
    assert any('NDRT event from keyboard not counted' in t for t in s.notices())


def test_key_bounce_and_two_keys_at_once():
    s = Script()
    s.session.start()
    s.until(3.0)
    s.session.key('3')
    s.clock.advance(0.03)
    s.session.key('3')                          # bounce
    s.clock.advance(0.2)
    s.session.tick()
    assert [r.value for r in s.kinds('rating')] == [3]
    s.clock.advance(1.0)
    s.session.key('4')
    s.clock.advance(0.02)
    s.session.key('5')                          # two keys at once
    s.clock.advance(0.01)
    s.session.key('6')                          # still the same burst
    s.clock.advance(0.5)
    s.session.tick()
    assert [r.value for r in s.kinds('rating')] == [3]
    text = ' | '.join(s.notices())
    assert 'key bounce' in text and "two keys at once ('4' and '5')" in text
    assert 'part of several keys at once' in text
    assert s.session.running                    # the '6' of the chord did not stop the run
    s.session.key('4')
    s.clock.advance(0.2)
    s.session.tick()
    assert [r.value for r in s.kinds('rating')] == [3, 4]


def test_key_pressed_before_a_prompt_is_a_self_report_even_if_taken_after_it():
    s = Script()
    s.session.start()
    s.until(59.97, step=0.01)
    s.session.key('2')
    s.clock.advance(0.05)
    s.session.tick()                             # prompt 1 issued, key still pending
    s.clock.advance(0.05)
    s.session.tick()
    r = s.kinds('rating')[0]
    assert r.role == 'self_report' and r.minute == 0
    assert r.run_time_s == pytest.approx(59.97)


def test_ten_key_and_unknown_keys():
    s = Script()
    s.session.start()
    s.keys(5.0, 'x')
    assert any("key 'x' is not a command" in t for t in s.notices())
    assert not s.kinds('rating')
    s.keys(6.0, 't')
    assert [r.value for r in s.kinds('rating')] == [10]
    assert s.end().end_reason == 'misc_stop_level'


@pytest.mark.parametrize('value', [11, -1, 2.5, 'high', None])
def test_service_rating_outside_0_10_is_refused_visibly(value):
    s = Script()
    s.session.start()
    ok, msg = s.session.submit(value, 'service')
    assert not ok and 'expected an integer 0-10' in msg
    assert msg in s.notices()
    assert not s.kinds('rating') and s.session.running


def test_keypad_duplicate_is_a_bounce_service_is_not():
    s = Script()
    s.session.start()
    s.until(2.0)
    assert s.session.submit(2, 'keypad')[0]
    s.clock.advance(0.05)
    ok, msg = s.session.submit(2, 'keypad')
    assert not ok and 'bounce' in msg
    assert s.session.submit(2, 'service')[0]
    assert [(r.value, r.channel) for r in s.kinds('rating')] == [(2, 'keypad'), (2, 'service')]


def test_rating_before_start_is_refused_with_a_message():
    s = Script()
    ok, msg = s.session.submit(1, 'service')
    assert not ok and 'has not started' in msg


def test_wall_clock_jump_is_reported_and_does_not_move_prompts():
    s = Script()
    s.session.start()
    s.until(30.0)
    s.clock.jump_wall(-3600.0)                  # daylight saving / manual clock set
    s.until(130.0)
    assert any('wall clock jumped by -3600.0 s' in t for t in s.notices())
    assert [round(e.run_time_s) for e in s.kinds('prompt')] == [0, 60, 120]


def test_stall_issues_missed_prompts_late_and_reports_it():
    s = Script()
    s.session.start()
    answered(s, [(0, 1)])
    s.clock.advance(200.0)                      # suspended for 200 s
    s.session.tick()
    prompts = s.kinds('prompt')
    assert [e.minute for e in prompts] == [0, 1, 2, 3]
    assert prompts[1].late_s == pytest.approx(144.0, abs=0.5)
    text = ' | '.join(s.notices())
    assert 'no update for 200.0 s' in text and 'issued' in text and 'late' in text
    s.keys(206.0, '2')
    s.session.shutdown()
    series = s.end().series
    assert [m.value for m in series[:4]] == [1, 1, 1, 2]
    assert [m.source for m in series[:4]] == ['prompt', 'carried', 'carried', 'prompt']


def test_monotonic_clock_going_back_is_held_and_reported():
    s = Script()
    s.session.start()
    s.until(10.0)
    s.clock.step_monotonic(-5.0)
    s.session.tick()
    assert s.t() == pytest.approx(10.0)
    assert any('monotonic clock went back by 5.000 s' in t for t in s.notices())


def test_external_abort_ends_the_run_without_republishing():
    s = Script()
    s.session.start()
    answered(s, [(0, 2)])
    assert s.session.external_abort('can_bridge', 'vehicle bus lost')
    assert not s.kinds('abort') and len(s.kinds('external_abort')) == 1
    assert s.end().end_reason == 'abort' and s.end().summary.outcome == 'terminated'


def test_an_hour_long_session_runs_fast():
    meta = SessionMeta('P101', 'on-road', 2, 3600.0, run_id='hour')
    s = Script(meta)
    s.session.start()
    answered(s, [(k, min(k // 10, 5)) for k in range(0, 61, 2)])
    s.until(3700.0)
    series = s.end().series
    assert len(series) == 61 and s.end().end_reason == 'planned_duration'
    assert [m.source for m in series[:3]] == ['prompt', 'carried', 'prompt']


@pytest.mark.parametrize('kwargs, match', [
    ({'participant_id': 'p7'}, 'participant id: expected the format'),
    ({'participant_id': 'P1234'}, 'participant id'),
    ({'condition': 'track'}, 'condition: expected one of'),
    ({'session_number': 0}, r'session_number .*>= 1'),
    ({'planned_duration_s': 0.0}, r'planned_duration_s .*1 to 86400'),
    ({'run_id': 'a/b'}, 'run id'),
    ({'participant_id_pattern': '('}, 'not a regular expression'),
])
def test_bad_session_metadata_is_refused(kwargs, match):
    base = dict(participant_id='P07', condition='on-road', session_number=1,
                planned_duration_s=1500.0)
    base.update(kwargs)
    with pytest.raises(ConfigError, match=match):
        SessionMeta(**base)


def test_custom_participant_pattern():
    assert SessionMeta('S-0042', 'on-road', 1, 60.0, participant_id_pattern=r'S-\d{4}')


@pytest.mark.parametrize('kwargs, match', [
    ({'window_s': 60.0}, 'window_s'),
    ({'chord_s': 0.3}, 'chord_s'),
    ({'debounce_s': -1.0}, 'debounce_s'),
    ({'stop_level': 12}, 'stop_level'),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LoggerSettings(**kwargs)


def test_rows_defaults_are_the_settings_defaults():
    d = LoggerSettings()
    rows = [row for row in LOGGER_PARAMS if row.field is not None]
    assert len(rows) == len(LOGGER_PARAMS)
    for row in rows:
        assert getattr(d, row.field) == row.default, row.name
    assert {row.field for row in SESSION_PARAMS if row.field} == {'session_number',
                                                                   'planned_duration_s'}
    with pytest.raises(ConfigError, match=r'stall_threshold_s .*0\.1 to 3600'):
        LoggerSettings(stall_threshold_s=0.05)


def test_run_id_is_made_from_the_session_and_the_utc_start():
    meta = SessionMeta('P07', 'on-road', 2, 60.0).with_run_id(1_800_000_000.0)
    assert meta.run_id == 'P07-s2-on-road-20270115T080000Z'


def test_recorder_writes_incremental_log_and_atomic_results(tmp_path):
    rec = RunRecorder(tmp_path, LoggerSettings())
    rec.bind(META)
    s = Script(sinks=[rec])
    s.session.start()
    answered(s, [(0, 0), (1, 2)])
    s.keys(100.0, 'n')
    # before the end: the event log and ratings already hold everything entered
    log = [json.loads(x) for x in (tmp_path / 'P07-s1-test_events.jsonl').read_text().splitlines()]
    assert [e['kind'] for e in log if e['kind'] != 'notice'] == [
        'start', 'prompt', 'rating', 'prompt', 'rating', 'ndrt']
    assert log[0]['session']['participant_id'] == 'P07'
    rows = list(csv.DictReader(open(tmp_path / 'P07-s1-test_ratings.csv')))
    assert [(r['misc'], r['role'], r['participant_id']) for r in rows] == [
        ('0', 'prompt', 'P07'), ('2', 'prompt', 'P07')]
    assert not (tmp_path / 'P07-s1-test_misc.csv').exists()
    answered(s, [(2, 6)])
    rec.close()
    series = list(csv.DictReader(open(tmp_path / 'P07-s1-test_misc.csv')))
    assert len(series) == 26
    assert [r['misc'] for r in series[:4]] == ['0', '2', '6', '6']
    assert [r['source'] for r in series[:4]] == ['prompt', 'prompt', 'prompt', 'filled']
    assert series[0]['condition'] == 'test-track' and series[0]['session_number'] == '1'
    summ = list(csv.DictReader(open(tmp_path / 'P07-s1-test_summary.csv')))[0]
    assert summ['misc_max'] == '6' and summ['outcome'] == 'terminated'
    assert summ['ndrt_count'] == '1' and summ['terminated'] == 'true'
    doc = json.loads((tmp_path / 'P07-s1-test_summary.json').read_text())
    assert doc['summary']['time_to_misc_max_s'] == pytest.approx(124.0)
    assert doc['session']['run_id'] == 'P07-s1-test' and len(doc['series']) == 26
    assert not list(tmp_path.glob('.*tmp*'))
    # the event log alone gives the same result
    meta, _, series2, summary2 = rebuild_from_events(tmp_path / 'P07-s1-test_events.jsonl')
    assert meta.run_id == 'P07-s1-test'
    assert [m.value for m in series2] == [int(r['misc']) for r in series]
    assert summary2 == s.end().summary


def test_recorder_refuses_to_overwrite_a_run(tmp_path):
    rec = RunRecorder(tmp_path, LoggerSettings())
    rec.bind(META)
    rec.close()
    with pytest.raises(OSError, match='was used before'):
        RunRecorder(tmp_path, LoggerSettings()).bind(META)


def test_rebuild_after_a_crash_with_a_torn_last_line(tmp_path):
    rec = RunRecorder(tmp_path, LoggerSettings())
    rec.bind(META)
    s = Script(sinks=[rec])
    s.session.start()
    answered(s, [(0, 1), (1, 3)])
    s.until(130.0)
    rec.close()                                  # "crash": no end event
    path = tmp_path / 'P07-s1-test_events.jsonl'
    with open(path, 'a') as f:
        f.write('{"kind": "rat')
    _, _, series, summary = rebuild_from_events(path)
    assert summary.outcome == 'incomplete' and summary.end_reason == 'shutdown'
    assert [m.value for m in series[:3]] == [1, 3, 3] and len(series) == 26


def test_key_pressed_just_before_the_end_is_still_taken():
    s = Script(SessionMeta('P07', 'test-track', 1, 60.0, run_id='short'))
    s.session.start()
    s.until(79.96, step=0.01)              # the run completes at 80 s (last window)
    s.session.key('4')
    s.clock.advance(0.05)
    s.session.tick()                        # ends the run while the key is pending
    assert s.end() is not None
    assert [(r.value, r.role, r.minute) for r in s.kinds('rating')] == [(4, 'prompt', 1)]
    assert s.end().series[1].value == 4


def test_pending_key_is_taken_before_an_external_abort():
    s = Script()
    s.session.start()
    s.until(30.0)
    s.session.key('2')
    s.session.external_abort('can bridge', 'bus lost')
    assert [r.value for r in s.kinds('rating')] == [2]
    assert s.end().summary.misc_max == 2


@pytest.mark.parametrize('seed', range(12))
def test_every_key_press_is_taken_or_has_a_notice(seed):
    import random
    rng = random.Random(seed)
    s = Script(SessionMeta('P07', 'test-track', 1, 600.0, run_id=f'fuzz{seed}'))
    s.session.start()
    pressed = 0
    for _ in range(300):
        ch = rng.choice('0123455555ttn n')
        if ch in '5t' and rng.random() < 0.8:
            ch = rng.choice('0123')         # keep most runs going past the stop level
        s.session.key(ch)
        pressed += 1
        s.clock.advance(rng.choice([0.0, 0.01, 0.05, 0.1, 0.3, 1.0, 7.0]))
        s.session.tick()
    s.clock.advance(1.0)
    s.session.tick()
    s.session.shutdown()
    texts = s.notices()
    taken = sum(1 for e in s.events if e.kind in ('rating', 'ndrt') and e.channel == 'keyboard')
    one_key = sum(1 for t in texts if 'key bounce' in t or 'part of several keys' in t
                  or 'from keyboard not' in t)
    two_keys = sum(1 for t in texts if 'two keys at once' in t)
    assert pressed == taken + one_key + 2 * two_keys, (pressed, taken, one_key, two_keys)
    assert taken and one_key                        # not a vacuous count


def test_recorder_write_failure_does_not_stop_the_session(tmp_path):
    errors = []
    rec = RunRecorder(tmp_path, LoggerSettings(), on_error=errors.append)
    rec.bind(META)
    s = Script(sinks=[rec])
    s.session.start()
    answered(s, [(0, 1)])
    rec._events.close()                          # as if the disk went away
    answered(s, [(1, 2)])
    assert [r.value for r in s.kinds('rating')] == [1, 2]
    assert rec.errors >= 1 and 'writing the run files failed' in errors[0]
    assert 'rating event is only in the published messages' in ' '.join(errors)
    rec.close()
