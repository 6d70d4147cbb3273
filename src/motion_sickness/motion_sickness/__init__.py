"""ISO 2631-1 motion sickness metrics, in plain Python (no ROS imports).

Frequency weightings, MSDV offline and streaming, spectra, the paper's zero-phase low-pass.
"""
