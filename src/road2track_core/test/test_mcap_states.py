import math

import numpy as np

from road2track_core.io import (
    STATE_FLOAT_FIELDS,
    decode_states,
    message_definition,
    type_decoder,
    type_encoder,
)

VS = 'road2track_interfaces/msg/VehicleState'


def _codec():
    text = message_definition(VS)
    return type_encoder(VS, text), type_decoder(VS, text)


def _msg(i, frame):
    return {'header': {'stamp': {'sec': 1_700_000_000 + i, 'nanosec': 250_000_000 * (i % 4)},
                       'frame_id': frame},
            'ax_mps2': 0.1 * i, 'ay_mps2': -0.2 * i, 'az_mps2': float('nan'),
            'roll_rate_radps': 1e-3 * i, 'pitch_rate_radps': float('nan'),
            'yaw_rate_radps': 0.05, 'speed_mps': float(i), 'steering_angle_rad': -0.01 * i,
            'has_pose': bool(i % 2), 'x_m': 1.0, 'y_m': 2.0, 'heading_rad': 3.0,
            'sequence': i}


def test_vectorised_decode_equals_the_generic_decoder():
    enc, dec = _codec()
    # Three frame_id lengths, so three groups of different message length, interleaved.
    frames = ['base_link', 'b', 'a_much_longer_frame_id']
    data = [enc(_msg(i, frames[i % 3])) for i in range(30)]
    assert len({len(d) for d in data}) == 3
    t, cols = decode_states(data, dec)
    for i, d in enumerate(data):
        ref = dec(d)
        assert t[i] == ref.header.stamp.sec + ref.header.stamp.nanosec * 1e-9
        for f in STATE_FLOAT_FIELDS:
            a = getattr(ref, f)
            assert (math.isnan(a) and math.isnan(cols[f][i])) or a == cols[f][i], (i, f)


def test_unexpected_layout_is_refused():
    enc, dec = _codec()
    data = [enc(_msg(i, 'base_link')) for i in range(3)]
    decode = decode_states
    assert decode([b'\x00\x00' + d[2:] for d in data], dec) is None  # big-endian header
    assert decode([d + b'\x00' * 8 for d in data], dec) is None  # another message version
    t, cols = decode_states([], dec)
    assert t.size == 0 and set(cols) == set(STATE_FLOAT_FIELDS)
    assert np.all(np.isfinite(decode_states(data, dec)[0]))
