"""Offline MPC planner (CasADi) that maps an on-road drive onto a compact test track.

Also the plan file format and the planner node.
"""
