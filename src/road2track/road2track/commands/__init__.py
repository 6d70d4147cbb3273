"""The ``road2track`` sub-commands, one module each.

A command module defines ``NAME`` (the word after ``road2track``), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; :mod:`road2track.cli` finds them here.
"""
