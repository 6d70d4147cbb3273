"""Repo-wide pytest setup.

Every test session gets its own ROS domain (from the process id), and DDS discovery is kept on
this machine, so parallel test runs and other ROS graphs on the network never see each other.
"""

import os

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
