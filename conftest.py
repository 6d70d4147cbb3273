"""Repo-wide pytest setup.

Every test session runs its nodes in a graph of its own: a ROS domain that no participant on
this machine uses when the session starts, reserved for the session
(:func:`road2track_ros.domains.reserve_free_domain`), so parallel test runs, demos and a real
session on the vehicle PC never see each other. The shell's own ``ROS_DOMAIN_ID`` (perhaps the
vehicle graph's) is never taken. DDS discovery is kept on this machine.

Fixture ``own_domain``: one more free domain for a test that needs a second graph.
"""

import os

import pytest

from road2track_ros import domains

_SHELL_DOMAIN = os.environ.get('ROS_DOMAIN_ID', '').strip()
_LEASE = domains.reserve_free_domain(
    exclude={0} | ({int(_SHELL_DOMAIN)} if _SHELL_DOMAIN.isdigit() else set()))
os.environ['ROS_DOMAIN_ID'] = str(_LEASE.domain_id)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture
def own_domain():
    """Yield a domain id of its own for this test (free and reserved; released after)."""
    exclude = {0, _LEASE.domain_id} | ({int(_SHELL_DOMAIN)} if _SHELL_DOMAIN.isdigit()
                                       else set())
    with domains.reserve_free_domain(exclude=exclude) as lease:
        yield lease.domain_id
