"""The scripted participant, alone and driving a session through the submit path."""

import math

import pytest

from misc_logger_node.scripted import (
    PROFILE_PARAMS,
    PROFILES,
    ScriptedParticipant,
    ScriptError,
    SusceptibilityProfile,
)
from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta


def msdv_of(t_s, total_at_end=30.0, duration_s=1500.0):
    """MSDV of a constant-rms ride: grows with sqrt(t)."""
    return total_at_end * math.sqrt(max(t_s, 0.0) / duration_s)


def drive(profile, seed=0, total_at_end=30.0):
    clock = FakeClock()
    events = []
    session = MiscSession(SessionMeta('P09', 'generated', 1, 1500.0, run_id='scripted'),
                          LoggerSettings(), clock, sinks=[events.append])
    p = ScriptedParticipant(profile, clock=session.run_time, seed=seed)
    n_seen = 0
    session.start()
    while session.running:
        p.observe_msdv(msdv_of(session.run_time(), total_at_end))
        for ev in events[n_seen:]:
            if ev.kind == 'prompt':
                p.on_prompt(ev.minute)
        n_seen = len(events)
        for value in p.poll():
            ok, msg = session.submit(value, 'service')
            assert ok, msg
        clock.advance(0.5)
        session.tick()
    return session, events, p


def test_level_rises_with_msdv():
    prof = PROFILES['medium']
    assert [prof.level(m) for m in (0.0, 5.9, 6.0, 14.9, 15.0, 30.0, 1e3)] == [0, 0, 1, 1, 2,
                                                                                3, 10]
    assert PROFILES['none'].level(1e6) == 0


def test_medium_participant_completes_with_a_rising_series():
    session, events, _ = drive(PROFILES['medium'])
    end = session.end_event
    assert end.end_reason == 'planned_duration'
    values = [m.value for m in end.series]
    assert values == sorted(values) and values[0] == 0 and values[-1] == 3
    assert end.summary.misc_max == 3
    assert {m.source for m in end.series} <= {'prompt', 'self_report', 'carried'}
    assert end.summary.n_prompts_answered == 26
    # answers come 3 s after the beep: all inside the window
    assert all(e.role == 'prompt' for e in events if e.kind == 'rating' and
               e.run_time_s % 60.0 == pytest.approx(3.0, abs=0.6))


def test_high_participant_reaches_misc6_and_the_run_aborts():
    session, events, _ = drive(PROFILES['high'])
    end = session.end_event
    assert end.end_reason == 'misc_stop_level'
    aborts = [e for e in events if e.kind == 'abort']
    assert len(aborts) == 1 and aborts[0].source == 'misc'
    t6 = end.summary.time_to_misc_max_s
    # level 6 at MSDV 24.5 -> t = 1500 * (24.5/30)^2 = 1000 s, reported by self-report 8 s later
    # or at the next prompt's answer, whichever is first
    assert 1000.0 <= t6 <= 1000.0 + 8.0 + 0.6
    assert end.summary.misc_max == 6
    assert [m.value for m in end.series][-1] == 6
    assert any(e.role == 'self_report' for e in events if e.kind == 'rating')


def test_missed_prompts_are_seeded_and_carried():
    prof = SusceptibilityProfile('forgetful', onset_msdv=6.0, msdv_per_level=9.0,
                                 miss_probability=0.3)
    s1, _, p1 = drive(prof, seed=4)
    s2, _, p2 = drive(prof, seed=4)
    assert p1.missed == p2.missed and p1.missed
    series = s1.end_event.series
    for k in p1.missed:
        assert series[k].source in ('carried', 'self_report', 'missing')
    assert s1.end_event.summary.n_prompts_answered == 26 - len(p1.missed)


def test_insusceptible_participant_answers_zero():
    session, _, _ = drive(PROFILES['none'])
    assert {m.value for m in session.end_event.series} == {0}


def test_poll_without_time_or_clock_is_refused():
    with pytest.raises(ScriptError, match='no time given'):
        ScriptedParticipant(PROFILES['low']).poll()


@pytest.mark.parametrize('kwargs, match', [
    ({'msdv_per_level': 0.0}, 'msdv_per_level'),
    ({'miss_probability': 1.5}, 'miss_probability'),
    ({'answer_delay_s': -1.0}, 'answer_delay_s'),
    ({'max_level': 11}, 'max_level'),
])
def test_bad_profile_is_refused(kwargs, match):
    base = dict(name='x', onset_msdv=1.0, msdv_per_level=1.0)
    base.update(kwargs)
    with pytest.raises(ScriptError, match=match):
        SusceptibilityProfile(**base)


def test_profile_rows_defaults_are_the_profile_defaults():
    d = SusceptibilityProfile('x', onset_msdv=1.0, msdv_per_level=1.0)
    for row in PROFILE_PARAMS:
        assert getattr(d, row.field) == row.default, row.name
    with pytest.raises(ScriptError, match=r'miss_probability .*0 to 1'):
        SusceptibilityProfile('x', 1.0, 1.0, miss_probability=-0.1)
    with pytest.raises(ScriptError, match=r'self_report_delay_s .*finite'):
        SusceptibilityProfile('x', 1.0, 1.0, self_report_delay_s=math.inf)
