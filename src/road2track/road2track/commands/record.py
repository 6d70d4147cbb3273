"""``road2track record``: record topics to one crash-safe MCAP file, or repair a cut-off one."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from recorder_node import recover
from recorder_node.node import RecorderNode
from road2track.commands._options import bounded_int, duration, finite_float, topic_pattern
from road2track_core.io import check_mcap
from road2track_core.io.files import check_outputs
from road2track_ros import apply_vehicle_discovery
from road2track_ros.node_main import CONFIG_ERRORS, PARAMS_FILES, NodeArgsError, check_node_args

NAME = 'record'
HELP = ('Record topics (all by default) to a crash-safe MCAP file with the session metadata; '
        '--recover FILE repairs a file cut short by a crash or power loss.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('topics', nargs='*', metavar='TOPIC', type=topic_pattern,
                        help='topics to record (names or re:<regex>); default every topic')
    parser.add_argument('-o', '--output', metavar='BAG|FILE.mcap',
                        help='rosbag2 bag directory to write (default recordings/road2track_'
                             '<UTC>), or a loose FILE.mcap; with --recover, the repaired file '
                             '(default FILE.recovered.mcap, BAG_recovered for a bag)')
    parser.add_argument('-x', '--exclude', action='append', default=[], metavar='TOPIC',
                        type=topic_pattern,
                        help='topic never recorded (repeatable; name or re:<regex>)')
    parser.add_argument('--split-size', type=finite_float(0, 1e6), default=0.0, metavar='MB',
                        help='start a new file (FILE_000.mcap, FILE_001.mcap, ...) beyond this '
                             'size [MB]')
    parser.add_argument('--split-duration', type=duration(0), default=0.0, metavar='S',
                        help='start a new file after this many seconds')
    parser.add_argument('--duration', type=duration(0), default=0.0, metavar='S',
                        help='stop after this many seconds (default: until Ctrl-C)')
    g = parser.add_argument_group('session metadata (road2track.session; the session topic '
                                  'fills what is not given)')
    g.add_argument('--participant', default='', metavar='ID', help='participant id, e.g. P33')
    g.add_argument('--condition', default='', help='on-road, test-track or generated')
    g.add_argument('--session-number', type=bounded_int(0, 2**31 - 1), default=0, metavar='N')
    g.add_argument('--run-id', default='', metavar='ID')
    g.add_argument('--planned-duration', type=duration(0), default=0.0, metavar='S',
                   help='planned ride length [s]')
    s = parser.add_argument_group('storage')
    s.add_argument('--chunk-interval', type=finite_float(0.05, 1.0), default=0.5, metavar='S',
                   help='write and fsync a chunk at least this often; the most a crash can '
                        'lose [s] (0.05-1.0, default 0.5)')
    s.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    s.add_argument('--no-fsync', action='store_true',
                   help='do not fsync chunks (only on a throw-away disk)')
    s.add_argument('--params-file', action='append', default=[], metavar='YAML',
                   help='ROS parameters file for the recorder node (repeatable)')
    parser.add_argument('--recover', metavar='FILE',
                        help='rewrite FILE (cut short by kill -9, a crash or power loss) as a '
                             'complete indexed MCAP file, or a bag directory as BAG_recovered '
                             '(files and metadata.yaml); FILE itself is not changed')
    parser.add_argument('-q', '--quiet', action='store_true', help='no progress lines')


def _recover(args: argparse.Namespace) -> int:
    from pathlib import Path

    src = Path(args.recover)
    out = args.output or src.with_name(f'{src.stem}.recovered.mcap')
    if src.is_dir():  # a rosbag2 bag: every file rewritten, metadata.yaml rebuilt
        out = args.output or src.with_name(f'{src.name}_recovered')
    try:
        if not src.is_dir():
            check_mcap(src)
            check_outputs([('-o', out)], inputs=[src])
        elif not Path(out).exists():  # (an existing bag folder: recover refuses it)
            check_outputs([('-o', out)], input_folders=[src])
        r = recover(src, out)
    except (OSError, ValueError) as e:
        print(f'road2track record --recover: {e}', file=sys.stderr)
        return 2
    span = ''
    if r['first_time_ns'] is not None:
        span = f', {(r["last_time_ns"] - r["first_time_ns"]) * 1e-9:.1f} s'
    state = 'was complete' if r['complete'] else f'was cut short ({r["stopped_at"]})'
    print(f'{args.recover} {state}: {r["messages"]} messages on {r["channels"]} topics'
          f'{span}, {r["metadata"]} metadata records -> {r["output"]}')
    return 0


def run(args: argparse.Namespace) -> int:
    """Record until Ctrl-C (or ``--duration``), or repair a file with ``--recover``."""
    if args.recover:
        return _recover(args)
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    try:
        overrides = _overrides(args)
        ros_args = _ros_args(args.params_file)
    except (ValueError, NodeArgsError) as e:
        print(f'road2track record: {e}', file=sys.stderr)
        return 2
    apply_vehicle_discovery()
    rclpy.init(args=ros_args if len(ros_args) > 1 else None)
    node = None
    try:
        try:
            node = RecorderNode(overrides)
        except CONFIG_ERRORS as e:
            print(f'road2track record: {e}', file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        _record(node, executor, args)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stats = None
        if node is not None:
            stats = node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        PARAMS_FILES.clear()
    if stats is None:
        return 2
    for f in stats.files:
        print(f)
    if stats.lost_upstream:
        print(f'road2track record: {stats.lost_upstream} messages were lost by the middleware '
              f'before the recorder got them', file=sys.stderr)
    return 1 if stats.dropped or stats.lost_upstream else 0


def _ros_args(params_files: list[str]) -> list[str]:
    """Return the recorder's ROS arguments.

    :raises road2track_ros.node_main.NodeArgsError: a ``--params-file`` is missing or malformed
        (one line naming it and the line, not rcl's traceback).
    """
    ros_args = ['--ros-args']
    for f in params_files:
        ros_args += ['--params-file', f]
    check_node_args(ros_args, has_program=False)
    return ros_args


def _overrides(args: argparse.Namespace) -> dict:
    """Return the recorder node's parameters from the options.

    :raises ValueError: ``-o`` exists, or its folder cannot take a new file (checked before ROS
        starts).
    """
    overrides = {
        'topics': list(args.topics) or [''], 'exclude_topics': list(args.exclude) or [''],
        'storage.max_bag_size_bytes': int(args.split_size * 1e6),
        'storage.max_bag_duration_s': float(args.split_duration),
        'storage.chunk_interval_s': float(args.chunk_interval),
        'storage.compression': args.compression, 'storage.fsync': not args.no_fsync,
        'session.participant_id': args.participant, 'session.condition': args.condition,
        'session.session_number': int(args.session_number), 'session.run_id': args.run_id,
        'session.planned_duration_s': float(args.planned_duration),
    }
    if args.output:
        from pathlib import Path

        out = Path(args.output)
        if out.is_file():
            raise ValueError(f'-o {out}: exists; a recording is never overwritten, choose '
                             'a new name')
        if not out.exists():
            check_outputs([('-o', out)])  # its folder takes a new file
        overrides['output.path'] = args.output
    return overrides


def _record(node: Any, executor: Any, args: argparse.Namespace) -> None:
    """Spin the recorder until ``--duration`` (or Ctrl-C), printing a status every 5 s."""
    import time

    import rclpy

    start = time.monotonic()
    next_print = start + 5.0
    last_written = 0
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.2)
        now = time.monotonic()
        if args.duration and now - start >= args.duration:
            break
        if not args.quiet and now >= next_print:
            s = node.stats()
            print(f'[record] {now - start:6.0f} s  {s.written} messages '
                  f'({(s.written - last_written) / 5.0:.0f}/s), {s.queued} queued, '
                  f'{s.dropped + s.lost_upstream} lost -> {s.files[-1] if s.files else "-"}',
                  file=sys.stderr)
            last_written = s.written
            next_print += 5.0
