"""ISO 2631-1 motion sickness metrics: weightings, MSDV (offline and streaming), spectra.

Plain Python (numpy, scipy), no ROS.  Modules: :mod:`~motion_sickness.weighting` (Wf, Wd, Wk,
Wc, We: analog definition and digital filters), :mod:`~motion_sickness.filters` (the paper's
zero-phase low-pass, time-domain weighting), :mod:`~motion_sickness.msdv` (MSDV, weighted rms,
vomiting incidence; :class:`~motion_sickness.msdv.StreamingMsdv`),
:mod:`~motion_sickness.spectra` (amplitude spectra), :mod:`~motion_sickness.io` (CSV input).
"""

from motion_sickness.errors import Error, InputError, SampleRateError, SettingsError
from motion_sickness.fidelity import (
    FidelitySettings,
    band_energy,
    check_targets,
    compare,
    weighted_signals,
)
from motion_sickness.filters import (
    DEFAULT_LOWPASS,
    LOWPASS_DESIGNS,
    paper_lowpass,
    paper_lowpass_fir,
    paper_lowpass_sos,
    remove_drift,
)
from motion_sickness.io import is_uniform, load_csv, resample_uniform
from motion_sickness.misc import (
    END_ABORT,
    END_STOP_KEY,
    END_STOP_LEVEL,
    SERIES_PARAMS,
    MiscError,
    check_misc_value,
)
from motion_sickness.msdv import (
    AXES,
    INPUT_PARAMS,
    MsdvConfig,
    StreamingMsdv,
    compute_msdv,
    msdv_over_time,
)
from motion_sickness.spectra import amplitude_spectrum, weighted_amplitude_spectrum
from motion_sickness.weighting import WEIGHTING_NAMES, check_fs, design_sos

__all__ = [
    'AXES', 'DEFAULT_LOWPASS', 'END_ABORT', 'END_STOP_KEY', 'END_STOP_LEVEL', 'INPUT_PARAMS',
    'LOWPASS_DESIGNS', 'SERIES_PARAMS', 'WEIGHTING_NAMES', 'Error', 'FidelitySettings',
    'InputError', 'MiscError', 'MsdvConfig', 'SampleRateError', 'SettingsError', 'StreamingMsdv',
    'amplitude_spectrum', 'band_energy', 'check_fs', 'check_misc_value', 'check_targets',
    'compare', 'compute_msdv', 'design_sos', 'is_uniform', 'load_csv', 'msdv_over_time',
    'paper_lowpass', 'paper_lowpass_fir', 'paper_lowpass_sos', 'remove_drift', 'resample_uniform',
    'weighted_amplitude_spectrum', 'weighted_signals',
]
