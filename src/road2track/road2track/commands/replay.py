"""``road2track replay``: play a recording's topics (and its CAN frames onto a bus)."""

from __future__ import annotations

import argparse
import sys

from recorder_node import check_splits, iter_raw, topics_of
from recorder_node.player_node import PlayerNode
from road2track.commands._options import finite_float, topic_pattern
from road2track_core import io as mcap_io
from road2track_core.io import bag
from road2track_ros import apply_vehicle_discovery

#: Slowest and fastest replay rate besides 0 (as fast as possible).
MIN_RATE, MAX_RATE = 1e-3, 1e3


def rate_value(text: str) -> float:
    """Parse ``--rate``: 0 (as fast as possible) or a finite rate 0.001 to 1000."""
    value = finite_float(0, MAX_RATE)(text)
    if 0 < value < MIN_RATE:
        raise argparse.ArgumentTypeError(f'expected 0 (as fast as possible) or {MIN_RATE:g} to '
                                         f'{MAX_RATE:g}, got {value:g}')
    return value


rate_value.__name__ = 'rate'

NAME = 'replay'
HELP = ('Play an MCAP recording at recorded timing: its topics onto the ROS graph and, with '
        '--can, its raw CAN frames onto a bus (vcan0, can0, or the remote default bus).')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('file', metavar='BAG|FILE.mcap',
                        help='recording to play: a rosbag2 bag directory or an MCAP file')
    parser.add_argument('more', nargs='*', metavar='FILE.mcap',
                        help='more files played after it as one recording (the split files '
                             'of one run: run_000.mcap run_001.mcap ...)')
    parser.add_argument('--rate', type=rate_value, default=1.0, metavar='R',
                        help='time scale: 2 plays twice as fast, 0 as fast as possible')
    parser.add_argument('--topics', nargs='+', default=[], metavar='TOPIC', type=topic_pattern,
                        help='publish only these topics (default: every recorded topic but '
                             '/rosout and /parameter_events)')
    parser.add_argument('-x', '--exclude', action='append', default=[], metavar='TOPIC',
                        type=topic_pattern,
                        help='topic not published (repeatable; name or re:<regex>)')
    parser.add_argument('--no-topics', action='store_true',
                        help='publish no topics (with --can: only the frames go out)')
    parser.add_argument('--can', metavar='CHANNEL',
                        help='put the recorded can/rx frames onto this bus: a SocketCAN '
                             'channel (vcan0, can0), "remote" (the suite\'s default bus, '
                             'ws://127.0.0.1:54701/) or virtual:NAME. The topics a bridge '
                             'derives from the bus (vehicle/state, can/rx, can/tx, '
                             'misc/keypad) are then not published')
    parser.add_argument('--can-url', default='ws://127.0.0.1:54701/', metavar='URL',
                        help='python-can-remote server for --can remote')
    parser.add_argument('--can-topic', action='append', default=[], metavar='TOPIC',
                        help='CanFrame topic(s) whose frames go onto the bus (default can/rx)')
    parser.add_argument('--can-time', choices=('log', 'stamp'), default='log',
                        help='frame timing: recorder receive time (default, in step with the '
                             'topics) or the frames\' bus time stamps')
    parser.add_argument('--no-clock', action='store_true',
                        help='do not publish /clock (by default the replay publishes the '
                             'recorded time on /clock, so nodes with use_sim_time:=true, e.g. '
                             'the MSDV monitor and the recorder, run on the recording\'s time '
                             'at any --rate)')
    parser.add_argument('--publish-bus-topics', action='store_true',
                        help='with --can, publish the recorded bus-derived topics as well')
    parser.add_argument('--delay', type=finite_float(0, 600), default=2.0, metavar='S',
                        help='wait after creating the publishers so that subscribers are '
                             'discovered before the first message [s] (default 2; more on a '
                             'busy machine)')
    parser.add_argument('--list', action='store_true',
                        help='list the recording\'s topics, message counts and metadata; '
                             'play nothing')
    parser.add_argument('-q', '--quiet', action='store_true', help='no progress lines')


def can_target(spec: str, url: str) -> tuple[str, str, str]:
    """Return ``(interface, channel, url)`` for a ``--can`` value.

    :raises ValueError: ``virtual:`` without a name.
    """
    if spec == 'remote':
        return 'remote', 'remote', url
    if spec.startswith('virtual:'):
        name = spec.split(':', 1)[1]
        if not name:
            raise ValueError('--can virtual:NAME: expected a channel name after "virtual:"')
        return 'virtual', name, url
    return 'socketcan', spec, url


def _list(path: str) -> int:
    from collections import Counter

    counts: Counter[str] = Counter()
    types: dict[str, str] = {}
    first = last = None
    damage: list[str] = []
    for m in iter_raw(path, on_damage=damage.append):
        counts[m.topic] += 1
        types[m.topic] = m.type_name
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)

    if mcap_io.is_complete(path):  # topics subscribed but silent are listed too
        for topic, type_name in topics_of(path).items():
            types.setdefault(topic, type_name)
    span = (last - first) * 1e-9 if first is not None else 0.0
    print(f'{path}: {sum(counts.values())} messages, {span:.1f} s'
          + ('' if mcap_io.is_complete(path) else '  (NOT closed cleanly: '
             + (damage[0] if damage else 'no index') + ')'))
    for topic in sorted(types):
        print(f'  {topic:32s} {counts[topic]:8d}  {types[topic]}')
    if mcap_io.is_complete(path):
        for name, record in mcap_io.read_metadata(path).items():
            if name != 'road2track.parameters':
                print(f'  [{name}] ' + ', '.join(f'{k}={v}' for k, v in record.items()))
    return 0


def run(args: argparse.Namespace) -> int:
    """Play the recording to its end (or Ctrl-C)."""
    try:
        files = _recording_files(args.file, args.more)
        args.file, args.more = files[0], files[1:]
        overrides = None if args.list else _player_overrides(args)
    except (OSError, ValueError) as e:  # bag.BagError and McapReadError are ValueErrors
        print(f'road2track replay: {e}', file=sys.stderr)
        return 2
    if overrides is None:
        return max(_list(f) for f in files)
    summary = _play(overrides, args.quiet)
    if summary is None:
        return 2
    published, frames, errors, damage, late = summary
    print(f'replayed {published} messages and {frames} CAN frames from {args.file} '
          f'(max lateness {late * 1e3:.1f} ms)')
    if errors:
        print(f'road2track replay: {errors} CAN frames could not be sent', file=sys.stderr)
    if damage:
        print(f'road2track replay: {damage}', file=sys.stderr)
    return 1 if errors else 0


def _recording_files(first: str, more: list[str]) -> list[str]:
    """The MCAP files to play (a rosbag2 bag directory stands for its files), checked.

    :raises ValueError: not a bag, not an MCAP file, or damaged with nothing readable.
    :raises OSError: a file does not exist or cannot be read.
    """
    import os

    files = [str(f) for f in bag.expand([first, *more])]
    for f in files:
        if not os.path.isfile(f):
            raise FileNotFoundError(f'no such file: {f}')
        mcap_io.check_mcap(f)
        if not mcap_io.is_complete(f) and not mcap_io.topic_types(f):
            raise mcap_io.McapReadError(
                f'{f}: not closed cleanly and no topic is readable before the damage; '
                'nothing to replay')
    if len(files) > 1:
        check_splits(files)  # one run's splits only: unrelated recordings are refused
    return files


def _player_overrides(args: argparse.Namespace) -> dict:
    """The player node's parameters from the options.

    :raises ValueError: a bad ``--can`` value.
    """
    overrides = {'bag.path': args.file, 'bag.paths': list(args.more) or [''],
                 'rate': float(args.rate),
                 'topics': list(args.topics) or [''],
                 'exclude_topics': list(args.exclude) + (['re:.*'] if args.no_topics else [])
                 or [''],
                 'start_delay_s': float(args.delay),
                 'can.publish_bus_topics': bool(args.publish_bus_topics),
                 'can.time_source': args.can_time,
                 'clock.publish': not args.no_clock}
    if args.can:
        iface, channel, url = can_target(args.can, args.can_url)
        overrides.update({'can.interface': iface, 'can.channel': channel,
                          'can.remote_url': url})
        if args.can_topic:
            overrides['can.topics'] = list(args.can_topic)
    return overrides


def _sigterm_as_interrupt() -> None:
    """Let SIGTERM stop the replay as Ctrl-C does: the player closed, the summary printed."""
    import signal

    def stop(signum: int, _frame: object) -> None:
        print(f'road2track replay: stopped by {signal.Signals(signum).name} before the end of '
              f'the recording', file=sys.stderr)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)


def _play(overrides: dict, quiet: bool) -> tuple | None:
    """Run a player node to the recording's end (or Ctrl-C), printing progress.

    :returns: ``(published, frames sent, frame errors, damage, max lateness [s])``, or None
        when the node could not be created (the reason printed) or was interrupted first.
    """
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException

    apply_vehicle_discovery()
    rclpy.init()
    _sigterm_as_interrupt()
    node = None
    try:
        try:
            node = PlayerNode(overrides)
        except (ValueError, OSError, KeyError) as e:
            print(f'road2track replay: {e}', file=sys.stderr)
            return None
        node.start()
        next_print = time.monotonic() + 2.0
        while rclpy.ok() and not node.wait(0.1):
            rclpy.spin_once(node, timeout_sec=0.0)
            if not quiet and time.monotonic() >= next_print:
                played, total = node.progress
                print(f'[replay] {played:7.1f} / {total:.1f} s  {node.published} messages, '
                      f'{node.frames_sent} CAN frames', file=sys.stderr)
                next_print += 2.0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a bug; a signal's shutdown between the loop's check and spin_once is not
    finally:
        summary = None
        if node is not None:
            summary = (node.published, node.frames_sent, node.frame_errors, node.damage,
                       node.max_lateness_s)
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return summary
