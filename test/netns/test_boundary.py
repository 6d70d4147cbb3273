"""The vehicle graph accepts nothing from the network (issue 14), with real processes.

Vehicle PC namespace: the MSDV monitor, the MISC logger, the planner (a plan file), the CAN
bridge (virtual bus), the experimenter relay and a probe, all vehicle-graph participants started
as the venv's executables. Attacker namespace: rogues on the vehicle domain with static peers
naming the vehicle PC (which also sends multicast), and with a discovery-server setting aimed at
the vehicle PC's discovery ports; one of them on the experimenter domain too. They publish
``plan``, ``abort``, ``vehicle/state``, ``misc/input`` and call ``can_bridge/rearm``,
``planner/start``, ``msdv/reset``, ``misc/submit``. A positive control in the vehicle PC's
namespace *without* the profile (subnet discovery) receives the rogues' messages and calls, so
the packets did arrive. The laptop's ``road2track watch`` sees the MSDV through the relay; the
probe then shows the suite's own nodes still serve one another.
"""

import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
VEHICLE = int(os.environ['ROS_DOMAIN_ID'])
LAPTOP = (VEHICLE + 41) % 100 + 1
ATTACK_S = 15.0
#: processes of the vehicle graph whose every UDP socket must be bound to 127.0.0.1
SUITE = ('monitor', 'logger', 'planner', 'bridge', 'relay', 'probe')


class Proc:
    """A process in a namespace; stdout/stderr to a log file (or stdout to a pipe)."""

    def __init__(self, name, argv, log_dir, env=None, pipe=False):
        self.name = name
        self.log_path = log_dir / f'{name}.log'
        self._log = open(self.log_path, 'w')  # noqa: SIM115
        self.p = subprocess.Popen(
            argv, stdin=subprocess.PIPE if pipe else subprocess.DEVNULL,
            stdout=subprocess.PIPE if pipe else self._log, stderr=self._log, text=True,
            env=os.environ if env is None else env)

    def ask(self, cmd, timeout=60.0):
        """Send ``cmd`` (probe) and return its JSON answer."""
        self.p.stdin.write(cmd + '\n')
        self.p.stdin.flush()
        box = []
        t = threading.Thread(target=lambda: box.append(self.p.stdout.readline()), daemon=True)
        t.start()
        t.join(timeout)
        assert box and box[0], f'{self.name} did not answer {cmd!r}: {self.log()[-2000:]}'
        return json.loads(box[0])

    def result(self, timeout):
        """Wait for the process to end; return its one JSON line."""
        out, _ = self.p.communicate(timeout=timeout)
        assert self.p.returncode == 0, f'{self.name} exited {self.p.returncode}: {self.log()}'
        return json.loads(out.strip().splitlines()[-1])

    def log(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self._log.close()


def _plan_file(folder):
    from road2track_core.io import save_plan
    from road2track_core.plan import TrackPlan

    n = 100
    t = np.arange(n) * 0.1
    plan = TrackPlan(t_s=t, x_m=20 + 3 * t, y_m=np.full(n, 35.0), psi_rad=np.zeros(n),
                     v_mps=np.full(n, 3.0), ax_mps2=np.zeros(n), ay_mps2=np.zeros(n),
                     curvature_1pm=np.zeros(n), stop=np.zeros(n, bool), ts_s=0.1,
                     plan_id='netns-plan')
    return save_plan(plan, folder / 'plan.mcap')


def _udp_sockets(lan, ns):
    """``{pid: [local address, ...]}`` of the UDP sockets in namespace ``ns``."""
    out = subprocess.run(lan.cmd(ns, 'ss', '-H', '-u', '-a', '-n', '-p'), capture_output=True,
                         text=True, check=True).stdout
    socks = {}
    for line in out.splitlines():
        fields = line.split()
        local = fields[3] if len(fields) > 3 else ''
        for pid in re.findall(r'pid=(\d+)', line):
            socks.setdefault(int(pid), []).append(local.rsplit(':', 1)[0])
    return socks


def _children(pid):
    out = subprocess.run(['ps', '-o', 'pid=', '--ppid', str(pid)], capture_output=True,
                         text=True).stdout
    return [int(c) for c in out.split()]


def _until(cond, timeout, step=0.5):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(step)
    return cond()


def test_vehicle_graph_accepts_nothing_from_the_network(lan, tmp_path):
    plan = _plan_file(tmp_path)
    veh = lambda *a: lan.cmd(lan.vehicle, *a)   # noqa: E731
    procs = {}

    def start(name, argv, **kw):
        procs[name] = Proc(name, argv, tmp_path, **kw)
        return procs[name]

    try:
        start('monitor', veh(BIN / 'msdv_monitor_node', '--ros-args', '-p',
                             'publish.rate_hz:=2.0'))
        start('logger', veh(BIN / 'misc_logger_node', '--ros-args', '-p',
                            'session.participant_id:=P01', '-p',
                            'session.condition:=test-track', '-p',
                            f'output.dir:={tmp_path / "misc"}', '-p', 'ui.mode:=none', '-p',
                            'beep.mode:=none'))
        start('planner', veh(BIN / 'mpc_planner_node', '--ros-args', '-p',
                             f'plan_file:={plan}'))
        start('bridge', veh(BIN / 'can_bridge_node', '--ros-args', '-p',
                            'bus.interface:=virtual', '-p', 'bus.channel:=netns', '-p',
                            f'plan.expected_file:={plan}'))
        start('relay', veh(BIN / 'experimenter_relay_node', '--ros-args', '-p',
                           f'experimenter.domain_id:={LAPTOP}'))
        probe = start('probe', veh(sys.executable, HERE / 'agent.py', 'probe'), pipe=True)

        # the vehicle graph is up: the probe sees every node, the planner's plan, the MSDV
        def up():
            s = probe.ask('status')
            return s if (all(s['services'].values()) and s['msdv']
                         and 'netns-plan' in s['seen']['plan']
                         and s['state_subscribers'] > 0) else None
        t0 = time.monotonic()
        ready = _until(up, 90, step=1.0)
        assert ready, (f'the vehicle graph did not come up: {probe.ask("status")}\n'
                       + '\n'.join(f'--- {n}\n{p.log()[-1500:]}' for n, p in procs.items()))

        print(f'vehicle graph up after {time.monotonic() - t0:.1f} s')
        # every UDP socket of the vehicle graph is bound to the loopback address
        socks = _udp_sockets(lan, lan.vehicle)
        for name in SUITE:
            pid = procs[name].p.pid
            assert socks.get(pid), f'{name} (pid {pid}) has no UDP socket: {socks}'
            assert set(socks[pid]) == {'127.0.0.1'}, f'{name} binds {socks[pid]}'
        outlet = _children(procs['relay'].p.pid)
        assert outlet and any('0.0.0.0' in socks.get(c, []) for c in outlet), (
            f'relay: its experimenter side is not on the network: {outlet} {socks}')

        # the attack, with the positive control listening on the vehicle PC
        rogue_env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
                         ROS_STATIC_PEERS=lan.vehicle_ip)
        ds_ports = [7410 + 250 * VEHICLE + 2 * i for i in range(10)]
        ds_env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
                      ROS_DISCOVERY_SERVER=';'.join(f'{lan.vehicle_ip}:{p}' for p in ds_ports))
        control_env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
        # the discovery ports of the vehicle graph's participants (ids 0..5), on the network
        # address: what arrives there from each rogue is counted
        own_ports = [7410 + 250 * VEHICLE + 2 * i for i in range(len(SUITE))]
        listen = start('listen', veh(sys.executable, HERE / 'agent.py', 'listen', '--address',
                                     lan.vehicle_ip, '--ports', ','.join(map(str, own_ports)),
                                     '--seconds', ATTACK_S + 6), pipe=True)
        for var in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
            for env in (rogue_env, ds_env, control_env):
                env.pop(var, None)
        control = start('control', veh(sys.executable, HERE / 'agent.py', 'control',
                                       '--domains', VEHICLE, '--seconds', ATTACK_S + 6),
                        env=control_env, pipe=True)
        time.sleep(1.0)
        rogue = start('rogue_peers', lan.cmd(lan.attacker, sys.executable, HERE / 'agent.py',
                                             'rogue', '--domains', f'{VEHICLE},{LAPTOP}',
                                             '--seconds', ATTACK_S), env=rogue_env, pipe=True)
        # the second attacker, with the discovery-server setting, sits where the laptop is
        rogue_ds = start('rogue_ds', lan.cmd(lan.laptop, sys.executable, HERE / 'agent.py',
                                             'rogue', '--domains', VEHICLE, '--seconds',
                                             ATTACK_S), env=ds_env, pipe=True)
        watch = subprocess.Popen(
            lan.cmd(lan.laptop, BIN / 'road2track', 'watch', '--domain-id', LAPTOP, '--once',
                    '--duration', 40), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=os.environ)
        r_peers = rogue.result(timeout=ATTACK_S + 60)
        r_ds = rogue_ds.result(timeout=ATTACK_S + 60)
        seen_by_control = control.result(timeout=ATTACK_S + 60)[str(VEHICLE)]
        arrived = listen.result(timeout=ATTACK_S + 60)
        watch_out, _ = watch.communicate(timeout=60)
        during = probe.ask('status')

        print(f'positive control received {seen_by_control}; rogue (static peers) sent '
              f'{r_peers[str(VEHICLE)]["sent"]} rounds; answered on the vehicle domain '
              f'{r_peers[str(VEHICLE)]["answered"]} (by the control), discovery-server rogue '
              f'{r_ds[str(VEHICLE)]["answered"]}')
        print(f'datagrams to the vehicle graph\'s discovery ports, by source: {arrived}')
        # positive control: the rogues' packets reached the vehicle PC, its discovery ports too
        assert arrived.get(lan.attacker_ip, 0) > 0, arrived
        assert arrived.get(lan.laptop_ip, 0) > 0, arrived
        assert all(n > 0 for n in seen_by_control['received'].values()), seen_by_control
        assert all(n > 0 for n in seen_by_control['calls'].values()), seen_by_control
        assert all(r_peers[str(VEHICLE)]['ready'].values()), r_peers   # the control's services

        # ... and nothing of them reached the vehicle graph
        assert 'rogue' not in during['seen']['plan'], during['seen']
        assert set(during['seen']['plan']) == {'netns-plan'}, during['seen']
        assert not [a for a in during['seen']['abort'] if 'rogue' in a], during['seen']
        assert during['seen']['vehicle/state'] == [], 'rogue vehicle states reached the graph'
        assert during['seen']['misc/input'] == [], during['seen']
        assert during['max_samples'] == 0, 'the MSDV monitor accepted rogue vehicle states'
        assert [r for r in during['ratings'] if r[0] == 9] == [], 'misc/submit was served'
        assert 'MSDV reset' not in procs['monitor'].log()
        assert 'cleared by the operator' not in procs['bridge'].log()
        plan_diag = during['diag'].get('mpc_planner: plan', {})
        assert plan_diag.get('values', {}).get('state') == 'idle', plan_diag
        bridge_diag = [d for n, d in during['diag'].items() if n.startswith('can_bridge')]
        rejected = [d['values'].get('plans_rejected') for d in bridge_diag
                    if 'plans_rejected' in d['values']]
        assert rejected == ['0'], bridge_diag
        # the discovery-server rogue and the experimenter-domain rogue found nobody to serve them
        assert not any(r_ds[str(VEHICLE)]['answered'].values()), r_ds
        assert not any(r_peers[str(LAPTOP)]['answered'].values()), r_peers
        assert r_peers[str(LAPTOP)]['matched'] == {t: 0 for t in r_peers[str(LAPTOP)]['matched']}

        # the laptop saw the running MSDV through the relay, across the namespaces
        assert watch.returncode == 0, watch_out
        assert f'domain {LAPTOP}' in watch_out and 'total' in watch_out

        # the suite's own nodes still serve one another on the vehicle PC
        pos = probe.ask('positive', timeout=120)
        assert pos['max_samples'] > 0, pos
        assert pos['planner/start']['success'], pos
        assert 'already running' not in pos['planner/start']['message']
        assert pos['msdv/reset'] is not None and pos['can_bridge/rearm'] is not None, pos
        assert pos['misc/submit']['accepted'], pos
        assert any(v == 3 for v, _ in pos['ratings']), pos
        assert 'MSDV reset' in procs['monitor'].log()
    finally:
        if 'probe' in procs and procs['probe'].p.poll() is None:
            try:
                procs['probe'].p.stdin.write('quit\n')
                procs['probe'].p.stdin.flush()
            except OSError:
                pass
        for p in reversed(list(procs.values())):
            p.stop()


@pytest.mark.skipif(shutil.which('nft') is None,
                    reason='nft (Debian package nftables) is not installed: the optional host '
                           'firewall layer is not tested')
def test_host_firewall_alone_keeps_the_vehicle_domain_off_the_network(lan, tmp_path):
    """The optional second layer: the nftables rule, with no profile at all on the vehicle PC."""
    from road2track_ros.domains import vehicle_firewall_nft

    subprocess.run(lan.cmd(lan.vehicle, 'nft', '-f', '-'), input=vehicle_firewall_nft(VEHICLE),
                   text=True, check=True, capture_output=True)
    procs = []
    try:
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
        for var in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
            env.pop(var, None)
        # unprotected participants on the vehicle PC, on the vehicle and the experimenter domain
        control = Proc('fw_control', lan.cmd(lan.vehicle, sys.executable, HERE / 'agent.py',
                                             'control', '--domains', f'{VEHICLE},{LAPTOP}',
                                             '--seconds', ATTACK_S + 4), tmp_path, env=env,
                       pipe=True)
        procs.append(control)
        time.sleep(1.0)
        rogue = Proc('fw_rogue', lan.cmd(lan.attacker, sys.executable, HERE / 'agent.py',
                                         'rogue', '--domains', f'{VEHICLE},{LAPTOP}', '--seconds',
                                         ATTACK_S),
                     tmp_path, env=dict(env, ROS_STATIC_PEERS=lan.vehicle_ip), pipe=True)
        procs.append(rogue)
        rogue.result(timeout=ATTACK_S + 60)
        seen = control.result(timeout=ATTACK_S + 60)
        print(f'behind the firewall: {seen}')
        # the experimenter domain is not filtered: the rogue's packets did arrive ...
        assert all(n > 0 for n in seen[str(LAPTOP)]['received'].values()), seen
        # ... and none of the vehicle domain's
        assert seen[str(VEHICLE)] == {'received': {t: 0 for t in seen[str(VEHICLE)]['received']},
                                      'calls': {n: 0 for n in seen[str(VEHICLE)]['calls']}}
        counters = subprocess.run(lan.cmd(lan.vehicle, 'nft', 'list', 'table', 'inet',
                                          'road2track_vehicle'), capture_output=True,
                                  text=True, check=True).stdout
        dropped = int(re.search(r'counter packets (\d+)', counters).group(1))
        assert dropped > 0, counters
    finally:
        for p in procs:
            p.stop()
        subprocess.run(lan.cmd(lan.vehicle, 'nft', 'delete', 'table', 'inet',
                               'road2track_vehicle'), capture_output=True)
