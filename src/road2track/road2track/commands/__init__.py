"""The ``road2track`` sub-commands, one module each.

A command module defines ``NAME`` (the word after ``road2track``), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; :mod:`road2track.cli` finds them here.

The command modules are plug-ins found by name, not re-exported: the face names nothing, and
``road2track`` imports only the command it runs.
"""

__all__: list[str] = []
