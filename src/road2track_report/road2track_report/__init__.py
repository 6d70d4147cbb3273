"""The study report of road2track: the paper's results sections from the suite's MCAP files.

Plain Python (no rclpy).  Modules:

- :mod:`.runs` finds and loads recordings, groups them by participant and condition, and lists
  every missing, damaged or partial run;
- :mod:`.signals` resamples, detects standstills and synchronises signals on them;
- :mod:`.analysis` turns runs into the paper's tables (MSDV, spectra, MISC, NDRT);
- :mod:`.stats` holds the statistical tests (Mann-Whitney U, Wilcoxon, repeated-measures ANOVA,
  the fit y = a x);
- :mod:`.figures` and :mod:`.render` draw the figures and write the HTML;
- :mod:`.report` ties them together (:func:`.report.build_report`);
- :mod:`.errors` holds the one error tree under :class:`Error`;
- :mod:`.study` generates a small study with known effects as suite MCAP files.

The face names the errors, the report's settings, inputs and analysis, and the study generator;
:func:`road2track_report.report.build_report` is imported from its module, because the report
module draws with matplotlib and the face stays free of it.
"""

from road2track_report.analysis import Settings, analyse
from road2track_report.errors import AnalysisError, Error, InputError
from road2track_report.runs import Study, collect, find_mcap_files
from road2track_report.study import StudySpec, generate_study

__all__ = [
    'AnalysisError', 'Error', 'InputError', 'Settings', 'Study', 'StudySpec', 'analyse', 'collect',
    'find_mcap_files', 'generate_study',
]
