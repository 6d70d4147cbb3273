"""The package's errors: one base, each subclass also a stdlib error.

See *Errors* in ``docs/CONVENTIONS.md``.
"""


class Error(Exception):
    """Base of every error raised by :mod:`motion_sickness`."""


class ConfigError(Error, ValueError):
    """A setting is invalid (unknown axis or weighting, negative k factor, ...)."""


class InputError(Error, ValueError):
    """Input data are unusable: NaN/inf samples, bad time stamps, mismatched lengths."""


class SampleRateError(InputError):
    """The sample rate is outside the supported range or does not match the configured one."""
