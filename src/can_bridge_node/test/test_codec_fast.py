"""The receive fast path decodes exactly as cantools and the mapping's formula do.

:func:`road2track_core.can.codec._fast_decoder` unpacks with cantools' compiled layouts instead of
calling ``Message.decode`` per frame, and :attr:`FieldMap.getter` binds the mapping's formula.
Both are checked here against the plain cantools decode and the formula as written, on every
message of the suite's DBC and four production DBCs, with random payloads.
"""

from __future__ import annotations

import math
import random

import pytest

from can_bridge_node.mapping import FieldMap, load_mapping
from road2track_core.can.codec import _fast_decoder, data_path, load_database, resolve_dbc
from road2track_core.can.errors import FrameError

DBCS = ['road2track.dbc', 'opendbc:toyota_nodsu_pt_generated.dbc',
        'opendbc:honda_civic_touring_2016_can_generated.dbc', 'opendbc:vw_mqb.dbc',
        'opendbc:hyundai_canfd_generated.dbc']


def _same(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y or type(x) is not type(y):
            return False
    return True


@pytest.mark.parametrize('dbc', DBCS)
def test_fast_decoder_equals_cantools_on_every_message(dbc):
    try:
        path = data_path(dbc) if ':' not in dbc else resolve_dbc(dbc)
    except Exception as e:  # noqa: BLE001 - opendbc not installed
        pytest.skip(f'{dbc}: {e}')
    db = load_database(path)
    rng = random.Random(7)
    checked = fast = 0
    for m in db.messages:
        decode = _fast_decoder(m)
        fast += decode.__name__ == 'fast'
        for _ in range(20):
            data = bytes(rng.getrandbits(8) for _ in range(m.length))
            try:
                want = m.decode(data, decode_choices=False, scaling=True)
            except Exception:  # noqa: BLE001 - e.g. a multiplexer value the DBC lacks
                continue
            got = decode(data)
            assert _same(got, want), f'{m.name} {data.hex()}: {got} != {want}'
            checked += 1
    assert checked >= 20 * len(db.messages) // 2
    assert fast >= len(db.messages) // 2         # most messages take the fast path


def _formula(f: FieldMap, signals: dict) -> float:
    """The mapping's formula as documented (module doc of :mod:`can_bridge_node.mapping`)."""
    if f.invalid_signal is not None and signals[f.invalid_signal] == f.invalid_when:
        return math.nan
    raw = signals[f.signal]
    if f.signals:
        raw = (raw + sum(signals[k] for k in f.signals)) / (1 + len(f.signals))
    v = f.sign * (raw * f.factor + f.offset)
    if f.sign_signal is not None and signals[f.sign_signal] == f.negative_when:
        v = -v
    return v


@pytest.mark.parametrize('mapping', ['mapping_road2track.yaml', 'mapping_vw_mqb.yaml',
                                     'mapping_toyota.yaml', 'mapping_honda.yaml',
                                     'mapping_hyundai_canfd.yaml'])
def test_field_getters_equal_the_formula(mapping):
    try:
        mp = load_mapping(mapping)
    except Exception as e:  # noqa: BLE001 - opendbc not installed
        pytest.skip(f'{mapping}: {e}')
    rng = random.Random(3)
    for f in mp.fields.values():
        m = mp.codec.message(f.message)
        for _ in range(50):
            data = bytes(rng.getrandbits(8) for _ in range(m.length))
            signals = m.decode(data, decode_choices=False, scaling=True)
            want, got = _formula(f, signals), f.value(signals)
            assert got == want or (math.isnan(got) and math.isnan(want)), (f.field, data.hex())
        for sign in (1.0, -1.0):   # a negative sign and offset, as the formula gives them
            g = FieldMap(field=f.field, message=f.message, signal=f.signal, factor=0.1,
                         offset=-0.25, sign=sign, signals=f.signals)
            s = {k: rng.uniform(-100, 100) for k in signals}
            assert g.value(s) == _formula(g, s)


def test_checked_decode_rejects_as_before():
    """The bound per-message check raises the same kinds the codec's decode does."""
    mp = load_mapping('mapping_road2track.yaml')
    c = mp.codec
    fid = c.message('VEH_Speed').frame_id
    check = c.frame_checker(fid, False)
    good = c.encode('VEH_Speed', {'Speed': 3.0}, counter=5)
    signals, counter = check(good)
    assert counter == 5 and signals['Speed'] == pytest.approx(3.0, abs=0.01)
    assert (signals, counter) == c.decode(fid, good)[1:]
    bad_crc = bytes([good[0] ^ 0x55]) + good[1:]
    with pytest.raises(FrameError) as e:
        check(bad_crc)
    assert e.value.kind == 'crc'
    with pytest.raises(FrameError) as e:
        check(good[:-1])
    assert e.value.kind == 'dlc'


@pytest.mark.parametrize('dbc', DBCS)
def test_fast_encoder_equals_cantools_on_every_message(dbc):
    from road2track_core.can.codec import _fast_encoder, _representable

    try:
        path = data_path(dbc) if ':' not in dbc else resolve_dbc(dbc)
    except Exception as e:  # noqa: BLE001 - opendbc not installed
        pytest.skip(f'{dbc}: {e}')
    db = load_database(path)
    rng = random.Random(11)
    checked = 0
    for m in db.messages:
        encode = _fast_encoder(m)
        for _ in range(10):
            values = {}
            for s in m.signals:
                lo, hi = _representable(s)
                lo, hi = max(lo, -1e6), min(hi, 1e6)
                values[s.name] = rng.uniform(lo + abs(s.scale), hi - abs(s.scale)) \
                    if hi - lo > 2 * abs(s.scale) else 0
            try:
                want = bytes(m.encode(values, scaling=True, padding=False, strict=False))
            except Exception:  # noqa: BLE001 - multiplexed layouts cantools will not encode
                continue
            assert encode(values) == want, m.name
            checked += 1
    assert checked >= 10 * len(db.messages) // 2


@pytest.mark.parametrize('mapping', ['mapping_road2track.yaml', 'mapping_vw_mqb.yaml',
                                     'mapping_toyota.yaml', 'mapping_honda.yaml',
                                     'mapping_hyundai_canfd.yaml'])
def test_encoded_checksum_is_in_place(mapping):
    """The checksum put into the encoded frame is read back by cantools and checks out."""
    try:
        mp = load_mapping(mapping)
    except Exception as e:  # noqa: BLE001 - opendbc not installed
        pytest.skip(f'{mapping}: {e}')
    c = mp.codec
    for name in mp.messages:
        m = c.message(name)
        prot = c.protection(name)
        for k in range(16):
            data = c.encode(name, {}, counter=k)
            got_name, signals, counter = c.decode(m.frame_id, data, m.is_extended_frame)
            assert got_name == name
            if prot.counter_signal:
                assert counter == k % c.counter_modulo(name)
            # the bytes are exactly what cantools makes of the decoded values (checksum too)
            raw = m.decode(data, decode_choices=False, scaling=True)
            assert bytes(m.encode(raw, scaling=True, padding=False, strict=False)) == data
