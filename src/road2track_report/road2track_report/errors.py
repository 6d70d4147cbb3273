"""The report's errors: one base, each subclass also a stdlib error.

See *Errors* in ``docs/CONVENTIONS.md``.
"""


class Error(Exception):
    """Base of the report's errors."""


class InputError(Error, ValueError):
    """The runs, the plan or an option given to the report is not usable."""


class AnalysisError(Error, RuntimeError):
    """An analysis step could not be carried out on the data given."""
