"""The simulated vehicle's bus frames, decoded by the bridge's decoder and mapping (no ROS).

Across two node packages (vehicle_sim_node and can_bridge_node), so it lives here rather than
in either package's own tests (``test/test_import_graph.py``).
"""

import math

import numpy as np

from can_bridge_node.decoder import BusDecoder
from can_bridge_node.mapping import load_mapping
from road2track_core.can.codec import suite_codec
from road2track_core.testing import circle_plan
from vehicle_sim_node.sim import SimSettings, VehicleSim

C = suite_codec()


def _send(sim, counters, name, sig):
    c = counters.get(name, 0)
    counters[name] = (c + 1) % 16
    sim.on_frame(C.message(name).frame_id, C.encode(name, sig, counter=c))


def test_bus_frames_decode_through_the_bridge_mapping_with_noise():
    plan = circle_plan(n=500, v_mps=3.0)
    sim = VehicleSim(SimSettings(x0_m=float(plan.x_m[0]), y0_m=float(plan.y_m[0]),
                                 psi0_rad=float(plan.psi_rad[0])))
    counters = {}
    for i in range(len(plan)):   # the bridge's plan stream, all of it at once
        _send(sim, counters, 'R2T_PathPos', {'PointIndex': i, 'PosX': plan.x_m[i],
                                             'PosY': plan.y_m[i]})
        _send(sim, counters, 'R2T_PathVel', {
            'PointIndex': i, 'Heading': math.remainder(plan.psi_rad[i], 2 * math.pi),
            'Speed': plan.v_mps[i], 'StopPoint': int(plan.stop[i])})
    dec = BusDecoder(load_mapping('mapping_road2track.yaml'))
    states = []
    for k in range(1, 401):
        if k % 3 == 0:   # the bridge's command frame
            _send(sim, counters, 'R2T_Command', {'EngageRequest': 1, 'StopRequest': 0})
        sim.step()
        for fid, data in sim.frames():
            r = dec.feed(fid, data, k * 0.02, rx_time=k * 0.02)
            if r is not None:
                states.append((r, sim.x.copy()))
    assert len(states) == 399 and dec.counts['crc_errors'] == 0
    err_x = [s.values['x_m'] - x[0] for s, x in states[200:]]
    err_r = [s.values['yaw_rate_radps'] - x[5] for s, x in states[200:]]
    assert 0.005 < np.std(err_x) < 0.05                           # 2 cm position noise
    assert 0.0005 < np.std(err_r) < 0.005
    assert states[-1][0].extra['follow_index'] == sim.follow_index
    assert math.isfinite(states[-1][0].values['az_mps2'])
    assert states[-1][0].values['speed_mps'] > 2.5                # it drives the plan
