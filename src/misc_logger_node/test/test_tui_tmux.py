"""The experimenter's terminal UI in a real terminal: tmux send-keys / capture-pane."""

import json
import os
import re
import shutil
import subprocess
import sys
import time
import uuid

import pytest

from misc_logger_node.session import FakeClock, LoggerSettings, MiscSession, SessionMeta
from misc_logger_node.tui import render, split_keys

TMUX = shutil.which('tmux')


class Tmux:
    def __init__(self):
        self.socket = f'misc-test-{uuid.uuid4().hex[:8]}'

    def run(self, *args, check=True):
        return subprocess.run([TMUX, '-L', self.socket, *args], capture_output=True, text=True,
                              check=check, timeout=20)

    def screen(self):
        out = self.run('capture-pane', '-p', '-t', 'misc', check=False)
        return out.stdout

    def wait_for(self, pattern, timeout=30.0):
        deadline = time.monotonic() + timeout
        text = ''
        while time.monotonic() < deadline:
            text = self.screen()
            if re.search(pattern, text):
                return text
            time.sleep(0.1)
        raise AssertionError(f'{pattern!r} never appeared on the screen:\n{text}')

    def keys(self, *keys):
        self.run('send-keys', '-t', 'misc', *keys)

    def alive(self):
        return self.run('has-session', '-t', 'misc', check=False).returncode == 0

    def kill(self):
        self.run('kill-server', check=False)


@pytest.mark.ros
@pytest.mark.skipif(TMUX is None, reason='tmux is not installed (apt-get install tmux)')
def test_terminal_ui_keys_ratings_ndrt_chord_and_stop(tmp_path):
    cmd = [sys.executable, '-m', 'misc_logger_node.node', '--ros-args',
           '-p', 'session.participant_id:=P05', '-p', 'session.condition:=on-road',
           '-p', 'session.run_id:=tui-test', '-p', 'session.planned_duration_s:=600.0',
           '-p', 'prompt.period_s:=30.0', '-p', 'prompt.window_s:=10.0',
           '-p', f'output.dir:={tmp_path}', '-p', 'ui.mode:=terminal', '-p', 'beep.mode:=bell',
           '--log-level', 'warn']
    env_args = []
    for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'PATH', 'PYTHONPATH',
              'LD_LIBRARY_PATH', 'AMENT_PREFIX_PATH'):
        if k in os.environ:
            env_args += ['-e', f'{k}={os.environ[k]}']
    tmux = Tmux()
    try:
        tmux.run('new-session', '-d', '-s', 'misc', '-x', '110', '-y', '32', *env_args,
                 ' '.join(f"'{c}'" for c in cmd))
        screen = tmux.wait_for(r'RUNNING')
        assert 'P05' in screen and 'on-road' in screen and 'tui-test' in screen
        assert 'PROMPT 0: ASK FOR MISC NOW' in screen
        tmux.keys('3')
        tmux.wait_for(r'last MISC\s+3\b')
        tmux.keys('n')
        tmux.wait_for(r'NDRT count\s+1\b')
        tmux.keys('45')                                  # two keys at once
        tmux.wait_for(r"two keys at once \('4' and '5'\)")
        tmux.keys('x')
        tmux.wait_for(r"key 'x' is not a command")
        screen = tmux.screen()
        assert re.search(r'last MISC\s+3\b', screen), screen
        assert re.search(r'next prompt in\s+\d+ s', screen) or 'PROMPT 0' in screen
        tmux.keys('s')
        tmux.wait_for(r'STOP\? press s again')
        time.sleep(0.4)
        tmux.keys('s')
        screen = tmux.wait_for(r'RUN ENDED: TERMINATED \(stop_key\)')
        assert re.search(r'MISC_max 3\s+time to MISC_max 00:0\d\s+NDRT 1', screen), screen
        tmux.keys('C-c')
        deadline = time.monotonic() + 20
        while tmux.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not tmux.alive(), 'the node did not quit on Ctrl-C'
    finally:
        tmux.kill()
    doc = json.loads((tmp_path / 'tui-test_summary.json').read_text())
    s = doc['summary']
    assert (s['misc_max'], s['ndrt_count'], s['outcome'], s['end_reason']) == (
        3, 1, 'terminated', 'stop_key')
    assert doc['series'][0]['misc'] == 3 and doc['series'][0]['source'] == 'prompt'
    events = [json.loads(x) for x in (tmp_path / 'tui-test_events.jsonl').read_text().split('\n')
              if x]
    texts = ' | '.join(e.get('text', '') for e in events)
    assert "two keys at once ('4' and '5')" in texts and "key 'x' is not a command" in texts
    assert [e['channel'] for e in events if e['kind'] == 'rating'] == ['keyboard']


@pytest.mark.skipif(TMUX is None, reason='tmux is not installed (apt-get install tmux)')
def test_practice_command_runs_the_ui_without_ros(tmp_path):
    cmd = [sys.executable, '-m', 'road2track.cli', 'misc', 'practice', '--out', str(tmp_path),
           '--participant', 'P99', '--period', '2', '--window', '1', '--duration', '4',
           '--beep', 'none']
    tmux = Tmux()
    try:
        tmux.run('new-session', '-d', '-s', 'misc', '-x', '110', '-y', '32',
                 ' '.join(f"'{c}'" for c in cmd) + '; sleep 30')
        tmux.wait_for(r'RUNNING')
        tmux.keys('2')
        tmux.wait_for(r'last MISC\s+2\b')
        screen = tmux.wait_for(r'RUN ENDED: COMPLETED \(planned_duration\)')
        assert 'per minute: 2 2 2' in screen, screen
        tmux.keys('C-c')
        tmux.wait_for(r'practice run files: ')
    finally:
        tmux.kill()
    (summary,) = tmp_path.glob('P99-*_summary.json')
    doc = json.loads(summary.read_text())
    assert doc['summary']['outcome'] == 'completed' and doc['summary']['misc_max'] == 2


def test_render_shows_elapsed_next_prompt_last_rating_and_ndrt():
    clock = FakeClock()
    s = MiscSession(SessionMeta('P01', 'test-track', 1, 300.0, run_id='r1'),
                    LoggerSettings(), clock)
    text = '\n'.join(t for t, _ in render(s))
    assert 'WAITING: press Enter' in text
    s.key('\n')
    clock.advance(25.0)
    s.tick()
    s.submit(2, 'keypad')
    s.ndrt('service')
    clock.advance(10.0)
    s.tick()
    text = '\n'.join(t for t, _ in render(s))
    assert 'elapsed 00:35 of 05:00' in text and 'next prompt in   25 s' in text
    assert re.search(r'last MISC\s+2\s+at 00:25 \(10 s ago, keypad\)', text)
    assert re.search(r'NDRT count\s+1', text)
    clock.advance(26.0)
    s.tick()
    text = '\n'.join(t for t, _ in render(s))
    assert 'PROMPT 1: ASK FOR MISC NOW' in text
    assert 'per minute so far: - 2' in text          # minute 0 unanswered, minute 1 self-report


def test_split_keys_keeps_escape_sequences_whole():
    assert split_keys('3\x1b[An\x1bOP s') == ['3', '\x1b[A', 'n', '\x1bOP', ' ', 's']
