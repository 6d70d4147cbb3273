"""``road2track demo --area FILE``: the demo planned, driven and guarded on a test area.

Fast: the options mirror ``road2track plan``'s, the plan cache's key holds the area's hash, a
``--plan`` made for another area and a bad area file are one-line refusals (exit 2) within
seconds, and every node that simulates or guards the area gets it. Slow (``ros``): one
closed-loop demo on an L-shaped area of 9,800 m^2 (a 60 s drive at ``--speed 0``), whose
recorded vehicle path stays inside the area.
"""

from dataclasses import replace
import json
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from road2track import demo, onroad
from road2track.bringup.launch import NodeSpec
from road2track.cli import main
from road2track_core import io as mcap_io
from road2track_core.area import load_area, paper_rectangle
from road2track_core.io import bag
from road2track_core.io.plan_files import save_plan
from road2track_core.testing import circle_plan

#: the L of the planner's area tests (src/mpc_planner_node/test/test_areas.py): 9,800 m^2
L_SHAPE = {'name': 'L-shaped test area',
           'outer': [[0, 0], [126, 0], [126, 50], [50, 50], [50, 120], [0, 120]]}
ISLAND = {'name': 'island', 'outer': [[0, 0], [150, 0], [150, 90], [0, 90]],
          'holes': [[[50, 35], [100, 35], [100, 55], [50, 55]]]}


def area_file(tmp_path: Path, mapping: dict, name: str = 'area.yaml') -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(mapping))
    return p


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_refusal(code: int, err: str, *words: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])


# -- the options -------------------------------------------------------------------------------
def _option(command: str, dest: str):
    import argparse

    from road2track.commands import demo as demo_cmd
    from road2track.commands import plan as plan_cmd

    parser = argparse.ArgumentParser()
    {'demo': demo_cmd, 'plan': plan_cmd}[command].add_arguments(parser)
    return next(a for a in parser._actions if a.dest == dest)


def test_the_area_options_mirror_road2track_plan():
    for dest in ('area', 'area_frame'):
        d, p = _option('demo', dest), _option('plan', dest)
        assert d.option_strings == p.option_strings
        assert d.choices == p.choices and d.default == p.default and d.metavar == p.metavar
    assert _option('demo', 'area_frame').choices == ('enu', 'utm')


# -- the plan cache ----------------------------------------------------------------------------
def test_the_plan_cache_key_holds_the_areas_hash(tmp_path):
    drive = onroad.write_onroad_mcap(tmp_path / 'onroad.mcap', duration_s=20, seed=1)
    ell = load_area(area_file(tmp_path, L_SHAPE))
    # the same L, its ring started elsewhere and turned the other way: the same area
    same = dict(L_SHAPE, outer=list(reversed(L_SHAPE['outer'][2:] + L_SHAPE['outer'][:2])))
    ell2 = load_area(area_file(tmp_path, same, 'same.yaml'))
    island = load_area(area_file(tmp_path, ISLAND, 'island.yaml'))
    assert ell.sha256 == ell2.sha256
    keys = {demo.plan_cache_key(drive), demo.plan_cache_key(drive, ell),
            demo.plan_cache_key(drive, island)}
    assert len(keys) == 3
    assert demo.plan_cache_key(drive, ell) == demo.plan_cache_key(drive, ell2)
    assert demo.plan_cache_key(drive) == demo.plan_cache_key(drive, paper_rectangle())


def test_a_cached_plan_of_another_area_is_not_reused(tmp_path, monkeypatch):
    """The cache entry is chosen by the area: a plan cached for the rectangle is not taken."""
    drive = onroad.write_onroad_mcap(tmp_path / 'onroad.mcap', duration_s=20, seed=1)
    cache = tmp_path / 'cache'
    entry = cache / demo.plan_cache_key(drive)           # a plan of the paper's rectangle
    entry.mkdir(parents=True)
    for name in demo.PLAN_FILES:
        (entry / name).write_text('the rectangle\'s\n')
    settings = demo.DemoSettings(out_dir=tmp_path / 'out', area=area_file(tmp_path, L_SHAPE))
    cfg = demo.planner_config(settings)
    made = []

    def fake_plan(onroad_, out_dir, duration_s, progress, cfg_=None):
        made.append(cfg_)
        for name in demo.PLAN_FILES:
            (out_dir / name).write_text('the L\'s\n')
        return out_dir / 'plan.mcap'

    monkeypatch.setattr('road2track.demo.plan_cache.plan_drive', fake_plan)
    out = tmp_path / 'out'
    out.mkdir()
    plan, cached = demo.cached_plan(drive, out, 20, cache, lambda s: None, cfg)
    assert not cached and plan.read_text() == 'the L\'s\n'
    assert made and made[0].track.shape.sha256 == cfg.track.shape.sha256
    own = cache / demo.plan_cache_key(drive, cfg.track.shape)
    assert own != entry and (own / 'plan.mcap').read_text() == 'the L\'s\n'
    plan, cached = demo.cached_plan(drive, out, 20, cache, lambda s: None, cfg)
    assert cached and len(made) == 1                      # now from its own entry


# -- the settings: the area, the frame, a plan of another area -----------------------------------
def test_the_area_is_planned_on_as_road2track_plan_does(tmp_path):
    f = area_file(tmp_path, L_SHAPE)
    cfg = demo.planner_config(demo.DemoSettings(out_dir=tmp_path / 'o', area=f))
    from mpc_planner_node.config import load_config

    assert cfg == load_config(None, area=f, frame=None)
    assert cfg.track.shape.sha256 == load_area(f).sha256
    assert demo.planner_config(demo.DemoSettings(out_dir=tmp_path / 'o')) is None


def _plan_on(tmp_path: Path, area, name='plan.mcap') -> Path:
    p = tmp_path / name
    save_plan(replace(circle_plan(cx_m=30.0, cy_m=30.0, radius_m=15.0), area=area), p)
    return p


def test_a_plan_is_accepted_with_its_own_area_and_refused_with_another(tmp_path):
    ell_file = area_file(tmp_path, L_SHAPE)
    ell = load_area(ell_file)
    plan = _plan_on(tmp_path, ell)
    demo.DemoSettings(out_dir=tmp_path / 'a', plan=plan, area=ell_file)   # the same: fine
    island_file = area_file(tmp_path, ISLAND, 'island.yaml')
    with pytest.raises(demo.InputError) as e:
        demo.DemoSettings(out_dir=tmp_path / 'b', plan=plan, area=island_file)
    text = str(e.value)
    assert '\n' not in text and str(island_file) in text and str(plan) in text
    assert load_area(island_file).sha256[:12] in text and ell.sha256[:12] in text
    # a plan of the paper's rectangle (it records no area) is not the L's
    rect_plan = _plan_on(tmp_path, None, 'rect.mcap')
    with pytest.raises(demo.InputError, match='was made for area'):
        demo.DemoSettings(out_dir=tmp_path / 'c', plan=rect_plan, area=ell_file)


def test_without_area_the_plans_own_area_is_used(tmp_path):
    ell = load_area(area_file(tmp_path, L_SHAPE))
    assert demo.plan_area(_plan_on(tmp_path, ell)).sha256 == ell.sha256
    assert demo.plan_area(_plan_on(tmp_path, None, 'r.mcap')).sha256 == paper_rectangle().sha256


def test_plan_with_another_area_is_one_line_exit_2(tmp_path, capsys):
    plan = _plan_on(tmp_path, load_area(area_file(tmp_path, L_SHAPE)))
    island = area_file(tmp_path, ISLAND, 'island.yaml')
    out = tmp_path / 'out'
    code, stdout, err = run_cli(capsys, 'demo', '--plan', plan, '--area', island, '-o', out,
                                '--speed', '0')
    one_line_refusal(code, err, f'--area {island}', str(plan), 'was made for area')
    assert stdout == '' and not out.exists()


BAD = {
    'missing': (None, 'no such area file'),
    'not JSON': ('{"type": "Polygon", ', 'not valid JSON'),
    'too few points': (yaml.safe_dump({'outer': [[0, 0], [10, 0]]}), 'at least 3'),
    'too small': (yaml.safe_dump({'outer': [[0, 0], [20, 0], [20, 20], [0, 20]]}),
                  'too small'),
}


@pytest.mark.parametrize('case', list(BAD))
def test_a_bad_area_file_is_one_line_naming_it_exit_2_within_seconds(case, tmp_path, capsys):
    text, words = BAD[case]
    f = tmp_path / ('area.geojson' if case == 'not JSON' else 'area.yaml')
    if text is not None:
        f.write_text(text)
    out = tmp_path / 'out'
    t0 = time.monotonic()
    code, stdout, err = run_cli(capsys, 'demo', '--area', f, '-o', out, '--duration', '20',
                                '--speed', '0')
    assert time.monotonic() - t0 < 10
    one_line_refusal(code, err, f'--area {f}', words)
    assert stdout == '' and not out.exists()


def test_an_area_frame_needs_an_area(tmp_path, capsys):
    code, stdout, err = run_cli(capsys, 'demo', '--area-frame', 'utm', '-o', tmp_path / 'o')
    one_line_refusal(code, err, '--area-frame', '--area')
    with pytest.raises(SystemExit) as e:   # argparse: a frame road2track plan does not know
        main(['demo', '--area', 'x.geojson', '--area-frame', 'lv95'])
    assert e.value.code == 2 and 'invalid choice' in capsys.readouterr().err


# -- the path figure ---------------------------------------------------------------------------
def test_the_path_figure_draws_the_given_area_and_its_no_go_zones(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib.axes import Axes

    island = load_area(area_file(tmp_path, ISLAND, 'island.yaml'))
    plan = _plan_on(tmp_path, None)          # a plan that records no area: --area is drawn
    run = onroad.write_onroad_mcap(tmp_path / 'run.mcap', duration_s=20, seed=1)
    drawn = {'plot': [], 'fill': []}
    for kind in drawn:
        real = getattr(Axes, kind)

        def spy(self, *args, _real=real, _kind=kind, **kw):
            drawn[_kind].append((np.asarray(args[0], float), np.asarray(args[1], float), kw))
            return _real(self, *args, **kw)

        monkeypatch.setattr(Axes, kind, spy)
    out = demo.path_figure(run, plan, tmp_path / 'path.png', area=island)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    ring = island.outlines()['edge'][0]
    assert any(x.shape == ring[:, 0].shape and np.allclose(x, ring[:, 0])
               and np.allclose(y, ring[:, 1]) for x, y, _ in drawn['plot'])
    hole = island.outlines()['nogo'][0]
    fills = [kw for x, y, kw in drawn['fill'] if x.shape == hole[:, 0].shape
             and np.allclose(x, hole[:, 0]) and np.allclose(y, hole[:, 1])]
    assert fills and fills[0].get('hatch') and fills[0].get('label') == 'no-go zone'


# -- the nodes ---------------------------------------------------------------------------------
def test_every_node_that_simulates_or_guards_the_area_gets_it(tmp_path):
    specs = [NodeSpec(name=n, executable=n, package=n, parameters={'a': 1})
             for n in ('vehicle_sim_node', 'can_bridge_node', 'mpc_planner_node', 'recorder_node')]
    plan, f = tmp_path / 'plan.mcap', tmp_path / 'area.geojson'
    got = {s.executable: s.parameters for s in demo.with_area(specs, plan, f, 'utm')}
    assert got['vehicle_sim_node'] == {'a': 1, 'sim.area': str(plan)}
    assert got['can_bridge_node'] == {'a': 1, 'safety.area_file': str(f),
                                      'safety.area_frame': 'utm'}
    assert got['mpc_planner_node'] == got['recorder_node'] == {'a': 1}
    # without --area: the simulated vehicle on the plan's area, the bridge on plan.expected_file
    got = {s.executable: s.parameters for s in demo.with_area(specs, plan)}
    assert got['vehicle_sim_node'] == {'a': 1, 'sim.area': str(plan)}
    assert got['can_bridge_node'] == {'a': 1}


# -- one closed-loop drive on the L --------------------------------------------------------------
DURATION_S = 60.0


@pytest.fixture(scope='module')
def l_demo(tmp_path_factory):
    d = tmp_path_factory.mktemp('demo_area')
    f = area_file(d, L_SHAPE)
    out = d / 'run'
    exe = Path(sys.executable).parent / 'road2track'
    t0 = time.monotonic()
    proc = subprocess.run([str(exe), 'demo', '--area', str(f), '--duration', str(DURATION_S),
                           '--speed', '0', '-o', str(out)],
                          capture_output=True, text=True, timeout=420, env=os.environ)
    print(f'\n{DURATION_S:.0f} s demo on the L: {time.monotonic() - t0:.0f} s')
    return f, out, proc


@pytest.mark.ros
@pytest.mark.slow
def test_the_demo_drives_inside_the_l_shaped_area(l_demo):
    f, out, proc = l_demo
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert 'reached the end of the plan' in proc.stdout
    area = load_area(f)
    # the output names the area: its name, size and hash, and the file
    assert f'test area: {area.describe()} ({f})' in proc.stdout
    assert f'test area:                {area.describe()}' in proc.stdout
    # the plan was made on it, and the nodes were given it
    assert mcap_io.load_plan(out / 'plan.mcap').area.sha256 == area.sha256
    sim_log = (out / 'logs' / 'vehicle_sim_node.log').read_text()
    assert 'L-shaped test area' in sim_log, sim_log[-2000:]
    bridge_log = (out / 'logs' / 'can_bridge_node.log').read_text()
    assert area.sha256[:12] in bridge_log and 'active: streaming' in bridge_log
    # the recorded path stays inside the area and outside its no-go zones
    xy = np.array([(m.x_m, m.y_m) for p in bag.mcap_files(out / 'run')
                   for _t, m, _ns in mcap_io.read_messages(p, topics=['/vehicle/state'])
                   if m.has_pose])
    assert len(xy) >= 0.9 * 50 * DURATION_S, len(xy)
    assert np.ptp(xy[:, 0]) > 20 or np.ptp(xy[:, 1]) > 20      # it drove
    d = area.edge_distance(xy[:, 0], xy[:, 1])
    assert d.min() > 0.0, (d.min(), xy[int(np.argmin(d))])
    from shapely import Polygon, contains_xy

    assert contains_xy(Polygon(area.outer), xy[:, 0], xy[:, 1]).all()
    for hole in area.holes:
        assert not contains_xy(Polygon(hole), xy[:, 0], xy[:, 1]).any()
    summary = json.loads((out / 'demo_summary.json').read_text())
    assert summary['drive']['finished'] and not summary['drive']['aborts']
    assert summary['area'] == area.describe()
    assert (out / 'path.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
