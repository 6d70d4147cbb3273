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
- :mod:`.study` generates a small study with known effects as suite MCAP files.
"""


class Error(Exception):
    """Base of the report's errors."""


class InputError(Error, ValueError):
    """The runs, the plan or an option given to the report is not usable."""


class AnalysisError(Error, RuntimeError):
    """An analysis step could not be carried out on the data given."""
