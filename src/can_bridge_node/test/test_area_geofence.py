"""The bridge on a test area: the plan's area hash, the polygon geofence, the vehicle's pose.

A bridge guards one area (``safety.area_file``, the area recorded in ``plan.expected_file``,
or the ``safety.x/y`` box, the paper's rectangle by default).  It streams only a plan made for
that area (the ``Plan`` message's ``area_sha256``; '' = the paper's rectangle) and checks every
point and frame against the area's outer ring and no-go zones with the margin.
"""

from dataclasses import replace
import itertools
import time

import can
import numpy as np
import pytest

from can_bridge_node import node
from can_bridge_node.bridge import BridgeCore, BridgeSettings
from can_bridge_node.errors import ConfigError, SafetyError
from can_bridge_node.geofence import Geofence
from can_bridge_node.plan import area_sha256_of_msg, plan_from_msg
from can_bridge_node.safety import POSITION_TOL_M, SafetyLimits, configured_area
from can_bridge_node.streamer import FrameEncoder
from road2track_core.area import Area, paper_rectangle, rectangle, regular_polygon
from road2track_core.can.codec import suite_codec
from road2track_core.can.transport import BusSettings
from road2track_core.io import read_messages
from road2track_core.io.plan_files import save_plan
from road2track_core.plan import plan_to_msg_dict
from road2track_core.testing import FakePlanMsg, circle_plan

#: an L-shaped area of 9,600 m^2 in a 120 m x 110 m box; the notch x 60..120, y 50..110 is out
L_AREA = Area(((0, 0), (120, 0), (120, 50), (60, 50), (60, 110), (0, 110)), name='L')
#: 150 m x 90 m with a 50 m x 20 m no-go island at x 50..100, y 35..55
HOLED = Area(((0, 0), (150, 0), (150, 90), (0, 90)),
             holes=(((50, 35), (100, 35), (100, 55), (50, 55)),), name='island')
C = suite_codec()
_ids = itertools.count()


def on(area):
    """A circle plan made for ``area``, inside it and inside the paper's rectangle."""
    return replace(circle_plan(cx_m=30.0, cy_m=30.0, radius_m=15.0), area=area)


def core_for(area=None, **kw):
    return BridgeCore(BridgeSettings(allow_unverified_plan=True, require_planner_target=False,
                                     safety=SafetyLimits(area=area), **kw))


def msg_of(plan, area_sha256):
    m = FakePlanMsg(plan)
    m.area_sha256 = area_sha256
    return m


# -- the area hash --------------------------------------------------------------------------
@pytest.mark.parametrize('area', [L_AREA, HOLED], ids=['L', 'island'])
def test_a_plan_for_the_bridges_area_is_accepted(area):
    core = core_for(area)
    msg = msg_of(on(area), area.sha256)
    ok, why = core.offer_plan(plan_from_msg(msg), area_sha256_of_msg(msg))
    assert ok, why
    assert core.plan is not None and core.counts['plans_accepted'] == 1
    plan_status = core.diagnostics()[2].values
    assert plan_status['area_sha256'] == plan_status['plan_area_sha256'] == area.sha256


def test_a_plan_for_another_area_is_refused_in_one_line_naming_both_hashes():
    core = core_for(HOLED)
    ok, why = core.offer_plan(on(L_AREA))          # the plan's own area, not from a message
    assert not ok and '\n' not in why
    assert L_AREA.sha256 in why and HOLED.sha256 in why
    assert core.plan is None and core.counts['plans_rejected'] == 1
    assert core.diagnostics()[2].values['last_rejection'] == why
    # nothing of it is streamed: no path frame, no engage request
    sent = core.tick(100.0)
    assert {C.decode(fid, data)[0] for fid, data in sent} <= {'R2T_Command', 'R2T_Heartbeat'}
    assert all(C.decode(fid, data)[1]['EngageRequest'] == 0 for fid, data in sent
               if C.decode(fid, data)[0] == 'R2T_Command')


def test_an_empty_area_hash_is_the_papers_rectangle():
    paper = paper_rectangle().sha256
    default = core_for()
    assert default.settings.safety.area_sha256 == paper
    assert default.settings.safety.area is None      # the box check, as before
    plan = circle_plan()
    assert default.offer_plan(plan_from_msg(msg_of(plan, '')), '')[0]
    assert core_for().offer_plan(plan_from_msg(msg_of(plan, paper)), paper)[0]
    assert core_for().offer_plan(plan)[0]            # a plan with no area: the paper's
    # a plan made for the L refused by the default bridge; an old plan by the L's bridge
    ok, why = core_for().offer_plan(plan, L_AREA.sha256)
    assert not ok and L_AREA.sha256 in why and paper in why
    ok, why = core_for(L_AREA).offer_plan(plan_from_msg(FakePlanMsg(on(None))), '')
    assert not ok and paper in why and L_AREA.sha256 in why


def test_the_plan_message_carries_the_area_hash(tmp_path):
    assert plan_to_msg_dict(on(L_AREA))['area_sha256'] == L_AREA.sha256
    assert plan_to_msg_dict(circle_plan())['area_sha256'] == ''
    path = save_plan(on(L_AREA), tmp_path / 'plan.mcap')
    (msg,) = [m for topic, m, _ in read_messages(path) if topic == 'plan']
    assert msg.area_sha256 == L_AREA.sha256
    assert core_for(L_AREA).offer_plan(plan_from_msg(msg), area_sha256_of_msg(msg))[0]
    bad = msg_of(circle_plan(), 'not-a-hash')
    with pytest.raises(ConfigError, match='area_sha256'):
        area_sha256_of_msg(bad)


# -- the polygon geofence -------------------------------------------------------------------
def test_a_point_in_a_no_go_zone_or_outside_the_l_is_refused_inside_the_bounding_box():
    island, ell = SafetyLimits(area=HOLED), SafetyLimits(area=L_AREA)
    with pytest.raises(SafetyError, match=r'\(75.000, 45.000\) m is inside no-go zone 1'):
        island.check_position(75.0, 45.0, 'p')
    island.check_position(75.0, 20.0, 'p')
    with pytest.raises(SafetyError, match='outside the area by 30.000 m'):
        ell.check_position(90.0, 80.0, 'p')        # the notch: in the box, not in the L
    ell.check_position(30.0, 80.0, 'p')
    # the margin around the island, and the rounding admitted on it
    margin = SafetyLimits(area=HOLED, margin_m=1.0)
    with pytest.raises(SafetyError, match='0.500 m from the nearest edge'):
        margin.check_position(75.0, 34.5, 'p')
    margin.check_position(75.0, 34.0 + POSITION_TOL_M / 2, 'p')
    # the box check would have let all of these through
    box = SafetyLimits()
    for x, y in ((75.0, 45.0), (90.0, 60.0), (75.0, 34.5)):
        box.check_position(x, y, 'p')


def test_a_plan_through_a_no_go_zone_or_the_notch_is_refused():
    through = replace(circle_plan(cx_m=60.0, cy_m=40.0, radius_m=20.0), area=HOLED)
    ok, why = core_for(HOLED).offer_plan(through)
    assert not ok and 'breaks a safety limit' in why and 'inside no-go zone 1' in why
    notch = replace(circle_plan(cx_m=90.0, cy_m=80.0, radius_m=15.0), area=L_AREA)
    ok, why = core_for(L_AREA).offer_plan(notch)
    assert not ok and 'plan point 0' in why and 'outside the area' in why


def test_every_path_frame_is_checked_against_the_area():
    enc, lim = FrameEncoder(), SafetyLimits(area=HOLED)
    _, good = enc.encode('R2T_PathPos', {'PointIndex': 3, 'PosX': 20.0, 'PosY': 45.0})
    enc.check('R2T_PathPos', good, lim)
    _, bad = enc.encode('R2T_PathPos', {'PointIndex': 4, 'PosX': 75.0, 'PosY': 45.0})
    with pytest.raises(SafetyError, match=r'R2T_PathPos frame \(point 4\).*no-go zone 1'):
        enc.check('R2T_PathPos', bad, lim)


@pytest.mark.parametrize('area', [L_AREA, HOLED, regular_polygon(60.0, name='skid pad')],
                         ids=['L', 'island', 'circle'])
@pytest.mark.parametrize('margin', [0.0, 1.0, 3.0])
def test_the_fast_path_answers_as_the_exact_distance(area, margin):
    fence = Geofence(area, margin, POSITION_TOL_M)
    rng = np.random.default_rng(7)
    x0, y0, x1, y1 = area.bounds
    # points all over the box, and a crowd within 10 cm of the margin's line
    pts = rng.uniform((x0 - 5, y0 - 5), (x1 + 5, y1 + 5), size=(3000, 2))
    edge = np.asarray(area.polygon.boundary.interpolate(
        rng.uniform(0, area.polygon.boundary.length, 3000)).tolist(), dtype=object)
    near = np.array([[p.x, p.y] for p in edge]) + rng.normal(0, margin + 0.05, (3000, 2))
    pts = np.vstack([pts, near])
    exact = area.edge_distance(pts[:, 0], pts[:, 1])
    got = np.array([fence.admits(x, y) for x, y in pts])
    assert np.array_equal(got, exact >= margin - POSITION_TOL_M)
    assert got.any() and not got.all()
    pose = np.array([fence.pose_ok(x, y, 1.0) for x, y in pts])
    assert np.array_equal(pose, exact >= -1.0)


# -- the vehicle's pose ---------------------------------------------------------------------
def _cycle(car, k, x, y):
    for name, sig in (('VEH_Speed', {'Speed': 3.0, 'FollowIndex': 1, 'Engaged': 1}),
                      ('VEH_Rates', {}), ('VEH_Pose', {'PosX': x, 'PosY': y}),
                      ('VEH_Accel', {})):
        car.send(can.Message(arbitration_id=C.message(name).frame_id,
                             data=C.encode(name, sig, counter=k % 16), is_extended_id=False))


@pytest.mark.parametrize('near, x, y, where', [
    ((75.0, 34.5), 75.0, 45.0, 'inside no-go zone 1'),
    ((75.0, 90.5), 75.0, 92.0, 'outside the area by 2.000 m')])
def test_a_vehicle_in_a_no_go_zone_or_off_the_area_latches_a_safety_stop(near, x, y, where):
    ch = f'area-pose-{next(_ids)}'
    core = core_for(HOLED, bus=BusSettings(interface='virtual', channel=ch))
    car = can.Bus(interface='virtual', channel=ch, ignore_config=True)
    try:
        core.attach(can.Bus(interface='virtual', channel=ch, ignore_config=True))
        assert core.offer_plan(on(HOLED))[0]
        k = 0
        for px, py in [(30.0, 15.0)] * 3 + [near] * 2:
            _cycle(car, k, px, py)
            k += 1
            time.sleep(0.01)
            core.poll()
            core.tick()
        # 0.5 m into the island's margin, or 0.5 m off the edge (pose_tolerance_m 1.0): fine
        assert core.engaged and core.stop_reason == 'none', core.stop_text
        _cycle(car, k, x, y)
        time.sleep(0.01)
        core.poll()
        assert core.stop_reason == 'safety_limit', core.stop_text
        assert where in core.stop_text and HOLED.sha256[:12] in core.stop_text
        assert core.counts['safety_violations'] == 1
    finally:
        core.close()
        car.shutdown()


# -- configuration --------------------------------------------------------------------------
def _values(**kw):
    v = {p.name: p.default for p in node.PARAMS}
    v.update({'plan.allow_unverified': True, **kw})
    return v


def _yaml_area(path, area):
    holes = ''.join(f'  - {[list(p) for p in h]}\n' for h in area.holes)
    path.write_text(f'name: {area.name}\nouter: {[list(p) for p in area.outer]}\n'
                    + (f'holes:\n{holes}' if holes else ''))
    return path


def test_the_area_file_and_the_expected_plan_choose_the_area(tmp_path):
    ell = _yaml_area(tmp_path / 'l.yaml', L_AREA)
    s = node.settings_from_params(_values(**{'safety.area_file': str(ell)}))
    assert s.safety.area_sha256 == L_AREA.sha256
    # without an area file, the area the expected plan file records
    plan = save_plan(on(HOLED), tmp_path / 'plan.mcap')
    s = node.settings_from_params(_values(**{'plan.expected_file': str(plan)}))
    assert s.safety.area_sha256 == HOLED.sha256
    assert BridgeCore(s).offer_plan(on(HOLED))[0]
    # both, naming different areas: refused with both hashes
    with pytest.raises(ConfigError, match=f'{L_AREA.sha256}.*{HOLED.sha256}'):
        node.settings_from_params(_values(**{'safety.area_file': str(ell),
                                             'plan.expected_file': str(plan)}))
    # the expected area hash
    s = node.settings_from_params(_values(**{'safety.area_file': str(ell),
                                             'safety.expected_area_sha256': L_AREA.sha256}))
    assert s.safety.area_sha256 == L_AREA.sha256
    with pytest.raises(ConfigError, match=f'{HOLED.sha256}.*{L_AREA.sha256}'):
        node.settings_from_params(_values(**{'safety.area_file': str(ell),
                                             'safety.expected_area_sha256': HOLED.sha256}))
    # the default: the paper's rectangle, expected as such
    s = node.settings_from_params(_values(**{
        'safety.expected_area_sha256': paper_rectangle().sha256}))
    assert s.safety.area is None


def test_bad_area_settings_are_refused_in_one_line(tmp_path):
    with pytest.raises(ConfigError, match='safety.area_file: area file not found'):
        configured_area(str(tmp_path / 'none.geojson'))
    (tmp_path / 'bad.yaml').write_text('outer: [[0, 0], [10, 10], [10, 0], [0, 10]]\n')
    with pytest.raises(ConfigError, match='safety.area_file: .*not a valid polygon'):
        configured_area(str(tmp_path / 'bad.yaml'))
    with pytest.raises(ConfigError, match="safety.area_frame: expected one of.*'lla'"):
        configured_area('', 'lla')
    with pytest.raises(ConfigError, match='safety.x_max_m: the box bounds apply only without'):
        SafetyLimits(area=L_AREA, x_max_m=100.0)
    with pytest.raises(ConfigError, match='margin_m 30 m leaves no room'):
        SafetyLimits(area=rectangle(100.0, 50.0), margin_m=30.0)
    with pytest.raises(ConfigError, match='safety.expected_area_sha256: expected 64 hex'):
        SafetyLimits(expected_area_sha256='abc')
    # the paper's rectangle given as an area is the box itself
    assert SafetyLimits(area=paper_rectangle()).area is None
