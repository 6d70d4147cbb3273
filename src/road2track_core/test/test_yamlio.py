"""The strict YAML loader: duplicate keys refused with the file and the lines, bounded work."""

import pytest
import yaml

from road2track_core import yamlio


@pytest.mark.parametrize('text, key, line, first', [
    ('a: 1\nb: 2\na: 3\n', 'a', 3, 1),
    ('bounds:\n  vx_max_mps: 5.0\nmpc: {horizon: 90}\nbounds:\n  ax_max_mps2: 2.0\n',
     'bounds', 4, 1),
    ('fields:\n  ax_mps2: {signal: AX}\n  ay_mps2: {signal: AY}\n  ax_mps2: {signal: AY}\n',
     'ax_mps2', 4, 2),
    ('x: {k: 1, k: 2}\n', 'k', 1, 1),                       # flow mapping, one line
    ('- {a: 1}\n- {b: 1, c: 2,\n   b: 3}\n', 'b', 3, 2),   # inside a list
    ('1: a\n1.0: b\n', 1.0, 2, 1),                           # equal after construction
])
def test_a_key_given_twice_is_refused_with_file_and_lines(tmp_path, text, key, line, first):
    # PyYAML itself keeps the last value without a word
    assert yaml.safe_load(text) is not None
    f = tmp_path / 'conf.yaml'
    f.write_text(text)
    with pytest.raises(yamlio.YamlError) as e:
        yamlio.load_file(f)
    assert str(e.value).startswith(f'{f}:{line}: duplicate key {key!r} (first at line {first})')


def test_merge_keys_may_be_overridden_and_anchors_work():
    text = 'base: &b {k: 1, m: 2}\nuse:\n  <<: *b\n  k: 3\n'
    assert yamlio.loads(text) == {'base': {'k': 1, 'm': 2}, 'use': {'k': 3, 'm': 2}}


def test_same_documents_as_safe_load_when_there_is_no_duplicate(tmp_path):
    text = ('a: 1\nb: [1, 2.5, x, null, true]\nc: {d: {e: "s"}}\n'
            'g: 2026-01-01\nh: !!str 5\n')
    assert yamlio.loads(text) == yaml.safe_load(text)
    assert yamlio.loads('') is None and yamlio.loads('# only a comment\n') is None


@pytest.mark.parametrize('text, value', [
    ('1.0e9', 1.0e9), ('1e9', 1e9), ('-2.5E-3', -2.5e-3), ('+1e+2', 100.0), ('.5e1', 5.0),
    ('10', 10), ('1.5', 1.5), ('1e', '1e'), ('e9', 'e9'), ('1.0.0e9', '1.0.0e9'),
])
def test_exponent_floats_are_numbers_as_in_yaml_1_2(text, value):
    got = yamlio.loads(f'v: {text}\n')['v']
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize('content, match', [
    (b'\xff\xfe\x00garbage', 'not UTF-8 text'),
    (b'a: [1, 2\n', r'conf.yaml:2: not valid YAML'),
    (b'a: b: c\n', r'conf.yaml:1: not valid YAML'),
    (b'a: 1\n---\nb: 2\n', 'not valid YAML'),               # two documents
    (b'a: !!python/object:os.system x\n', 'not valid YAML'),
])
def test_bad_files_name_the_file(tmp_path, content, match):
    f = tmp_path / 'conf.yaml'
    f.write_bytes(content)
    with pytest.raises(yamlio.YamlError, match=match) as e:
        yamlio.load_file(f)
    assert str(f) in str(e.value) and '\n' not in str(e.value)


def test_bom_missing_file_folder_and_size(tmp_path):
    f = tmp_path / 'bom.yaml'
    f.write_bytes(b'\xef\xbb\xbfa: 1\n')
    assert yamlio.load_file(f) == {'a': 1}
    with pytest.raises(yamlio.YamlError, match='nope.yaml: no such file'):
        yamlio.load_file(tmp_path / 'nope.yaml')
    with pytest.raises(yamlio.YamlError, match='not a file'):
        yamlio.load_file(tmp_path)
    big = tmp_path / 'big.yaml'
    with open(big, 'wb') as fh:   # sparse: refused by its size, never read
        fh.truncate(2 * yamlio.MAX_BYTES)
    with pytest.raises(yamlio.YamlError, match='too large'):
        yamlio.load_file(big)
    with pytest.raises(yamlio.YamlError, match='what I read: no such file'):
        yamlio.load_file(tmp_path / 'x', 'what I read')


def test_alias_bomb_is_refused_before_it_is_built():
    lines = ['a0: &a0 [x, x, x, x, x, x, x, x, x, x]']
    for i in range(1, 9):
        lines.append(f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 10) + ']')
    with pytest.raises(yamlio.YamlError, match='more than'):
        yamlio.loads('\n'.join(lines) + '\n', 'bomb.yaml')
    deep = '[' * 150 + ']' * 150
    with pytest.raises(yamlio.YamlError):
        yamlio.loads(deep, 'deep.yaml')
