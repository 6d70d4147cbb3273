"""The demo's plan cache: a plan is made once per on-road drive and planner code, then reused."""

from road2track import demo, onroad
from road2track_core.io import load_plan


def test_a_plan_is_made_once_then_taken_from_the_cache(tmp_path):
    drive = onroad.write_onroad_mcap(tmp_path / 'onroad.mcap', duration_s=20, seed=1)
    cache = tmp_path / 'cache'
    lines = []
    first, second = tmp_path / 'first', tmp_path / 'second'
    first.mkdir()
    second.mkdir()
    plan, cached = demo.cached_plan(drive, first, 20, cache, lines.append)
    assert not cached and plan == first / 'plan.mcap'
    assert any('planning:' in s for s in lines)
    entry = cache / demo.plan_cache_key(drive)
    assert sorted(p.name for p in entry.iterdir()) == sorted(demo.PLAN_FILES)
    lines.clear()
    plan2, cached2 = demo.cached_plan(drive, second, 20, cache, lines.append)
    assert cached2 and plan2 == second / 'plan.mcap'
    assert not any('planning:' in s for s in lines) and 'from the cache' in lines[-1]
    for name in demo.PLAN_FILES:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    assert load_plan(plan2).sha256 == load_plan(plan).sha256


def test_another_drive_has_another_key(tmp_path):
    a = onroad.write_onroad_mcap(tmp_path / 'a.mcap', duration_s=20, seed=1)
    b = onroad.write_onroad_mcap(tmp_path / 'b.mcap', duration_s=20, seed=2)
    c = onroad.write_onroad_mcap(tmp_path / 'c.mcap', duration_s=20, seed=1)
    assert demo.plan_cache_key(a) != demo.plan_cache_key(b)
    assert demo.plan_cache_key(a) == demo.plan_cache_key(c)


def test_the_default_cache_follows_xdg_cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    assert demo.default_plan_cache() == tmp_path / 'road2track' / 'demo_plans'
