"""Bringup: start the suite's nodes as processes with their parameters (a Python "launch")."""
