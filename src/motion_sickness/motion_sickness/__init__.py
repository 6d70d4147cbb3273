"""ISO 2631-1 motion sickness metrics: weightings, MSDV (offline and streaming), spectra.

Plain Python (numpy, scipy), no ROS.  Modules: :mod:`~motion_sickness.weighting` (Wf, Wd, Wk,
Wc, We: analog definition and digital filters), :mod:`~motion_sickness.filters` (the paper's
zero-phase low-pass, time-domain weighting), :mod:`~motion_sickness.msdv` (MSDV, weighted rms,
vomiting incidence; :class:`~motion_sickness.msdv.StreamingMsdv`),
:mod:`~motion_sickness.spectra` (amplitude spectra), :mod:`~motion_sickness.io` (CSV input).
"""

from motion_sickness.errors import ConfigError, Error, InputError, SampleRateError

__all__ = ['ConfigError', 'Error', 'InputError', 'SampleRateError']
