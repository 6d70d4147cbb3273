"""ISO 2631-1 motion sickness metrics: weightings, MSDV (offline and streaming), spectra.

Plain Python (numpy, scipy), no ROS.  Modules: :mod:`~motion_sickness.weighting` (Wf, Wd, Wk,
Wc, We: analog definition and digital filters), :mod:`~motion_sickness.filters` (the paper's
zero-phase low-pass, time-domain weighting), :mod:`~motion_sickness.msdv` (MSDV, weighted rms,
vomiting incidence; :class:`~motion_sickness.msdv.StreamingMsdv`),
:mod:`~motion_sickness.spectra` (amplitude spectra), :mod:`~motion_sickness.io` (CSV input).
"""

from motion_sickness.errors import Error, InputError, SampleRateError, SettingsError
from motion_sickness.fidelity import FidelitySettings, compare
from motion_sickness.filters import LOWPASS_DESIGNS, paper_lowpass, remove_drift
from motion_sickness.io import is_uniform, load_csv, resample_uniform
from motion_sickness.misc import MiscError, check_misc_value
from motion_sickness.msdv import AXES, MsdvConfig, StreamingMsdv, compute_msdv, msdv_over_time
from motion_sickness.spectra import amplitude_spectrum, weighted_amplitude_spectrum
from motion_sickness.weighting import WEIGHTING_NAMES, check_fs

__all__ = [
    'AXES', 'LOWPASS_DESIGNS', 'WEIGHTING_NAMES', 'Error', 'FidelitySettings', 'InputError',
    'MiscError', 'MsdvConfig', 'SampleRateError', 'SettingsError', 'StreamingMsdv',
    'amplitude_spectrum', 'check_fs', 'check_misc_value', 'compare', 'compute_msdv', 'is_uniform',
    'load_csv', 'msdv_over_time', 'paper_lowpass', 'remove_drift', 'resample_uniform',
    'weighted_amplitude_spectrum',
]
