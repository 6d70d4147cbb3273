"""Network namespaces for the safety-boundary tests: a vehicle PC, a laptop and an attacker.

Three namespaces, each with one veth link into a fourth one holding a bridge (the experimenter's
Wi-Fi): vehicle PC 10.213.N.1, laptop .2, attacker .3 (N from the process id, so concurrent
sessions do not collide). Each has ``lo`` up and a multicast route on its link. The tests run as
root in CI; where namespaces cannot be made they are skipped, with the reason.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import shutil
import subprocess
import sys
import warnings

import pytest

BIN = Path(sys.executable).parent


@dataclass(frozen=True)
class Lan:
    """The namespaces and addresses of one test session."""

    vehicle: str
    laptop: str
    attacker: str
    vehicle_ip: str
    laptop_ip: str
    attacker_ip: str

    def cmd(self, ns: str, *argv) -> list[str]:
        """The command line running ``argv`` inside namespace ``ns``."""
        return ['ip', 'netns', 'exec', ns, *[str(a) for a in argv]]


def _ip(*args):
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


def _skip(reason: str):
    warnings.warn(f'network-namespace tests skipped: {reason}', stacklevel=2)
    pytest.skip(f'network namespaces unavailable: {reason}')


@pytest.fixture(scope='session')
def lan():
    """Create the namespaces and links; delete them afterwards."""
    if shutil.which('ip') is None:
        _skip('the ip command (iproute2) is not installed')
    if os.geteuid() != 0:
        _skip('creating network namespaces needs root (CI runs these tests as root)')
    tag = os.getpid() % 100000
    net = 10 + os.getpid() % 240
    spaces = {role: f'r2t{tag}{role[0]}' for role in ('vehicle', 'laptop', 'attacker', 'wifi')}
    made = []
    try:
        for ns in spaces.values():
            _ip('netns', 'add', ns)
            made.append(ns)
    except subprocess.CalledProcessError as e:
        for ns in made:
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
        _skip(f'ip netns add failed: {e.stderr.strip()}')
    wifi = spaces['wifi']
    addrs = {}
    try:
        _ip('-n', wifi, 'link', 'add', 'br0', 'type', 'bridge')
        _ip('-n', wifi, 'link', 'set', 'br0', 'type', 'bridge', 'mcast_snooping', '0')
        _ip('-n', wifi, 'link', 'set', 'br0', 'up')
        for i, role in enumerate(('vehicle', 'laptop', 'attacker'), start=1):
            ns, dev, peer = spaces[role], f'r{role[0]}{tag}', f'b{role[0]}{tag}'
            addrs[role] = f'10.213.{net}.{i}'
            _ip('link', 'add', dev, 'type', 'veth', 'peer', 'name', peer)
            _ip('link', 'set', dev, 'netns', ns)
            _ip('link', 'set', peer, 'netns', wifi)
            _ip('-n', wifi, 'link', 'set', peer, 'master', 'br0', 'up')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'addr', 'add', f'{addrs[role]}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        yield Lan(spaces['vehicle'], spaces['laptop'], spaces['attacker'], addrs['vehicle'],
                  addrs['laptop'], addrs['attacker'])
    except subprocess.CalledProcessError as e:
        _skip(f'{" ".join(e.cmd)} failed: {e.stderr.strip()}')
    finally:
        for ns in made:
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
