"""The planner's input checks: gaps, references without motion, short references (issue 26 §4).

Every refusal happens before the MPC runs and names the file and what is wrong.
"""

import numpy as np
import pytest

from mpc_planner_node.config import PlannerConfig, ReferenceSettings
from mpc_planner_node.pipeline import plan_references
from mpc_planner_node.reference import Reference, preprocess
from mpc_planner_node.reference_checks import (
    NoMotionError,
    ReferenceGapError,
    ShortReferenceError,
    check_gaps,
    check_motion,
    find_gaps,
    has_motion,
    min_duration_s,
    min_samples,
)
from mpc_planner_node.urban import urban_drive
from road2track.cli import main


def drive(seconds, fs=50.0, seed=3, name='drive.csv'):
    """A synthetic urban drive resampled to ``fs`` (t, ax, ay, v)."""
    d = urban_drive(max(seconds, 10.0) + 1.0, seed=seed)
    t = np.arange(int(round(seconds * fs)) + 1) / fs
    return Reference(t, np.interp(t, d.t_s, d.ax_mps2), np.interp(t, d.t_s, d.ay_mps2),
                     np.interp(t, d.t_s, d.v_mps), sources=(name,))


def cut(ref, t_from, t_to):
    """``ref`` without its samples in ``(t_from, t_to)``: a gap."""
    keep = (ref.t_s <= t_from) | (ref.t_s >= t_to)
    return Reference(ref.t_s[keep], ref.ax_mps2[keep], ref.ay_mps2[keep], ref.v_mps[keep],
                     sources=ref.sources)


def write_csv(path, ref, speed=True):
    cols = [ref.t_s, ref.ax_mps2, ref.ay_mps2] + ([ref.v_mps] if speed else [])
    np.savetxt(path, np.column_stack(cols), delimiter=',', comments='',
               header='t,ax,ay,v' if speed else 't,ax,ay')
    return path


def planned(called):
    """A progress callback that records that the MPC ran."""
    def progress(done, total):
        called.append(done)
    return progress


@pytest.mark.parametrize('fs', [10.0, 50.0, 100.0, 37.3])
def test_gaps_are_found_by_time_and_length(fs):
    ref = cut(cut(drive(60, fs), 10.0, 13.0), 40.0, 40.3)
    gaps = find_gaps(ref, 0.5)
    assert len(gaps) == 1  # a 0.3 s hole (plus up to a step) is within 0.5 s
    t, length = gaps[0]
    assert t <= 10.0 < t + length and length >= 3.0 - 1e-9
    check_gaps(drive(60, fs), 0.5)  # an ordinary drive has none
    check_gaps(ref, 3.5)           # a user who decides otherwise


def test_a_gap_is_refused_before_planning_and_named():
    ref = cut(drive(400, 10.0), 30.0, 330.0)
    ran = []
    with pytest.raises(ReferenceGapError) as e:
        plan_references([ref], progress=planned(ran))
    text = str(e.value)
    assert 'drive.csv' in text and '1 gap ' in text and 't = 30.000 s' in text
    assert '300 s' in text and '--max-gap' in text
    assert ran == []  # refused before the MPC


def test_many_gaps_are_counted_and_the_first_listed():
    ref = drive(120, 20.0)
    for t0 in range(10, 110, 10):
        ref = cut(ref, float(t0), t0 + 1.0)
    with pytest.raises(ReferenceGapError, match=r'10 gaps .* and 5 more'):
        check_gaps(ref, 0.5)


def test_plan_command_refuses_a_gap_and_max_gap_plans_it(tmp_path, capsys):
    csv = write_csv(tmp_path / 'gappy.csv', cut(drive(40, 20.0), 15.0, 18.0))
    out = tmp_path / 'plan.mcap'
    assert main(['plan', str(csv), '-o', str(out), '--quiet', '--no-figure']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'gappy.csv' in err and 't = 15.000 s' in err
    assert '--max-gap' in err and not out.exists()
    assert main(['plan', str(csv), '-o', str(out), '--quiet', '--no-figure',
                 '--max-gap', '4']) == 0
    assert out.exists()
    with pytest.raises(SystemExit) as e:  # argparse refuses it
        main(['plan', str(csv), '-o', str(out), '--max-gap', '0'])
    assert e.value.code == 2


@pytest.mark.parametrize('speed', [True, False])
def test_a_reference_without_motion_is_refused(tmp_path, capsys, speed):
    t = np.arange(0, 120, 0.02)
    zero = Reference(t, 0 * t, 0 * t, 0 * t if speed else None, sources=('parked.csv',))
    assert not has_motion(zero)
    with pytest.raises(NoMotionError, match='parked.csv: no motion over 120.0 s'):
        check_motion(zero)
    csv = write_csv(tmp_path / 'parked.csv', zero, speed=speed)
    assert main(['plan', str(csv), '-o', str(tmp_path / 'p.mcap'), '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'no motion' in err and 'parked.csv' in err and 'dead logger' in err


def test_motion_thresholds():
    t = np.arange(0, 60, 0.1)
    rng = np.random.default_rng(1)
    noise = 0.01 * rng.standard_normal(t.size)  # an idling engine, sensor noise
    assert not has_motion(Reference(t, noise, noise + 0.3, 0 * t))  # parked on a slope
    assert not has_motion(Reference(t, noise, noise))
    assert has_motion(Reference(t, 0 * t, 0 * t, np.full(t.size, 12.0)))  # constant speed
    assert has_motion(drive(60))
    assert has_motion(Reference(t, np.sin(t), np.cos(t)))  # no speed column, moving
    dead_speed = Reference(t, np.sin(t), np.cos(t), 0 * t, sources=('a.csv',))
    with pytest.raises(NoMotionError, match='dead speed signal'):
        check_motion(dead_speed)


@pytest.mark.parametrize('lowpass', ['equiripple', 'butterworth'])
def test_min_samples_is_what_the_filters_need(lowpass):
    rs = ReferenceSettings()
    n = min_samples(0.1, lowpass, rs.drift_highpass_hz)
    for k, ok in ((n, True), (n - 1, False)):
        t = np.arange(k) * 0.1
        ref = Reference(t, np.sin(t), np.cos(t), np.full(k, 5.0))
        if ok:
            preprocess(ref, 0.1, lowpass=lowpass)
        else:
            with pytest.raises(Exception, match='expected more than'):
                preprocess(ref, 0.1, lowpass=lowpass)
    assert min_duration_s(0.1, lowpass) == pytest.approx((n - 1) * 0.1)


@pytest.mark.parametrize('seconds,fs', [(5, 50.0), (10, 10.0), (10.7, 100.0), (3, 20.0)])
def test_short_references_are_refused_before_planning(seconds, fs):
    ran = []
    with pytest.raises(ShortReferenceError) as e:
        plan_references([drive(seconds, fs, name='short.csv')], progress=planned(ran))
    assert 'short.csv' in str(e.value) and 'at least 10.8 s' in str(e.value)
    assert ran == []


@pytest.mark.parametrize('seconds,fs', [(10.8, 50.0), (12, 10.0), (15, 100.0)])
def test_references_just_above_the_minimum_are_planned(seconds, fs):
    out = plan_references([drive(seconds, fs)], PlannerConfig())
    assert len(out.result.plan) >= int(seconds / 0.1)


def test_a_short_reference_averaged_with_a_long_one_is_refused(tmp_path, capsys):
    long = write_csv(tmp_path / 'long.csv', drive(120, 50.0, seed=4))
    short = write_csv(tmp_path / 'short.csv', drive(10, 50.0, seed=4))
    assert main(['plan', str(long), str(short), '-o', str(tmp_path / 'p.mcap'),
                 '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'short.csv' in err and '10.8 s' in err and 'paper_lowpass' not in err
    with pytest.raises(ShortReferenceError, match='--duration'):
        plan_references([drive(60, 50.0)], max_duration_s=5.0)
