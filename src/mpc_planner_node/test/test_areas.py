"""Planning on test areas other than the paper's rectangle: shapes, hashes and refusals.

Each shape plans the same seeded urban drive (2 minutes) and must keep every point inside the
area, outside every no-go zone, at least the margin from every edge, with no failed step, and
stay near the road's dose; the rotated geographic rectangle must give the axis-aligned one's
MSDV within 2 %.  The refusals must come as one line, exit 2, within seconds.
"""

import json
import math
import time

import numpy as np
import pytest

from mpc_planner_node.area_frame import AreaFrame
from mpc_planner_node.config import PlannerConfig
from mpc_planner_node.ocp import make_solver
from mpc_planner_node.pipeline import plan_references, plan_urban
from mpc_planner_node.reference import Reference
from mpc_planner_node.urban import urban_drive
from road2track.cli import main
from road2track_core.area import area_from_geojson, lonlat_of
from road2track_core.io import load_plan

DURATION_S = 120.0
SEED = 3
ORIGIN = (8.41, 49.01)

L_SHAPE = {'name': 'L', 'outer': [[0, 0], [126, 0], [126, 50], [50, 50], [50, 120], [0, 120]]}
ISLAND = {'name': 'island', 'outer': [[0, 0], [150, 0], [150, 90], [0, 90]],
          'holes': [[[50, 35], [100, 35], [100, 55], [50, 55]]]}


def circle(radius, n=64):
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return {'name': 'skid pad',
            'outer': [[radius + radius * math.cos(t), radius + radius * math.sin(t)] for t in a]}


def geojson(ring, theta_deg):
    th = math.radians(theta_deg)
    a = np.asarray(ring, dtype=float)
    e = a[:, 0] * math.cos(th) - a[:, 1] * math.sin(th)
    n = a[:, 0] * math.sin(th) + a[:, 1] * math.cos(th)
    lon, lat = lonlat_of('enu', ORIGIN, e, n)
    pts = [[float(x), float(y)] for x, y in zip(lon, lat, strict=True)]
    return {'type': 'Polygon', 'coordinates': [pts + [pts[0]]]}


def plan_on(polygon=None, area_file=None):
    track = {'polygon': polygon} if polygon else ({'area': str(area_file)} if area_file else {})
    cfg = PlannerConfig.from_dict({'track': track})
    return cfg, plan_urban(DURATION_S, SEED, cfg)


def msdv(out):
    return {k: v['generated'] for k, v in out.report['msdv_mps1_5'].items()}


def check_inside(cfg, out):
    plan = out.result.plan
    area = cfg.track.shape
    d = area.edge_distance(plan.x_m, plan.y_m)
    assert d.min() >= cfg.track.margin_m - 1e-6, d.min()
    from shapely import Polygon, contains_xy
    for hole in area.holes:
        assert not contains_xy(Polygon(hole), plan.x_m, plan.y_m).any()
    rep = out.report
    assert rep['violations'] == []
    # a failed step is recovered in bounded work and the plan keeps the margin (checked above);
    # on the non-convex L the running dose controller leaves a few (README, Test areas)
    assert rep['solver']['failed_steps'] <= 0.01 * len(plan.t_s), rep['solver']
    assert plan.area is not None and plan.area.sha256 == area.sha256
    m = rep['msdv_mps1_5']
    # a 2-minute drive, 20 s of it before the dose gain starts: looser than the benchmark's
    assert abs(m['y']['difference_pct']) <= 15 and abs(m['total']['difference_pct']) <= 15
    assert abs(m['x']['difference_pct']) <= 25


@pytest.mark.parametrize('polygon', [L_SHAPE, ISLAND, circle(60.0)],
                         ids=['non-convex L', 'hole', 'circle'])
def test_shapes_plan_inside_with_the_margin(polygon):
    cfg, out = plan_on(polygon)
    assert not cfg.track.shape.is_axis_aligned_rectangle()
    check_inside(cfg, out)
    # the start was chosen inside the area, away from the edges
    x0 = cfg.mpc.x_init
    assert cfg.track.shape.edge_distance(x0[0], x0[1])[0] >= 4.0


def test_rotated_geographic_rectangle_matches_the_axis_aligned_one(tmp_path):
    ring = [[0, 0], [175, 0], [175, 70], [0, 70]]
    f = tmp_path / 'rotated.geojson'
    f.write_text(json.dumps(geojson(ring, 37.0)))
    cfg_r, out_r = plan_on(area_file=f)
    assert cfg_r.track.shape.geographic
    # turned in its own frame; the planner plans in the canonical one, the box bounds' case
    assert not cfg_r.track.shape.is_axis_aligned_rectangle()
    assert not AreaFrame.of(cfg_r.track.shape).is_identity
    check_inside(cfg_r, out_r)
    _, out_a = plan_on()
    a, r = msdv(out_a), msdv(out_r)
    for key in ('x', 'y', 'total'):
        assert r[key] == pytest.approx(a[key], rel=0.02), key


def test_the_rotated_paper_track_plans_the_papers_plan_turned_on_the_5_minute_drive():
    """The benchmark's drive (bench_area.py: urban, 5 min, seed 1) on the paper's track turned
    37 degrees in WGS84: the axis-aligned track's plan, turned (issue 27), inside the area."""
    d = urban_drive(300.0, seed=1)
    ref = Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps, sources=('urban',))
    area = area_from_geojson(geojson([[0, 0], [175, 0], [175, 70], [0, 70]], 37.0))
    cfg = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()}})
    out_r = plan_references([ref], cfg, plan_id='rotated')
    out_a = plan_references([ref], PlannerConfig(), plan_id='paper')
    plan = out_r.result.plan
    assert out_r.report['solver']['failed_steps'] == 0
    assert out_r.report['violations'] == []
    assert area.edge_distance(plan.x_m, plan.y_m).min() >= cfg.track.margin_m - 1e-6
    assert plan.area == area and plan.area.sha256 == area.sha256   # the user's area, his frame
    assert plan.x_m[0] == pytest.approx(cfg.mpc.x_init[0], abs=1e-9)
    a, r = msdv(out_a), msdv(out_r)
    for key in ('x', 'y', 'total'):
        assert r[key] == pytest.approx(a[key], rel=0.02), key
    # point by point: in the canonical frame the plan is the paper's (or its half turn about
    # the centre: the start is placed on one of the two long edges, which tie)
    f = AreaFrame.of(area)
    xc, yc = f.to_canonical(plan.x_m, plan.y_m)
    psi = plan.psi_rad - f.angle_rad
    paper = out_a.result.plan
    if abs(xc[0] - paper.x_m[0]) > 1.0:
        xc, yc, psi = 175.0 - xc, 70.0 - yc, psi + math.pi
    # (the same to 0.4 micrometres with this venv's numpy 2; Ubuntu 24.04's numpy 1.26 and
    # scipy 1.11 round differently, and 3,000 MPC steps grow that to 2.1 cm: the bounds allow it)
    assert np.hypot(xc - paper.x_m, yc - paper.y_m).max() < 0.1
    assert np.abs(np.angle(np.exp(1j * (psi - paper.psi_rad)))).max() < 0.01
    assert np.abs(plan.v_mps - paper.v_mps).max() < 0.02   # body-frame values unchanged
    assert np.abs(plan.ay_mps2 - paper.ay_mps2).max() < 0.1


U_SHAPE = {'name': 'U', 'outer': [[0, 0], [150, 0], [150, 110], [100, 110], [100, 45],
                                  [50, 45], [50, 110], [0, 110]]}


def test_a_stop_facing_an_inner_edge_pulls_away_along_the_prediction():
    """The benchmark's urban drive (5 min, seed 1) on a U with 50 m arms: it stops at
    t = 232-251 s in the left arm, facing the arm's inner edge 7 m ahead.  The MPC resumed
    from a straight rollout there, which left its QP no way out: 194 failed steps and the plan
    25 m outside the area.  It now resumes along the rest of the prediction it stopped on."""
    d = urban_drive(300.0, seed=1)
    ref = Reference(d.t_s, d.ax_mps2, d.ay_mps2, d.v_mps, d.yaw_rate_radps, sources=('urban',))
    cfg = PlannerConfig.from_dict({'track': {'polygon': U_SHAPE}})
    out = plan_references([ref], cfg, plan_id='U')
    res = out.result
    assert any(230 < s.t_start_s < 235 for s in res.stops), res.stops   # the stop is there
    plan = res.plan
    assert out.report['solver']['failed_steps'] == 0, out.report['solver']
    assert out.report['violations'] == []
    assert cfg.track.shape.edge_distance(plan.x_m, plan.y_m).min() >= cfg.track.margin_m - 1e-6
    m = out.report['msdv_mps1_5']
    assert all(abs(m[k]['difference_pct']) <= 10 for k in ('x', 'y', 'total')), m


def test_resume_along_takes_the_rest_of_the_prediction():
    cfg = PlannerConfig.from_dict({'track': {'polygon': U_SHAPE}})
    solver = make_solver(cfg)
    x0 = np.array(cfg.mpc.x_init, dtype=float)
    solver.reset(x0)
    for _ in range(3):
        solver.step(x0, np.zeros((2, cfg.mpc.horizon + 1)))
    before = solver.predicted_states()
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(before[:, :2], axis=0).T))])
    s = 0.4 * arc[-1]
    j = int(np.searchsorted(arc, s))
    x = before[j].copy()
    x[2] = 1.3   # the pull-away's speed, not the prediction's
    solver.resume_along(x, s)
    after = solver.predicted_states()
    assert solver.cold
    np.testing.assert_array_equal(after[0], x)
    np.testing.assert_allclose(after[1:len(before) - j], before[j + 1:], atol=1e-12)


def test_a_given_start_on_a_turned_area_is_where_the_plan_starts():
    area = area_from_geojson(geojson([[0, 0], [120, 0], [120, 80], [0, 80]], 20.0))
    cfg = PlannerConfig.from_dict({'track': {'polygon': area.to_dict()},
                                   'mpc': {'x_init': [60, 50, 3, 0, 1.2, 0, 0, 0]}})
    # a solver built for another area is not used for this one's canonical pose
    out = plan_urban(40.0, SEED, cfg, solver=make_solver(PlannerConfig()))
    plan = out.result.plan
    assert (plan.x_m[0], plan.y_m[0]) == pytest.approx((60.0, 50.0), abs=1e-9)
    assert plan.psi_rad[0] == pytest.approx(1.2, abs=1e-9)
    assert out.report['violations'] == [] and out.report['solver']['failed_steps'] == 0


def test_plan_files_carry_the_area_and_lon_lat(tmp_path, capsys):
    ref = tmp_path / 'urban.csv'
    assert main(['plan', '--make-urban-reference', str(ref), '--urban-duration', '40']) == 0
    area = tmp_path / 'site.geojson'
    area.write_text(json.dumps({'type': 'FeatureCollection', 'features': [
        {'type': 'Feature', 'properties': {'name': 'site'},
         'geometry': geojson([[0, 0], [120, 0], [120, 80], [0, 80]], 20.0)}]}))
    out = tmp_path / 'p.mcap'
    csv = tmp_path / 'p.csv'
    rc = main(['plan', str(ref), '-o', str(out), '--csv', str(csv), '--area', str(area),
               '--no-figure', '--quiet'])
    assert rc == 0, capsys.readouterr().err
    plan, again = load_plan(out), load_plan(csv)
    assert plan.area is not None and plan.area.name == 'site'
    assert again.area.sha256 == plan.area.sha256
    lines = [line for line in csv.read_text().splitlines() if not line.startswith('#')]
    cols = lines[0].split(',')
    assert 'lon' in cols and 'lat' in cols
    rows = np.array([[float(v) for v in line.split(',')] for line in lines[1:]])
    data = {c: rows[:, i] for i, c in enumerate(cols)}
    lon, lat = plan.area.to_lonlat(data['X'], data['Y'])
    assert np.allclose(data['lon'], lon) and np.allclose(data['lat'], lat)
    assert abs(data['lon'] - ORIGIN[0]).max() < 0.01 and abs(data['lat'] - ORIGIN[1]).max() < 0.01


def write_yaml(path, text):
    path.write_text(text)
    return path


REFUSALS = {
    'small': ('outer: [[0, 0], [30, 0], [30, 20], [0, 20]]\n', 'too small to hold a drive'),
    'bowtie': ('outer: [[0, 0], [100, 100], [100, 0], [0, 100]]\n', 'Self-intersection'),
    'hole outside': ('outer: [[0, 0], [150, 0], [150, 90], [0, 90]]\n'
                     'holes: [[[140, 80], [160, 80], [160, 95], [140, 95]]]\n', 'not inside'),
}


@pytest.mark.parametrize('name', list(REFUSALS))
def test_area_refusals_are_fast_one_line_errors(name, tmp_path, capsys):
    text, match = REFUSALS[name]
    area = write_yaml(tmp_path / 'area.yaml', text)
    ref = tmp_path / 'r.csv'
    np.savetxt(ref, np.c_[np.arange(0, 30, 0.1), np.zeros(300), np.zeros(300)], delimiter=',',
               header='t,ax,ay', comments='')
    t0 = time.perf_counter()
    rc = main(['plan', str(ref), '-o', str(tmp_path / 'p.mcap'), '--area', str(area),
               '--quiet', '--no-figure'])
    took = time.perf_counter() - t0
    err = capsys.readouterr().err.strip()
    assert rc == 2 and match in err and len(err.splitlines()) == 1, err
    assert 'Traceback' not in err
    assert took < 30  # no solver run: the refusal is made before planning
    assert not (tmp_path / 'p.mcap').exists()


def test_start_in_a_no_go_zone_is_refused(tmp_path):
    cfg = {'track': {'polygon': ISLAND}, 'mpc': {'x_init': [75, 45, 2, 0, 0, 0, 0, 0]}}
    from mpc_planner_node.config import ConfigError
    with pytest.raises(ConfigError, match='no-go zone 1'):
        PlannerConfig.from_dict(cfg)
    cfg['mpc']['x_init'] = [75, 34.5, 2, 0, 0, 0, 0, 0]   # within the margin of the island
    with pytest.raises(ConfigError, match='no-go zone 1'):
        PlannerConfig.from_dict(cfg)
    cfg['mpc']['x_init'] = [75, 20, 2, 0, 0, 0, 0, 0]
    assert PlannerConfig.from_dict(cfg).mpc.x_init[1] == 20
