"""The pipe between the relay's two processes: frames, and the one frame allowed back."""

import io

import pytest

from experimenter_relay_node import pipe


def test_frames_round_trip_in_order_and_end_cleanly():
    stream = io.BytesIO(pipe.encode(0, b'\x00\x01cdr') + pipe.encode(6, b'') +
                        pipe.encode(3, bytes(range(256)) * 40))
    assert pipe.read_frame(stream) == (0, b'\x00\x01cdr')
    assert pipe.read_frame(stream) == (6, b'')
    assert pipe.read_frame(stream) == (3, bytes(range(256)) * 40)
    assert pipe.read_frame(stream) is None


def test_truncated_and_oversized_frames_are_errors():
    frame = pipe.encode(2, b'abcdef')
    with pytest.raises(pipe.PipeError, match='truncated frame payload'):
        pipe.read_frame(io.BytesIO(frame[:-1]))
    with pytest.raises(pipe.PipeError, match='truncated frame header'):
        pipe.read_frame(io.BytesIO(frame[:3]))
    with pytest.raises(pipe.PipeError, match='at most'):
        pipe.read_frame(io.BytesIO(pipe.HEADER.pack(1, pipe.MAX_PAYLOAD + 1)))
    with pytest.raises(pipe.PipeError, match='0..255'):
        pipe.encode(256, b'')


@pytest.mark.parametrize('value', [0, 4, 10])
def test_misc_input_is_the_one_frame_back(value):
    kind, payload = pipe.read_frame(io.BytesIO(pipe.encode_misc(value)))
    assert pipe.decode_misc(kind, payload) == value


@pytest.mark.parametrize('kind,payload', [
    (pipe.MISC_INPUT, b'\x0b'),              # 11: out of range
    (pipe.MISC_INPUT, b'\x03\x04'),          # two bytes
    (pipe.MISC_INPUT, b''),
    (0, b'\x03'),                            # a relayed-topic frame sent backwards
])
def test_anything_else_from_the_experimenter_side_is_refused(kind, payload):
    with pytest.raises(pipe.PipeError):
        pipe.decode_misc(kind, payload)


@pytest.mark.parametrize('value', [-1, 11, True, 3.0, '3'])
def test_misc_frame_is_never_made_for_a_bad_value(value):
    with pytest.raises(pipe.PipeError, match='0..10'):
        pipe.encode_misc(value)
