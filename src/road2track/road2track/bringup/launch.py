"""Start, watch and stop the suite's nodes as processes (no ``launch`` package needed).

Each node runs as its console script (``.venv/bin/<exe>``, a ``PATH`` entry, or
``<prefix>/lib/<package>/<exe>`` of an ament install) with ``--ros-args``, one or more
``--params-file`` and a per-run parameters file the launcher writes (so the exact parameters of
every run are on disk beside its logs). Output goes to ``<log_dir>/<name>.log``. Nodes are
stopped in reverse start order with SIGINT (their clean shutdown), then SIGTERM, then SIGKILL.
This module does not import rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Any

from recorder_node import recorder
from road2track.errors import Error


class LaunchError(Error, RuntimeError):
    """A node cannot be started, or died."""


@dataclass(frozen=True)
class NodeSpec:
    """One node to start.

    :param name: label for logs and messages (e.g. ``bridge``).
    :param executable: console script, e.g. ``can_bridge_node``.
    :param package: ROS package of the executable (to find it in an ament install).
    :param params_files: ROS parameter files, applied in order.
    :param parameters: per-run parameters, written to ``<log_dir>/<name>.params.yaml``.
    :param critical: the run cannot go on without this node (its death ends the run).
    :param node_name: ROS node name (``-r __node:=``); empty: the node's own.
    :param namespace: ROS namespace (``-r __ns:=``); empty: the root.
    :param arguments: command-line arguments before ``--ros-args``.
    :param remaps: ``(from, to)`` name remappings.
    :param prefix: command put in front (``launch-prefix``, e.g. ``xterm -e``).
    :param ros: a ROS node (``--ros-args`` and parameters); False for a plain program.
    """

    name: str
    executable: str
    package: str
    params_files: tuple[Path, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)
    critical: bool = True
    node_name: str = ''
    namespace: str = ''
    arguments: tuple[str, ...] = ()
    remaps: tuple[tuple[str, str], ...] = ()
    prefix: tuple[str, ...] = ()
    ros: bool = True


def find_executable(executable: str, package: str) -> str:
    """Return the path of a node's executable.

    :raises LaunchError: it is found nowhere (the message lists where it was looked for).
    """
    here = Path(sys.executable).parent / executable
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    found = shutil.which(executable)
    if found:
        return found
    looked = [str(here), 'PATH']
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            p = Path(prefix) / 'lib' / package / executable
            looked.append(str(p))
            if p.is_file() and os.access(p, os.X_OK):
                return str(p)
    raise LaunchError(f'node executable {executable} (package {package}) not found; looked in '
                      f'{", ".join(looked)}; run scripts/setup.sh or source the ROS install')


def config_dir(name: str = 'demo') -> Path:
    """Return the folder of the bundled parameter files ``config/<name>`` of road2track.

    :raises LaunchError: not installed and not in the source tree.
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        p = Path(prefix) / 'share' / 'road2track' / 'config' / name
        if prefix and p.is_dir():
            return p
    src = Path(__file__).resolve().parents[2] / 'config' / name
    if src.is_dir():
        return src
    raise LaunchError(f'no config/{name} folder of road2track (installed or in the source tree)')


def write_params_file(path: Path, parameters: Mapping[str, Any]) -> Path:
    """Write ``parameters`` as a ROS parameters file for any node name (``/**``)."""
    import yaml

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': dict(parameters)}},
                                   sort_keys=True))
    return path


@dataclass
class Running:
    """A started node."""

    spec: NodeSpec
    process: subprocess.Popen
    log_path: Path
    started: float


class Launcher:
    """Start nodes, notice when one dies, and stop them all; a context manager.

    :param log_dir: where ``<name>.log`` and ``<name>.params.yaml`` go.
    :param env: environment of the nodes (default: this process's, which keeps the test
        suite's ``ROS_DOMAIN_ID``).
    """

    def __init__(self, log_dir: str | os.PathLike, env: Mapping[str, str] | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault('PYTHONUNBUFFERED', '1')
        self.env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
        self.nodes: list[Running] = []
        self._reported: set[str] = set()
        self._repaired: dict[str, str] = {}  # recorder name -> what repair_recording said

    def command(self, spec: NodeSpec) -> list[str]:
        """Return the command line that starts ``spec``."""
        exe = spec.executable
        if spec.package or os.sep not in exe:
            exe = find_executable(spec.executable, spec.package)
        cmd = [*spec.prefix, exe, *spec.arguments]
        if not spec.ros:
            return cmd
        cmd.append('--ros-args')
        if spec.node_name:
            cmd += ['-r', f'__node:={spec.node_name}']
        if spec.namespace:
            cmd += ['-r', f'__ns:={spec.namespace}']
        for src, dst in spec.remaps:
            cmd += ['-r', f'{src}:={dst}']
        for f in spec.params_files:
            if not Path(f).is_file():
                raise LaunchError(f'{spec.name}: parameters file {f} does not exist')
            cmd += ['--params-file', str(f)]
        if spec.parameters:
            run_file = write_params_file(self.log_dir / f'{spec.name}.params.yaml',
                                         spec.parameters)
            cmd += ['--params-file', str(run_file)]
        return cmd

    def start(self, spec: NodeSpec) -> Running:
        """Start one node; its output goes to ``<log_dir>/<name>.log``."""
        if any(r.spec.name == spec.name for r in self.nodes):
            raise LaunchError(f'a node named {spec.name} is already running')
        cmd = self.command(spec)
        log_path = self.log_dir / f'{spec.name}.log'
        log = open(log_path, 'w')  # noqa: SIM115 - the child keeps writing to it
        log.write('$ ' + ' '.join(cmd) + '\n')
        log.flush()
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()
        running = Running(spec, proc, log_path, time.monotonic())
        self.nodes.append(running)
        return running

    def dead(self) -> list[Running]:
        """Return the nodes that have exited since they were started."""
        return [r for r in self.nodes if r.process.poll() is not None]

    def check(self) -> None:
        """Raise if a critical node has exited.

        :raises LaunchError: naming the node, its exit status and the end of its log.
        """
        for r in self.dead():
            repaired = self.repair_recording(r.spec.name)
            if r.spec.critical and r.spec.name not in self._reported:
                self._reported.add(r.spec.name)
                raise LaunchError(f'{r.spec.name} exited with status {r.process.returncode}'
                                  f'{"; " + repaired if repaired else ""}; last lines of '
                                  f'{r.log_path}:\n{self.tail(r.spec.name)}')

    def repair_recording(self, name: str) -> str:
        """After a recorder died (not a clean exit 0): repair its recording in place, once.

        The files the recorder left without their end (a ``kill -9``, a crash) are rewritten
        complete (:func:`recorder_node.recorder.repair`), so rosbags, ``ros2 bag`` and Foxglove
        open the bag as it is. Other nodes, running recorders and clean exits: nothing done.

        :returns: a sentence for the user ('' if there was nothing to do).
        """
        r = next((r for r in self.nodes if r.spec.name == name), None)
        if r is None or r.process.poll() in (0, None) or name in self._repaired:
            return self._repaired.get(name, '')
        path = recording_of(r.spec, r.log_path)
        if path is None:
            return ''

        try:
            fixed = recorder.repair(path)
        except (OSError, ValueError) as e:
            text = (f'its recording {path} could not be repaired ({e}); the suite reads it as '
                    f'it is, road2track record --recover {path} writes a complete copy')
        else:
            text = (f'its recording {path} was repaired in place ({len(fixed)} file(s) without '
                    f'an end, {sum(f["messages"] for f in fixed)} messages kept): rosbags, '
                    'ros2 bag and Foxglove open it' if fixed else
                    f'its recording {path} is complete')
        self._repaired[name] = text
        return text

    def tail(self, name: str, lines: int = 12) -> str:
        """Return the last ``lines`` lines of a node's log."""
        for r in self.nodes:
            if r.spec.name == name:
                text = r.log_path.read_text(errors='replace').splitlines()
                return '\n'.join('    ' + t for t in text[-lines:])
        return ''

    def stop(self, name: str, timeout_s: float = 10.0) -> int | None:
        """Stop one node (SIGINT, then SIGTERM, then SIGKILL); return its exit status."""
        for r in self.nodes:
            if r.spec.name == name:
                return _stop_process(r.process, timeout_s)
        return None

    def stop_all(self, timeout_s: float = 10.0, last: tuple[str, ...] = ()) -> dict[str, int]:
        """Stop every node in reverse start order, the ``last`` ones at the very end.

        A recorder that did not exit cleanly gets its recording repaired
        (:meth:`repair_recording`).
        """
        order = [r for r in reversed(self.nodes) if r.spec.name not in last]
        order += [r for r in self.nodes if r.spec.name in last]
        codes = {r.spec.name: _stop_process(r.process, timeout_s) for r in order}
        for name in codes:
            self.repair_recording(name)
        return codes

    def __enter__(self) -> Launcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


#: Executables whose recording the launcher repairs after a crash.
RECORDERS = ('recorder_node',)


def recording_of(spec: NodeSpec, log_path: Path | None = None) -> Path | None:
    """Return the recording a recorder node writes (its ``output.path``, else from its log).

    The recorder logs ``recording to <file>`` at its start; a bag's file ``<bag>/<bag>_0.mcap``
    gives the bag. None: not a recorder, or nothing recorded yet.
    """
    import re

    if Path(spec.executable).name not in RECORDERS:
        return None
    out = str(spec.parameters.get('output.path', '') or '')
    if out:
        return Path(out).expanduser()
    try:
        text = log_path.read_text(errors='replace') if log_path is not None else ''
    except OSError:
        return None
    m = re.search(r'recording to (\S+\.mcap)\b', text)
    if m is None:
        return None
    f = Path(m.group(1))
    return f.parent if f.name.startswith(f'{f.parent.name}_') else f


def _stop_process(proc: subprocess.Popen, timeout_s: float) -> int:
    if proc.poll() is not None:
        return proc.returncode
    for sig, wait in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 5.0),
                      (signal.SIGKILL, 5.0)):
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            return proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.wait()
