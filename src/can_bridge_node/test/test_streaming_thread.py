"""Streaming from the receive thread, and the bridge's parameters from one row each.

The node no longer ticks the core from an executor timer: :meth:`BridgeCore.stream` makes the
receive thread tick between frames, so nothing else in the process runs at the bus rate.  A
caller's own tick (a stop request) never interleaves with the thread's: the alive counters on
the wire stay in order.
"""

import dataclasses
import itertools
import threading
import time

import can
import pytest

from can_bridge_node import bridge, node, safety
from can_bridge_node.bridge import BridgeCore, BridgeSettings
from can_bridge_node.errors import ConfigError
from road2track_core.can.codec import suite_codec
from road2track_core.can.errors import CanConfigError
from road2track_core.can.transport import BITRATE_RANGE, BusSettings

C = suite_codec()
COMMAND = C.message('R2T_Command').frame_id
_ids = itertools.count()


def _commands(tap: can.BusABC, n: int, limit_s: float = 10.0) -> list[dict]:
    """Read R2T_Command frames off the wire until ``n`` arrived (or ``limit_s`` passed)."""
    out = []
    end = time.monotonic() + limit_s
    while len(out) < n and time.monotonic() < end:
        m = tap.recv(0.1)
        if m is not None and m.arbitration_id == COMMAND:
            name, values, counter = C.decode(m.arbitration_id, m.data)
            out.append({**values, 'counter': counter})
    return out


@pytest.fixture
def threaded():
    ch = f'stream-thread-{next(_ids)}'
    tap = can.Bus(interface='virtual', channel=ch, ignore_config=True)
    core = BridgeCore(BridgeSettings(bus=BusSettings(interface='virtual', channel=ch),
                                     bus_silence_s=5.0))
    core.start()
    yield core, tap
    core.close()
    tap.shutdown()


def test_the_receive_thread_streams_only_while_asked(threaded):
    core, tap = threaded
    time.sleep(0.3)
    while tap.recv(0.0) is not None:  # nothing streams before stream(True) ...
        pytest.fail('a frame was sent before streaming started')
    core.stream(True)
    got = _commands(tap, 5)
    assert len(got) == 5
    assert [g['counter'] for g in got] == [(got[0]['counter'] + i) % 16 for i in range(5)]
    core.stream(False)
    time.sleep(0.2)
    while tap.recv(0.0) is not None:
        pass
    assert _commands(tap, 1, limit_s=0.5) == []  # ... nor after stream(False)


def test_a_callers_tick_never_interleaves_with_the_threads(threaded):
    core, tap = threaded
    core.stream(True)
    stop = threading.Event()

    def hammer():
        while not stop.is_set():
            core.tick()

    t = threading.Thread(target=hammer)
    t.start()
    try:
        got = _commands(tap, 200)
    finally:
        stop.set()
        t.join()
    assert len(got) == 200
    steps = {(b['counter'] - a['counter']) % 16 for a, b in zip(got, got[1:], strict=False)}
    assert steps == {1}


def test_a_stop_request_goes_on_the_bus_from_the_thread(threaded):
    core, tap = threaded
    core.stream(True)
    assert _commands(tap, 1)
    core.request_stop('test')
    got = _commands(tap, 3)
    assert got[-1]['StopRequest'] == 1
    assert got[-1]['StopReason'] == bridge.STOP_REASONS['operator']


def test_while_states_arrive_a_cycle_runs_right_after_a_state(threaded):
    """The frames of the next state are never kept waiting behind a streaming cycle."""
    core, tap = threaded
    car = can.Bus(interface='virtual', channel=core.settings.bus.channel, ignore_config=True)
    names = ['VEH_Speed', 'VEH_Rates', 'VEH_Pose', 'VEH_Accel']      # the trigger last
    ids = {C.message(n).frame_id: n for n in names}
    stop = threading.Event()

    def drive():          # a 50 Hz vehicle bus whose frames of a state arrive 1 ms apart
        t0 = time.monotonic()
        for k in itertools.count():
            if stop.is_set():
                return
            for n in names:
                car.send(can.Message(arbitration_id=C.message(n).frame_id,
                                     data=C.encode(n, {}, counter=k % 16),
                                     is_extended_id=False))
                time.sleep(0.001)
            time.sleep(max(0.0, t0 + (k + 1) * 0.02 - time.monotonic()))

    t = threading.Thread(target=drive)
    t.start()
    try:
        end = time.monotonic() + 10
        while core.decoder.counts['states'] < 5 and time.monotonic() < end:
            time.sleep(0.01)
        core.stream(True)
        before, commands = [], 0
        last = None
        end = time.monotonic() + 10
        while commands < 20 and time.monotonic() < end:
            m = tap.recv(0.1)
            if m is None:
                continue
            if m.arbitration_id in ids:
                last = ids[m.arbitration_id]
            elif m.arbitration_id == COMMAND:
                commands += 1
                before.append(last)
    finally:
        stop.set()
        t.join()
        car.shutdown()
    assert commands == 20 and core.decoder.counts['states'] > 20
    # every cycle went out after a state's trigger frame, none inside a state's frames
    assert set(before[1:]) == {'VEH_Accel'}, before


def test_the_node_declares_the_rows_the_bus_and_safety_settings_use():
    declared = {p.name: p for p in node.PARAMS}
    for rows, cls in ((node.BUS_PARAMS, BusSettings), (safety.SAFETY_PARAMS, safety.SafetyLimits),
                      (bridge.STREAM_PARAMS, bridge.StreamSettings),
                      (bridge.SUPERVISION_PARAMS, BridgeSettings)):
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for row in rows:
            assert declared[row.name] is row
            # the dataclass default is the row's default: one value, written twice at most
            assert fields[row.field].default == row.default, row.name
    bitrate = declared['bus.bitrate']
    assert (bitrate.min_value, bitrate.max_value) == BITRATE_RANGE
    with pytest.raises(CanConfigError, match='bus.bitrate'):
        BusSettings(bitrate=BITRATE_RANGE[0] - 1)


@pytest.mark.parametrize('row', [r for r in safety.SAFETY_PARAMS if r.min_value is not None],
                         ids=lambda r: r.name)
def test_safety_limits_refuse_a_value_outside_the_row(row):
    for bad in (row.min_value - 0.01, row.max_value + 1):
        with pytest.raises(ConfigError, match=rf'{row.field} \(parameter {row.name}\)'):
            safety.SafetyLimits(**{row.field: bad})


def test_the_node_maps_bus_and_safety_values_through_the_rows():
    values = {p.name: p.default for p in node.PARAMS}
    values.update({'bus.interface': 'virtual', 'bus.channel': 'rows', 'bus.bitrate': 250000,
                   'safety.max_speed_mps': 5.0, 'safety.margin_m': 2.0,
                   'safety.pose_tolerance_m': 0.5, 'plan.allow_unverified': True})
    s = node.settings_from_params(values)
    assert (s.bus.interface, s.bus.channel, s.bus.bitrate) == ('virtual', 'rows', 250000)
    assert (s.safety.max_speed_mps, s.safety.margin_m, s.pose_tolerance_m) == (5.0, 2.0, 0.5)
    values['safety.pose_tolerance_m'] = 0.0
    with pytest.raises(ConfigError, match=r'pose_tolerance_m \(parameter safety.pose_tol'):
        node.settings_from_params(values)
