"""Bad input to the pilot options (issue 25) is one line and exit status 2, before any work.

``road2track plan REF --pilot RUN``: a missing run, a recording without a plan, a run of a plan
of another reference or of another length.  ``road2track demo``: a ``--sim-params`` file that
is not a parameter file, names a parameter that is not the simulated follower's or model's, or
a value out of its range; a ``--plan`` that does not exist or whose reference is not beside
it.  The recordings are small suite MCAP files written here (a plan and vehicle states); the CLI
runs in-process.
"""

from pathlib import Path

import numpy as np
import pytest

from road2track_core import io as mcap_io
from road2track_core.io import PLAN_TYPE, save_plan
from road2track_core.plan import TrackPlan, plan_to_msg_dict

cli = pytest.importorskip('road2track.cli')

REAL_DRIVE = Path(__file__).resolve().parent / 'data' / 'real_drives' / \
    'corolla_auckland_trip1_20hz.csv'
STATE = 'road2track_interfaces/msg/VehicleState'


def run(capsys, *argv) -> tuple[int, str, str]:
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def _plan(n: int, seed: int) -> TrackPlan:
    rng = np.random.default_rng(seed)
    s = np.arange(n) * 0.5
    return TrackPlan(t_s=np.arange(n) * 0.1, x_m=s, y_m=np.zeros(n), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 5.0), ax_mps2=rng.normal(size=n),
                     ay_mps2=rng.normal(size=n), curvature_1pm=np.zeros(n),
                     stop=np.zeros(n, dtype=bool), ts_s=0.1, plan_id=f'other-{seed}')


def _recording(path: Path, plan: TrackPlan | None, n_states: int = 500) -> Path:
    with mcap_io.Writer(path) as w:
        if plan is not None:
            w.write('/plan', PLAN_TYPE, plan_to_msg_dict(plan), log_time_ns=1)
        for i in range(n_states):
            t = 10**9 + i * 20_000_000
            w.write('/vehicle/state', STATE, {
                'header': {'stamp': {'sec': t // 10**9, 'nanosec': t % 10**9},
                           'frame_id': 'base_link'},
                'ax_mps2': 0.1, 'ay_mps2': 0.2, 'az_mps2': 0.0, 'roll_rate_radps': 0.0,
                'pitch_rate_radps': 0.0, 'yaw_rate_radps': 0.0, 'speed_mps': 5.0,
                'steering_angle_rad': 0.0, 'has_pose': True, 'x_m': i * 0.1, 'y_m': 0.0,
                'heading_rad': 0.0, 'sequence': i}, log_time_ns=t)
    return path


def _one_line(code, err, *words):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_plan_pilot_refuses_runs_it_cannot_use(capsys, tmp_path):
    out = tmp_path / 'corrected.mcap'
    n = 2910  # the bundled drive: 291 s at 0.1 s
    cases = [
        (tmp_path / 'missing_run', ('--pilot', 'missing_run')),
        (_recording(tmp_path / 'noplan.mcap', None), ('no plan recorded',)),
        (_recording(tmp_path / 'other.mcap', _plan(n, 1)), ('another reference',)),
        (_recording(tmp_path / 'short.mcap', _plan(900, 2)), ('another --duration',
                                                                '900 points')),
    ]
    for run_path, words in cases:
        code, _out, err = run(capsys, 'plan', REAL_DRIVE, '--pilot', run_path, '-o', out,
                              '--quiet', '--no-figure')
        _one_line(code, err, *words)
        assert not out.exists()


def test_plan_pilot_refuses_to_overwrite_the_run(capsys, tmp_path):
    rec = _recording(tmp_path / 'run.mcap', _plan(2910, 1))
    before = rec.read_bytes()
    code, _out, err = run(capsys, 'plan', REAL_DRIVE, '--pilot', rec, '-o', rec, '--quiet')
    _one_line(code, err)
    assert rec.read_bytes() == before


@pytest.mark.parametrize('text, words', [
    ('a: [1, 2', ('not YAML',)),
    ('follower.lookahead_min_m: 3.0\n', ('expected a ROS parameter file',)),
    ('vehicle_sim_node:\n  ros__parameters:\n    bus.interface: socketcan\n',
     ('bus.interface is not a parameter', 'follower.lookahead_min_m')),
    ('/**:\n  ros__parameters:\n    follower:\n      lookahead_min_m: 50.0\n',
     ('follower.lookahead_min_m = 50.0', '[0.5, 20]')),
    ('vehicle_sim_node:\n  ros__parameters:\n    vehicle.m_kg: -3.0\n', ('vehicle.m_kg',)),
    ('vehicle_sim_node:\n  ros__parameters:\n    follower.speed_gain_1ps: fast\n',
     ('follower.speed_gain_1ps',)),
])
def test_demo_refuses_a_bad_sim_params_file(capsys, tmp_path, text, words):
    f = tmp_path / 'sim.yaml'
    f.write_text(text)
    code, _out, err = run(capsys, 'demo', '--sim-params', f, '-o', tmp_path / 'demo')
    _one_line(code, err, '--sim-params', str(f), *words)
    assert not (tmp_path / 'demo').exists()


def test_demo_sim_params_accepts_nested_and_dotted_names(tmp_path):
    from road2track.demo import load_sim_params

    f = tmp_path / 'sim.yaml'
    f.write_text('/**:\n  ros__parameters:\n    follower:\n      lookahead_min_m: 3\n'
                 '    follower.speed_gain_1ps: 1.0\n    vehicle.m_kg: 1800.0\n')
    assert load_sim_params(f) == {'follower.lookahead_min_m': 3.0,
                                  'follower.speed_gain_1ps': 1.0, 'vehicle.m_kg': 1800.0}


def test_demo_refuses_a_plan_it_cannot_drive(capsys, tmp_path):
    code, _out, err = run(capsys, 'demo', '--plan', tmp_path / 'nope.mcap',
                          '-o', tmp_path / 'a')
    _one_line(code, err, 'no such plan file')
    lone = tmp_path / 'lone' / 'plan.mcap'
    lone.parent.mkdir()
    save_plan(_plan(400, 3), lone, references=['far_away_drive.csv'])
    code, _out, err = run(capsys, 'demo', '--plan', lone, '-o', tmp_path / 'b')
    _one_line(code, err, 'far_away_drive.csv is not beside it', '--drive')
