"""Errors of :mod:`road2track_core` (one base; each subclass also inherits the stdlib error)."""


class Error(Exception):
    """Base of every error raised by :mod:`road2track_core`."""


class PlanError(Error, ValueError):
    """A plan (points, file or message) is malformed, inconsistent or fails its hash check."""


class VehicleParamError(Error, ValueError):
    """A vehicle-model parameter or integration setting is missing or out of range."""


class AreaError(Error, ValueError):
    """A test area (GeoJSON or YAML polygon) is malformed, invalid or cannot hold a drive."""
