"""The bridge's receive thread across a vanished remote server, driving the simulated vehicle.

Across packages (the bridge core and ``vehicle_sim_node``'s runner), so it lives here, not in
either package's tests.
"""

import time

from can_bridge_node.bridge import BridgeCore, BridgeSettings
from road2track_core.can.transport import BusSettings, start_remote_server
from road2track_core.testing import circle_plan, wait_until
from road2track_core.vocabulary import EventLevel
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SimSettings


def test_interface_gone_mid_run_reconnects_and_the_stop_request_reaches_the_vehicle():
    srv = start_remote_server(port=0)
    port = srv.port
    bus = BusSettings(interface='remote', remote_url=srv.url)
    plan = circle_plan(n=600)
    events, stops = [], []
    # 1 s message timeouts: a loaded CI machine can stall the simulator for a few hundred ms,
    # and this test is about the interface going away (timeouts: test_bridge_closed_loop.py)
    import yaml

    from can_bridge_node.mapping import bundled, mapping_from_dict
    from road2track_core.can.codec import data_path

    doc = yaml.safe_load(bundled('mapping_road2track.yaml').read_text())
    for m in doc['messages'].values():
        m['timeout_s'] = 1.0
    mapping = mapping_from_dict(doc, base_dir=data_path('road2track.dbc').parent)
    core = BridgeCore(BridgeSettings(bus=bus, allow_unverified_plan=True,
                                     require_planner_target=False, reconnect_min_s=0.05,
                                     reconnect_max_s=0.3, bus_silence_s=1.0),
                      on_event=lambda lvl, t: events.append((lvl, t)),
                      on_stop=lambda r, t: stops.append(r), mapping=mapping)
    runner = SimRunner(bus, SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0])))
    try:
        runner.start()
        core.start()
        assert wait_until(core.decoder.healthy_trigger, 5)
        assert core.offer_plan(plan)[0]
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:
            core.tick()
            time.sleep(0.05)
        assert core.engaged and runner.sim.x[2] > 1.5
        srv.close()                                           # the interface is gone
        assert wait_until(lambda: not core.connected, 3)
        for _ in range(6):
            core.tick()
            time.sleep(0.05)
        assert core.stop_reason == 'bus_lost' and stops == ['bus_lost']
        diag = {d.name: d for d in core.diagnostics()}
        assert diag['can_bridge: bus'].level == 2
        assert core.counts['interface_down'] >= 1
        assert any(lvl == EventLevel.ERROR and 'interface down' in t for lvl, t in events)
        srv = start_remote_server(port=port)                  # back again
        assert wait_until(lambda: core.connected and core.counts['reconnects'] >= 1, 5)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:
            core.tick()
            time.sleep(0.05)
        assert runner.sim.stop_request and runner.sim.stop_reason == 3   # bus_lost
        assert runner.sim.x[2] < 0.5
        assert {d.name: d for d in core.diagnostics()}['can_bridge: bus'].level == 0
    finally:
        core.close()
        runner.close()
        srv.close()
