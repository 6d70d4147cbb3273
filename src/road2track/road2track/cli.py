"""The ``road2track`` command: one entry point for the suite's offline and online jobs."""

import argparse
import importlib
import sys

# name -> (module, help).  Each module has ``add_arguments(parser)`` and ``run(args) -> int``;
# modules are imported only when their command runs, so ``road2track --help`` stays fast.
COMMANDS = {}


def build_parser():
    """Return the top-level argument parser with one sub-parser per command."""
    parser = argparse.ArgumentParser(
        prog='road2track',
        description='Recreate an on-road motion-sickness exposure on a compact test track.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        importlib.import_module(module).add_arguments(p)
    return parser


def main(argv=None):
    """Run the command named in ``argv`` and return its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    module = importlib.import_module(COMMANDS[args.command][0])
    return module.run(args)


if __name__ == '__main__':
    sys.exit(main())
