"""The ``road2track`` command: one entry point for the suite's offline and online jobs.

Start-up stays fast with one lazy dispatch: the command modules are found by name
(:func:`pkgutil.iter_modules`, nothing imported) and only the one that runs is imported, by
:func:`importlib.import_module`; each command module imports what it needs at its top.
``road2track --help`` (no command) reads each module's ``HELP`` line from its source.
"""

import argparse
import ast
import importlib
import importlib.util
import pkgutil
import sys

import road2track.commands as commands
from road2track_ros import VehicleGraphError


def command_names() -> list[str]:
    """Return the name of every command module of :mod:`road2track.commands`, sorted."""
    return sorted(i.name for i in pkgutil.iter_modules(commands.__path__)
                  if not i.name.startswith('_'))


def _command_module(name: str):
    """Import the command module ``name`` (the CLI's one lazy dispatch)."""
    return importlib.import_module(f'{commands.__name__}.{name}')


def _help_line(name: str) -> str:
    """The command's ``HELP`` (a string literal), read from its source without importing it."""
    spec = importlib.util.find_spec(f'{commands.__name__}.{name}')
    source = spec.loader.get_source(spec.name) if spec and spec.loader else None
    for node in ast.parse(source or '').body:
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                and any(isinstance(t, ast.Name) and t.id == 'HELP' for t in node.targets)):
            return node.value.value
    return _command_module(name).HELP  # not a literal: the module says it


def _chosen(argv: list[str], names: list[str]) -> str | None:
    """The command named in ``argv`` (its first word that is not an option), or None."""
    word = next((a for a in argv if not a.startswith('-')), None)
    return word if word in names else None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """Return the top-level parser: the command ``argv`` names in full, the others by name.

    Only the command ``argv`` names is imported; the others are listed with their help line.
    """
    parser = argparse.ArgumentParser(
        prog='road2track',
        description='Recreate an on-road motion-sickness exposure on a compact test track: '
                    'plan it, drive it, record it, and report it.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    names = command_names()
    chosen = _chosen(sys.argv[1:] if argv is None else argv, names)
    for name in names:
        if name != chosen:
            sub.add_parser(name, help=_help_line(name))
            continue
        module = _command_module(name)
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command named in ``argv`` and return its exit status."""
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except VehicleGraphError as e:   # the vehicle graph's transport cannot be applied
        print(f'road2track {args.command}: {e}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
