"""The receive side: counters, timeouts, stale fields, keypad, error frames."""

import math

import pytest

from can_bridge_node.decoder import CAN_ERR_BUSOFF, BusDecoder, KeypadEvent
from can_bridge_node.mapping import load_mapping
from road2track_core.can.codec import suite_codec


@pytest.fixture()
def dec():
    return BusDecoder(load_mapping('mapping_road2track.yaml'))


C = suite_codec()


def cycle(dec, k, t, speed=3.0, ax=0.5, skip=()):
    """Feed one 50 Hz cycle (speed, rates, pose, accel) with counter k; return the state."""
    frames = [('VEH_Speed', {'Speed': speed, 'FollowIndex': 7, 'Engaged': 1}),
              ('VEH_Rates', {'YawRate': 0.1}),
              ('VEH_Pose', {'PosX': 20.0, 'PosY': 30.0, 'Heading': 1.0}),
              ('VEH_Accel', {'AccelX': ax, 'AccelY': 0.3})]
    out = None
    for name, sig in frames:
        if name in skip:
            continue
        r = dec.feed(C.message(name).frame_id, C.encode(name, sig, counter=k), t, rx_time=t)
        out = r if r is not None else out
    return out


def test_a_cycle_gives_one_complete_state_stamped_with_the_trigger_frame(dec):
    assert cycle(dec, 0, 4.98) is None       # the first frames only seed the alive counters
    assert dec.counts['resync_frames'] == 4
    s = cycle(dec, 1, 5.0)
    assert s.stamp_s == 5.0 and s.has_pose
    assert s.values['speed_mps'] == pytest.approx(3.0) and s.values['ax_mps2'] == 0.5
    assert s.values['x_m'] == pytest.approx(20.0) and s.values['heading_rad'] == 1.0
    assert s.extra == {'follow_index': 7, 'engaged': 1, 'stop_active': 0, 'follower_fault': 0}
    assert dec.counts['states'] == 1 and dec.counts['frames_accepted'] == 4


def test_counter_jump_counts_lost_frames_and_sequence_includes_them(dec):
    cycle(dec, 15, 0.98)
    s0 = cycle(dec, 0, 1.0)
    s1 = cycle(dec, 3, 1.06)                 # two cycles lost (max_counter_jump 3)
    assert s1 is not None and s1.sequence - s0.sequence == 3
    assert dec.counts['frames_lost'] == 4 * 2


def test_repeated_or_wild_counter_is_rejected_then_resynchronised(dec):
    cycle(dec, 4, 0.98)
    assert cycle(dec, 5, 1.0) is not None
    assert cycle(dec, 5, 1.02) is None       # frozen sender
    assert dec.counts['counter_errors'] == 4
    assert cycle(dec, 5, 1.03) is None       # still frozen: never accepted again
    assert cycle(dec, 12, 1.04) is None      # a jump: resynchronising
    assert cycle(dec, 13, 1.06) is not None  # next consecutive one is accepted again
    assert dec.counts['states'] == 2


def test_stale_message_fields_become_nan_never_old_values(dec):
    cycle(dec, 0, 0.98)
    cycle(dec, 1, 1.0)
    s = cycle(dec, 2, 1.5, skip=('VEH_Pose', 'VEH_Speed'))    # 0.5 s > timeout 0.25 s
    assert math.isnan(s.values['x_m']) and math.isnan(s.values['speed_mps'])
    assert not s.has_pose and s.values['yaw_rate_radps'] == pytest.approx(0.1)
    assert dec.counts['stale_fields'] == 5     # x, y, heading, speed, steering


def test_timeouts_are_reported_once_per_message_and_cleared_by_a_frame(dec):
    cycle(dec, 0, 9.98)
    cycle(dec, 1, 10.0)
    assert dec.check_timeouts(10.1) == []
    assert sorted(dec.check_timeouts(10.3)) == ['VEH_Accel', 'VEH_Pose', 'VEH_Rates',
                                                'VEH_Speed']
    assert dec.check_timeouts(10.4) == [] and not dec.healthy()
    assert cycle(dec, 9, 10.5) is None       # after a timeout: resynchronise first
    assert not dec.healthy()
    assert cycle(dec, 10, 10.52) is not None
    assert dec.healthy() and dec.counts['timeouts'] == 4


def test_never_seen_messages_time_out_from_start(dec):
    dec.reset_timeouts(0.0)
    assert len(dec.check_timeouts(1.0)) == 4 and not dec.healthy_trigger()


def test_keypad_press_repeats_are_published_once(dec):
    fid = C.message('R2T_Keypad').frame_id
    press = C.encode('R2T_Keypad', {'MiscValue': 6}, counter=4)
    events = [dec.feed(fid, press, 1.0 + i * 0.01) for i in range(3)]
    assert isinstance(events[0], KeypadEvent) and events[0].value == 6
    assert events[1:] == [None, None] and dec.counts['keypad_repeats'] == 2
    nxt = dec.feed(fid, C.encode('R2T_Keypad', {'MiscValue': 6}, counter=5), 2.0)
    assert nxt.value == 6 and dec.counts['keypad_events'] == 2


def test_error_frames_are_counted_and_bus_off_detected(dec):
    assert dec.feed(CAN_ERR_BUSOFF, bytes(8), 1.0, is_error_frame=True) is None
    assert dec.feed(0x004, bytes(8), 1.1, is_error_frame=True) is None
    assert dec.counts['error_frames'] == 2 and dec.counts['bus_off'] == 1
    assert dec.counts['states'] == 0


def test_malformed_frames_never_become_a_state(dec):
    fid = C.message('VEH_Accel').frame_id
    good = C.encode('VEH_Accel', {'AccelX': 1.0}, counter=0)
    assert dec.feed(fid, good[:5], 1.0) is None
    assert dec.feed(fid, bytes([good[0] ^ 4]) + good[1:], 1.0) is None
    assert dec.counts['dlc_errors'] == 1 and dec.counts['crc_errors'] == 1
    assert dec.counts['states'] == 0 and dec.counts['frames_accepted'] == 0
