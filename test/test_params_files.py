"""Every shipped parameters file is what ``scripts/gen_params.py`` writes from the Param rows.

The rows are the one source of truth of a parameter (name, default, description, range); the
node declares them and the file is generated from them, as generate_parameter_library does. A
file edited by hand, or a row changed without rerunning the generator, fails here with the
command that regenerates the files. The demo's override profiles (a few values over a node's
defaults) are not generated, but every key must be a row of the node, of its type and in range.
Every YAML file under a package's ``config/`` folder is one of the three kinds or listed as not
being node parameters, so a new file cannot slip past.
"""

import importlib.util
from pathlib import Path
import sys

import pytest

from road2track_core import yamlio
from road2track_core.errors import ConfigError
from road2track_core.params import PARAMS_FILE_KEY, check_profile

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'


def _generator():
    spec = importlib.util.spec_from_file_location('gen_params', ROOT / 'scripts' / 'gen_params.py')
    module = importlib.util.module_from_spec(spec)
    sys.modules['gen_params'] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


GEN = _generator()


def _profiles() -> list[Path]:
    out = []
    for pattern in GEN.PROFILES:
        out += [p for p in sorted(SRC.glob(pattern))
                if str(p.relative_to(SRC)) not in GEN.NOT_NODE_PARAMS]
    return out


@pytest.mark.parametrize('node', GEN.GENERATED, ids=lambda n: n.path)
def test_the_shipped_file_is_generated_from_the_rows(node):
    path = SRC / node.path
    assert path.is_file(), f'src/{node.path} is missing: run {GEN.COMMAND}'
    assert path.read_text(encoding='utf-8') == node.render(), (
        f'src/{node.path} differs from its Param rows ({node.module}): do not edit it by hand; '
        f'change the rows and run {GEN.COMMAND}')


@pytest.mark.parametrize('node', GEN.NODES, ids=lambda n: n.path)
def test_the_file_reads_back_as_the_rows_defaults(node):
    doc = yamlio.load_file(SRC / node.path)  # strict: a key twice is an error
    assert list(doc) == [PARAMS_FILE_KEY]
    values = doc[PARAMS_FILE_KEY]['ros__parameters']
    rows = node.rows()
    assert list(values) == [row.name for row in rows]
    for row in rows:
        assert values[row.name] == row.default, row.name
        assert type(values[row.name]) is type(row.default), row.name


def test_every_config_yaml_is_generated_a_profile_or_listed_as_not_parameters():
    generated = {node.path for node in GEN.GENERATED}
    profiles = {str(p.relative_to(SRC)) for p in _profiles()}
    known = generated | profiles | set(GEN.NOT_NODE_PARAMS)
    found = {str(p.relative_to(SRC)) for p in SRC.glob('*/config/**/*.yaml')}
    assert found - known == set(), (
        f'config files unknown to scripts/gen_params.py: {sorted(found - known)}; add the node '
        'to NODES (and run it), or the file to PROFILES or NOT_NODE_PARAMS')
    assert known - found == set(), f'listed but missing: {sorted(known - found)}'
    assert len(profiles) >= 7  # the demo's: bridge, planner, monitor, logger, ...


@pytest.mark.parametrize('path', _profiles(), ids=lambda p: p.name)
def test_a_profile_sets_only_the_nodes_parameters_of_their_type_and_in_range(path):
    doc = yamlio.load_file(path)
    assert list(doc) == [PARAMS_FILE_KEY], f'{path.name}: expected one "/**" section'
    values = doc[PARAMS_FILE_KEY]['ros__parameters']
    assert values, f'{path.name}: an empty profile'
    check_profile(GEN.profile_rows(path).rows(), values, str(path))


def test_the_profile_check_catches_a_typo_a_wrong_type_and_a_value_out_of_range():
    rows = GEN.profile_rows(Path('can_bridge_node.yaml')).rows()
    with pytest.raises(ConfigError, match=r'p\.yaml: engage\.target_timout_s is not a '
                                          r'parameter of the node \(did you mean '
                                          r'engage\.target_timeout_s\?\)'):
        check_profile(rows, {'engage.target_timout_s': 1.0}, 'p.yaml')
    with pytest.raises(ConfigError, match=r'stream\.rate_hz: expected float, got \'fast\''):
        check_profile(rows, {'stream.rate_hz': 'fast'}, 'p.yaml')
    with pytest.raises(ConfigError, match=r'stream\.rate_hz: expected <= 200, got 500'):
        check_profile(rows, {'stream.rate_hz': 500.0}, 'p.yaml')
    check_profile(rows, {'stream.rate_hz': 50}, 'p.yaml')  # an int for a float row


def test_the_generator_check_mode_names_a_stale_file(tmp_path, monkeypatch, capsys):
    node = GEN.NODES[0]
    (tmp_path / Path(node.path).parent).mkdir(parents=True)
    (tmp_path / node.path).write_text(node.render().replace('8.0', '9.0', 1))
    monkeypatch.setattr(GEN, 'SRC', tmp_path)
    monkeypatch.setattr(GEN, 'GENERATED', (node,))
    assert GEN.main(['--check']) == 1
    assert f'src/{node.path}' in capsys.readouterr().out
    assert GEN.main([]) == 0
    assert (tmp_path / node.path).read_text() == node.render()
    assert GEN.main(['--check']) == 0


def test_the_rows_are_found_in_the_nodes_declare_all_calls(tmp_path, monkeypatch):
    (tmp_path / 'fake_node_a.py').write_text(
        'from road2track_core.params import Param\n'
        "A = [Param('a.x', 1.0, 'x')]\nB = Param('b.y', True, 'y')\n"
        'def declare_all(node, rows, check_unknown=True):\n    return rows\n'
        'class N:\n    def __init__(self):\n'
        '        declare_all(self, A + [B], check_unknown=False)\n'
        "        declare_all(self, [Param('c.z', 'z', 'inline')])\n")
    (tmp_path / 'fake_node_b.py').write_text(
        'def declare_all(node, rows):\n    return rows\n'
        'def make(node):\n    rows = []\n    declare_all(node, rows + EXTRA)\n')
    (tmp_path / 'fake_node_c.py').write_text('X = 1\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert [row.name for row in GEN.declared_rows('fake_node_a')] == ['a.x', 'b.y', 'c.z']
    with pytest.raises(ValueError, match=r"fake_node_b: declare_all\(\.\.\., rows \+ EXTRA\) "
                                         r"needs more than the module's names"):
        GEN.declared_rows('fake_node_b')
    with pytest.raises(ValueError, match='fake_node_c: no declare_all'):
        GEN.declared_rows('fake_node_c')


def test_the_bridge_file_holds_every_row_the_bridge_declares():
    from can_bridge_node import node

    rows = GEN.profile_rows(Path('can_bridge_node.yaml')).rows()
    assert [row.name for row in rows] == [
        row.name for row in node.PARAMS + [node.AUTOSTART] + node.CLOCK_PARAMS]
