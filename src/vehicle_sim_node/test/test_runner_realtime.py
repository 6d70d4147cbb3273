"""The simulated vehicle in real time when the host stalls it (``SimRunner``'s catch-up).

The vehicle's time stays the wall clock's: after a stall it steps back to back, and each of
those steps reads only the frames that had arrived by its own time.  One test stops a real
process (SIGSTOP) the way a host that takes the CPU away does.
"""

import os
import signal
import subprocess
import sys
import time

import can
import pytest

from road2track_core.can.codec import suite_codec
from road2track_core.can.transport import BusSettings, close_bus, open_bus, start_remote_server
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SimSettings

C = suite_codec()
ENGAGE = {'EngageRequest': 1, 'StopRequest': 0, 'StopReason': 0, 'SpeedRequest': 0.0,
          'ProgressIndex': 0, 'WindowEndIndex': 0}


def _command(counter: int) -> can.Message:
    m = C.message('R2T_Command')
    return can.Message(arbitration_id=m.frame_id, is_extended_id=False,
                       data=C.encode('R2T_Command', ENGAGE, counter=counter % 16))


def test_a_late_step_reads_only_the_frames_that_had_arrived_by_its_time():
    bus = BusSettings(interface='virtual', channel='runner-late-test')
    runner = SimRunner(bus, SimSettings()).open()
    suite = open_bus(bus)
    try:
        suite.send(_command(0))
        time.sleep(0.02)
        t_step = time.time()            # the late step's own time, between the two frames
        time.sleep(0.02)
        suite.send(_command(1))
        time.sleep(0.02)
        runner.step_once(until=t_step)
        assert runner.sim.rx_counts['frames'] == 1 and len(runner._held) == 1
        runner.step_once(until=t_step)  # still before the second frame: it waits
        assert runner.sim.rx_counts['frames'] == 1
        runner.step_once()              # on time: everything received
        assert runner.sim.rx_counts['frames'] == 2 and not runner._held
        assert runner.sim.rx_counts['counter_errors'] == 0
    finally:
        close_bus(suite)
        runner.close()


CHILD = '''
import sys, time
from road2track_core.can.transport import BusSettings
from vehicle_sim_node.runner import SimRunner
from vehicle_sim_node.sim import SimSettings
r = SimRunner(BusSettings(interface='remote', remote_url=sys.argv[1]),
              SimSettings(command_timeout_s=0.3)).start()
print('ready', flush=True)
sys.stdin.read()
print(r.steps, r.overruns, r.lost_s, r.max_late_s, flush=True)
r.close()
'''


@pytest.mark.slow
def test_a_stalled_vehicle_catches_up_without_losing_time_or_its_commands():
    """The vehicle process is stopped for 0.45 s and for 1.2 s while the suite commands it.

    Before the catch-up read frames by their time stamps, the 0.45 s stall left the follower
    without a command for the rest of its catch-up (its 0.3 s timeout counts vehicle time):
    it disengaged and braked.  Before the vehicle caught up after more than 0.5 s, the 1.2 s
    stall was lost: its drive ran 1.2 s behind the wall clock from then on.
    """
    server = start_remote_server(port=0)
    child = subprocess.Popen([sys.executable, '-c', CHILD, server.url], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    suite = open_bus(BusSettings(interface='remote', remote_url=server.url))
    speed_id = C.message('VEH_Speed').frame_id
    try:
        assert child.stdout.readline().strip() == 'ready'
        k, engaged, stamps = 0, [], []

        def drive(seconds: float) -> None:
            nonlocal k
            end = time.monotonic() + seconds
            next_cmd = time.monotonic()
            while time.monotonic() < end:
                if time.monotonic() >= next_cmd:
                    suite.send(_command(k))
                    k += 1
                    next_cmd += 0.05                         # the bridge's 20 Hz
                msg = suite.recv(0.005)
                if msg is not None and msg.arbitration_id == speed_id:
                    engaged.append(C.decode(msg.arbitration_id, bytes(msg.data))[1]['Engaged'])
                    stamps.append(time.monotonic())

        def stall(seconds: float) -> None:
            os.kill(child.pid, signal.SIGSTOP)
            try:
                drive(seconds)                               # the suite goes on commanding
            finally:
                os.kill(child.pid, signal.SIGCONT)

        drive(1.0)
        assert engaged and engaged[-1] == 1
        first = len(engaged)
        t0 = time.monotonic()
        stall(0.45)
        drive(1.0)
        stall(1.2)
        drive(1.5)
        wall = time.monotonic() - t0
        after = engaged[first:]
        assert all(after), f'{after.count(0)} frames of a disengaged follower after a stall'
        # 50 Hz of vehicle frames over the whole time, the stalls included (caught up)
        assert len(after) == pytest.approx(50 * wall, rel=0.06), (len(after), wall)
        out, _ = child.communicate('', timeout=10)
        steps, overruns, lost_s, max_late_s = out.split()
        assert float(lost_s) == 0.0
        assert 1.1 <= float(max_late_s) < 2.0 and int(overruns) > 60
    finally:
        if child.poll() is None:
            child.kill()
        close_bus(suite)
        server.close()
