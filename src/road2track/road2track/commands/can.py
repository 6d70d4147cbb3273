"""``road2track can``: check a car's CAN mapping offline, serve the default CAN bus.

* ``road2track can decode LOG [--dbc DBC] [--mapping YAML] [--csv OUT]`` decodes a candump or
  python-can log into vehicle-state rows with the bridge's own checks and prints a summary
  (states, rejected frames by kind, implausible values per field, timeouts, a sign-consistency
  check of the mapping).  ``--csv`` never overwrites an input (the log, the mapping, the DBC)
  and is written through a temporary file.  A BLF cut short is an error unless
  ``--allow-truncated``.
* ``road2track can serve [--host H] [--port P]`` serves a virtual CAN bus over
  python-can-remote (the bridge's default ``bus.interface: remote``) until Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import sys

from can_bridge_node import (
    Error,
    TruncatedLogError,
    decode_frames,
    is_suite_mapping,
    load_mapping,
    own_id_collisions,
    read_log,
    suite_ids,
    write_states_csv,
)
from road2track_core import ConfigError
from road2track_core.can import CanError, TransportError, start_remote_server, suite_codec

NAME = 'can'
HELP = 'CAN tools: decode a log with a mapping (check a new car), serve the default bus'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``decode`` and ``serve`` sub-commands."""
    sub = parser.add_subparsers(dest='can_command', metavar='SUBCOMMAND', required=True)
    d = sub.add_parser('decode', help='decode a candump / python-can log into vehicle states',
                       description='Decode a CAN log (candump -L, candump -ta, .asc, .blf, .csv, '
                                   '.trc, .mf4, .db; also gzipped) into vehicle-state rows, with '
                                   'the checks the bridge applies on the car (DLC, checksum, '
                                   'counter, plausibility, enforced DBC ranges).')
    d.add_argument('log', help='the log file')
    d.add_argument('--dbc', default=None, help="DBC file (default: the mapping's dbc entry); "
                                               'opendbc:NAME.dbc for an opendbc DBC')
    d.add_argument('--mapping', default='mapping_road2track.yaml',
                   help='YAML mapping (bundled name or path; default %(default)s)')
    d.add_argument('--csv', default=None, metavar='OUT',
                   help='write the states to this CSV (an existing file is replaced whole; '
                        'never an input)')
    d.add_argument('--allow-truncated', action='store_true',
                   help='decode the frames of a BLF log cut short (a warning, not an error)')
    s = sub.add_parser('serve', help='serve a virtual CAN bus over python-can-remote',
                       description='Serve a virtual CAN bus on a loopback websocket: the '
                                   'default bus of the bridge and the simulated vehicle where '
                                   'the kernel has no SocketCAN. Runs until Ctrl-C.')
    s.add_argument('--host', default='127.0.0.1', help='address (default %(default)s; '
                                                       'loopback only)')
    s.add_argument('--port', type=int, default=54701, help='port (default %(default)s)')


def run(args: argparse.Namespace) -> int:
    """Run the chosen sub-command; 0 on success, 2 on bad input."""
    if args.can_command == 'serve':
        return _serve(args)
    return _decode(args)


def _same_file(a: str, b: object) -> bool:
    import os

    try:
        return os.path.samefile(a, str(b))
    except OSError:
        return False


def _decode(args: argparse.Namespace) -> int:

    problem = _csv_target_problem(args.csv)
    if problem:
        return _decode_failed(problem)
    try:
        mapping = load_mapping(args.mapping, dbc=args.dbc)
        problem = _overwrites_input(args, mapping)
        if problem:
            return _decode_failed(problem)
        result, truncated = _decode_log(args.log, mapping)
    except (Error, ConfigError, CanError, OSError) as e:
        return _decode_failed(e)
    if truncated is not None and not args.allow_truncated:
        return _decode_failed(f'{truncated} (--allow-truncated decodes the '
                              f'{truncated.frames_read} frames read)')
    if truncated is not None:
        print(f'warning: {truncated}; decoded the {truncated.frames_read} frames read',
              file=sys.stderr)
    _print_decoded(args.log, mapping, result)
    _print_own_ids(mapping, result)
    if not result.states:
        return _decode_failed(f'{args.log}: 0 vehicle states: {_why_no_states(mapping, result)}')
    _print_sign_check(result.consistency())
    if args.csv:
        try:
            n = write_states_csv(result.states, args.csv)
        except OSError as e:
            return _decode_failed(f'--csv {args.csv}: cannot write: {e.strerror or e}')
        print(f'wrote {n} rows to {args.csv}')
    return 0


def _decode_failed(text: object) -> int:
    print(f'road2track can decode: {text}', file=sys.stderr)
    return 2


def _csv_target_problem(csv: str | None) -> str | None:
    """What is wrong with ``--csv`` as an output file name (before anything is read), or None."""
    from pathlib import Path

    if not csv:
        return None
    out = Path(csv)
    if out.is_dir():
        return f'--csv {csv}: is a folder; expected a CSV file name'
    if not out.parent.resolve().is_dir():
        return f'--csv {csv}: the folder {out.parent} does not exist'
    return None


def _overwrites_input(args: argparse.Namespace, mapping) -> str | None:
    """The refusal when ``--csv`` names an input (the log, the mapping, the DBC), or None."""
    if not args.csv:
        return None
    for what, path in (('the log', args.log), ('the mapping', mapping.source),
                       ('the DBC', mapping.dbc_path)):
        if _same_file(args.csv, path):
            return (f'--csv {args.csv} is {what}; refusing to overwrite an input '
                    f'(give another output file)')
    return None


def _decode_log(log: str, mapping):
    """Decode ``log`` with ``mapping``; return (result, the TruncatedLogError or None).

    A BLF cut short is decoded as far as it goes; the caller decides whether that is enough.
    """
    cut: list[TruncatedLogError] = []

    def frames():  # noqa: ANN202 - a BLF cut short: decode what it holds, then decide
        try:
            yield from read_log(log)
        except TruncatedLogError as e:
            cut.append(e)

    result = decode_frames(frames(), mapping)
    return result, (cut[0] if cut else None)


_COUNTERS = ('frames_rx', 'frames_accepted', 'ignored', 'dlc_errors', 'crc_errors',
             'counter_errors', 'range_errors', 'plausibility_errors', 'decode_errors',
             'frames_lost', 'error_frames', 'bus_off', 'timeouts', 'stale_fields')


def _print_decoded(log: str, mapping, result) -> None:
    """Print what was decoded: states, their rate, the decoder's counters."""
    c = result.decoder.counts
    print(f'log      {log}')
    print(f'mapping  {mapping.source} (DBC {mapping.dbc_path.name}, trigger {mapping.trigger})')
    if mapping.unavailable:
        print(f'not on this bus (NaN): {", ".join(mapping.unavailable)}')
    print(f'states   {len(result.states)}   keypad ratings {len(result.keypad)}')
    if result.states:
        _print_span(result)
    for k in _COUNTERS:
        print(f'  {k:16s} {c[k]}')
    for k in sorted(c):
        if k.startswith('implausible_') and c[k]:
            print(f'    {k:29s} {c[k]}')
    if result.decoder.last_error:
        print(f'last rejected: {result.decoder.last_error}')


def _print_span(result) -> None:
    """Print the states' time span and rate (from the earliest and latest stamp)."""
    stamps = [st.stamp_s for st in result.states]
    t0, t1 = min(stamps), max(stamps)
    rate = (len(stamps) - 1) / (t1 - t0) if t1 > t0 else math.nan
    print(f'span     {t1 - t0:.3f} s   state rate {rate:.1f} Hz')
    if result.steps_back:
        n = result.steps_back
        print(f'note: the time stamps are out of order: {n} frame{"s" if n != 1 else ""} '
              f'stamped earlier than the frame before (by up to '
              f'{result.largest_step_back_s:.3f} s); span and rate are from the earliest and '
              f'latest state')


def _ids_text(keys, limit: int = 6) -> str:
    """``0x101, 0x0CF00400 (ext), ...`` of ``(id, extended)`` keys."""
    keys = list(keys)
    text = ', '.join(f'0x{i:08X} (ext)' if ext else f'0x{i:03X}' for i, ext in keys[:limit])
    return text + (f' and {len(keys) - limit} more' if len(keys) > limit else '')


def _why_no_states(mapping, result) -> str:
    """Why a decode produced no vehicle state, in one sentence."""
    msgs = {}
    for name in mapping.messages:
        m = mapping.codec.message(name)
        msgs[(m.frame_id, bool(m.is_extended_frame))] = name
    listed = ', '.join(f'{n} ({_ids_text([k])})' for k, n in msgs.items())
    n = sum(result.ids.values())
    if not n:
        return 'the log holds no CAN frames'
    trigger = mapping.codec.message(mapping.trigger)
    tkey = (trigger.frame_id, bool(trigger.is_extended_frame))
    if not set(msgs) & set(result.ids):
        seen = [k for k, _ in result.ids.most_common()]
        if all(ext for _, ext in seen) and not any(ext for _, ext in msgs):
            return (f'the log holds only extended (29-bit) ids ({n} frames: {_ids_text(seen)}), '
                    f'the mapping\'s messages are standard ids: {listed}; another bus or '
                    f'another car?')
        return (f'none of the mapping\'s messages ({listed}) is in the log ({n} frames on '
                f'{len(seen)} other ids: {_ids_text(seen)}); another car or another bus?')
    if tkey not in result.ids:
        return (f'the trigger message {mapping.trigger} ({_ids_text([tkey])}) is not in the log '
                f'(the log has {", ".join(msgs[k] for k in msgs if k in result.ids)})')
    c = result.decoder.counts
    bad = ', '.join(f'{k} {c[k]}' for k in ('dlc_errors', 'crc_errors', 'counter_errors',
                                           'resync_frames', 'range_errors',
                                           'plausibility_errors', 'decode_errors') if c[k])
    return (f'all {result.ids[tkey]} frames of the trigger {mapping.trigger} were rejected '
            f'({bad or "none counted"}); last rejected: {result.decoder.last_error or "-"}')


def _print_own_ids(mapping, result) -> None:
    """Report the car's messages and the log's frames on the suite's own CAN ids."""
    if is_suite_mapping(mapping):
        return
    for dbc_msg, suite in own_id_collisions(mapping):
        print(f'own ids: the DBC\'s {dbc_msg} is on {suite}, the suite\'s own id: the bridge '
              f'refuses this mapping (list {dbc_msg} under absent_messages if the car does '
              f'not send it)')
    suite_c = _suite_codec()
    for key, suite in suite_ids(sent_only=mapping.keypad is not None).items():
        n = result.ids.get(key, 0)
        if not n:
            continue
        lengths = sorted(result.lengths.get(key, ()))
        want = suite_c.message(key[0], key[1]).length
        span = result.last_s - result.first_s
        rate = f', {n / span:.1f} per second' if span > 0 else ''
        print(f'own ids: {n} frames on {suite} (lengths {lengths}{rate}; the suite sends '
              f'{want} bytes)')
    if result.decoder.counts['foreign_frames']:
        print(f'own ids: {result.decoder.counts["foreign_frames"]} frames on the suite\'s own '
              f'ids came from another sender (the bridge raises a fault on them): '
              f'{result.decoder.foreign_fault}')


def _suite_codec():

    return suite_codec()


def _print_sign_check(cons: dict[str, float]) -> None:
    """Print the check a_y = k v r of the mapping's signs (k near 1 when they are right)."""
    k = cons['slope']
    if math.isnan(k):
        print('sign check: too little turning in the log to check the signs of a_y and r')
        return
    verdict = ('OK' if 0.5 < k < 1.5 else 'WRONG SIGN of a_y or yaw rate?' if k < -0.5
               else 'unclear (check units and scale)')
    print(f'sign check: a_y = {k:+.2f} * v * r over {int(cons["samples"])} turning samples '
          f'({100 * cons["same_sign"]:.0f} % same sign): {verdict}')


def _serve(args: argparse.Namespace) -> int:

    try:
        server = start_remote_server(host=args.host, port=args.port)
    except TransportError as e:
        print(f'road2track can serve: {e}', file=sys.stderr)
        return 2
    print(f'serving a virtual CAN bus at {server.url} (Ctrl-C to stop)', flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0
