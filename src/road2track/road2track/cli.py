"""The ``road2track`` command: one entry point for the suite's offline and online jobs."""

import argparse
import importlib
import pkgutil
import sys

from road2track import commands


def _command_modules():
    """Yield every command module of :mod:`road2track.commands`, sorted by name."""
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if not info.name.startswith('_'):
            yield importlib.import_module(f'{commands.__name__}.{info.name}')


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level argument parser with one sub-parser per command."""
    parser = argparse.ArgumentParser(
        prog='road2track',
        description='Recreate an on-road motion-sickness exposure on a compact test track: '
                    'plan it, drive it, record it, and report it.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for module in _command_modules():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command named in ``argv`` and return its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from road2track_ros.domains import VehicleGraphError

    try:
        return int(args._run(args) or 0)
    except VehicleGraphError as e:   # the vehicle graph's transport cannot be applied
        print(f'road2track {args.command}: {e}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
