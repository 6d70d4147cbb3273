"""ISO 2631-1 motion sickness metrics: frequency weightings, MSDV (offline and streaming), spectra, the paper's zero-phase low-pass, MISC series rules. Plain Python, no ROS."""
