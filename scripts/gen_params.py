#!/usr/bin/env python3
"""Write every node's shipped ``config/<node>.yaml`` (and the planner's file) from Param rows.

The rows (:class:`road2track_core.params.Param`) are the one source of truth of a parameter:
its name, default, description and range. A node declares them, its settings check them, and
this script writes the parameters file each package ships (as generate_parameter_library
generates its parameter code and docs from one YAML), so the file never drifts from the rows.
``test/test_params_files.py`` fails when a shipped file differs from what this writes.

    .venv/bin/python scripts/gen_params.py           # write the files
    .venv/bin/python scripts/gen_params.py --check   # exit 1 naming the files that differ

:data:`NODES` names each file and the node module; the rows are what the module's
``declare_all(self, ROWS)`` calls declare (each ``ROWS`` expression evaluated in the module, in
source order), so a row or a list of rows a node starts declaring is in its file after a rerun,
with nothing to change here. :data:`SECTION_FILES` are plain YAML files of sections (not ROS
parameters: the offline planner's ``planner.yaml``), written from a module's rows by its
function. Files under a ``config/`` folder that are not
generated are listed in :data:`NOT_NODE_PARAMS` (other formats) or are override profiles
(:data:`PROFILES`): a few values over a node's defaults, checked against its rows.
"""

from __future__ import annotations

import argparse
import ast
from dataclasses import dataclass
import importlib
import inspect
from pathlib import Path
import sys

from road2track_core.params import Param, render_yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
COMMAND = '.venv/bin/python scripts/gen_params.py'


@dataclass(frozen=True)
class NodeFile:
    """One generated parameters file.

    :param path: the file, relative to ``src/``.
    :param node_name: the node's default name (for the header).
    :param module: the node's module (its ``declare_all`` calls name the rows).
    :param usage: header lines: how the file is used.
    """

    path: str
    node_name: str
    module: str
    usage: tuple[str, ...] = ()

    def rows(self) -> list[Param]:
        """Return the rows the node declares, in the order it declares them."""
        return declared_rows(self.module)

    def render(self) -> str:
        """Return the file's text."""
        return render_yaml(self.node_name, self.rows(), self.usage, COMMAND)


@dataclass(frozen=True)
class SectionFile:
    """One generated plain YAML file of sections (:func:`road2track_core.params.render_sections`).

    :param path: the file, relative to ``src/``.
    :param module: the module of the rows.
    :param function: the module's function that returns the file's text.
    """

    path: str
    module: str
    function: str

    def render(self) -> str:
        """Return the file's text."""
        return getattr(importlib.import_module(self.module), self.function)()


def declared_rows(module_name: str) -> list[Param]:
    """Return the rows of every ``declare_all(node, ROWS)`` call in a module, in source order.

    Each ``ROWS`` expression (``PARAMS``, ``PARAMS + [AUTOSTART] + CLOCK_PARAMS``) is evaluated
    in the module's namespace.

    :raises ValueError: the module declares nothing, or a ``ROWS`` expression needs more than
        the module's names (a local variable) or holds something that is not a :class:`Param`.
    """
    module = importlib.import_module(module_name)
    tree = ast.parse(inspect.getsource(module))
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and getattr(node.func, 'id', getattr(node.func, 'attr', None)) == 'declare_all']
    if not calls:
        raise ValueError(f'{module_name}: no declare_all(node, rows) call')
    rows: list[Param] = []
    for call in sorted(calls, key=lambda node: (node.lineno, node.col_offset)):
        text = ast.unparse(call.args[1])
        try:
            # the module's own source, evaluated among its own names
            value = eval(compile(ast.Expression(call.args[1]), module_name, 'eval'),
                         dict(vars(module)))
        except NameError as error:
            raise ValueError(f'{module_name}: declare_all(..., {text}) needs more than the '
                             f'module\'s names ({error})') from None
        items = list(value)
        bad = [item for item in items if not isinstance(item, Param)]
        if bad:
            raise ValueError(f'{module_name}: declare_all(..., {text}) holds {bad[0]!r}, not a '
                             'Param')
        rows += items
    return rows


def _usage(exe: str, extra: str = '', *more: str) -> tuple[str, ...]:
    return (f'{exe} --ros-args --params-file {exe}.yaml{extra}', *more,
            'Read-only (set at start-up) unless its comment says "changeable at run time".')


NODES = (
    NodeFile('can_bridge_node/config/can_bridge_node.yaml', 'can_bridge_node',
             'can_bridge_node.node',
             usage=_usage('can_bridge_node', ' -p plan.expected_file:=plan.mcap')),
    NodeFile('experimenter_relay_node/config/experimenter_relay_node.yaml',
             'experimenter_relay', 'experimenter_relay_node.node',
             usage=_usage('experimenter_relay_node')),
    NodeFile('misc_logger_node/config/misc_logger_node.yaml', 'misc_logger',
             'misc_logger_node.node',
             usage=_usage('misc_logger_node', ' \\',
                          '    -p session.participant_id:=P07 -p session.condition:=test-track '
                          '-p session.session_number:=2', 'The session is set per run.')),
    NodeFile('mpc_planner_node/config/mpc_planner_node.yaml', 'mpc_planner',
             'mpc_planner_node.node',
             usage=_usage('mpc_planner_node', ' -p plan_file:=plan.mcap')),
    NodeFile('msdv_monitor_node/config/msdv_monitor_node.yaml', 'msdv_monitor',
             'msdv_monitor_node.node', usage=_usage('msdv_monitor_node')),
    NodeFile('recorder_node/config/recorder_node.yaml', 'recorder', 'recorder_node.node',
             usage=_usage('recorder_node', ' -p output.path:=/data/P33_track')),
    NodeFile('recorder_node/config/player_node.yaml', 'player', 'recorder_node.player_node',
             usage=_usage('player_node', ' -p bag.path:=run.mcap')),
    NodeFile('vehicle_sim_node/config/vehicle_sim_node.yaml', 'vehicle_sim_node',
             'vehicle_sim_node.node', usage=_usage('vehicle_sim_node')),
)

#: Plain YAML files of sections generated from rows.
SECTION_FILES = (
    SectionFile('mpc_planner_node/config/planner.yaml', 'mpc_planner_node.config_rows',
                'render_config_yaml'),
)
#: Every generated file.
GENERATED = NODES + SECTION_FILES

#: Override profiles: params files of a few values over a node's defaults (the demo's), and
#: the node whose rows they are checked against (by the file's name: its generated file's, or
#: one of :data:`EXTRA_ROWS`).
PROFILES = ('road2track/config/demo/*.yaml',)
#: Nodes without a shipped file of their own whose profiles are checked: file stem -> rows.
EXTRA_ROWS = {
    'scripted_participant': NodeFile('', 'scripted_participant',
                                     'misc_logger_node.participant_node'),
    'clock_node': NodeFile('', 'sim_clock', 'vehicle_sim_node.clock_node'),
}
#: YAML files under a ``config/`` folder that are not node parameters (relative to ``src/``).
NOT_NODE_PARAMS = {
    'road2track/config/demo/mapping_demo.yaml': 'a DBC-to-VehicleState mapping',
}


def profile_rows(path: Path) -> NodeFile:
    """Return the node file whose rows a profile ``path`` is checked against (by its stem).

    :raises KeyError: no node of that name.
    """
    by_stem = {Path(node.path).stem: node for node in NODES} | EXTRA_ROWS
    return by_stem[path.stem]


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) every generated file; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 if a shipped file differs')
    args = parser.parse_args(argv)
    stale = []
    for node in GENERATED:
        path = SRC / node.path
        text = node.render()
        if path.is_file() and path.read_text(encoding='utf-8') == text:
            continue
        stale.append(node.path)
        if not args.check:
            path.write_text(text, encoding='utf-8')
    verb = 'differ' if args.check else 'written'
    print(f'{len(stale)} of {len(GENERATED)} files {verb}'
          + ''.join(f'\n  src/{p}' for p in stale))
    return 1 if args.check and stale else 0


if __name__ == '__main__':
    sys.exit(main())
