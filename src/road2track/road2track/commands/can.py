"""``road2track can``: check a car's CAN mapping offline, serve the default CAN bus.

* ``road2track can decode LOG [--dbc DBC] [--mapping YAML] [--csv OUT]`` decodes a candump or
  python-can log into vehicle-state rows with the bridge's own checks and prints a summary
  (states, rejected frames by kind, timeouts, a sign-consistency check of the mapping).
* ``road2track can serve [--host H] [--port P]`` serves a virtual CAN bus over
  python-can-remote (the bridge's default ``bus.interface: remote``) until Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import sys

NAME = 'can'
HELP = 'CAN tools: decode a log with a mapping (check a new car), serve the default bus'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``decode`` and ``serve`` sub-commands."""
    sub = parser.add_subparsers(dest='can_command', metavar='SUBCOMMAND', required=True)
    d = sub.add_parser('decode', help='decode a candump / python-can log into vehicle states',
                       description='Decode a CAN log (candump -L, candump -ta, .asc, .blf, .csv, '
                                   '.trc, .mf4) into vehicle-state rows, with the checks the '
                                   'bridge applies on the car (DLC, CRC, counter, range).')
    d.add_argument('log', help='the log file')
    d.add_argument('--dbc', default=None, help="DBC file (default: the mapping's dbc entry); "
                                               'opendbc:NAME.dbc for an opendbc DBC')
    d.add_argument('--mapping', default='mapping_road2track.yaml',
                   help='YAML mapping (bundled name or path; default %(default)s)')
    d.add_argument('--csv', default=None, metavar='OUT', help='write the states to this CSV')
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


def _decode(args: argparse.Namespace) -> int:
    from can_bridge_node.errors import Error
    from can_bridge_node.logs import decode_frames, read_log, write_states_csv
    from can_bridge_node.mapping import load_mapping

    try:
        mapping = load_mapping(args.mapping, dbc=args.dbc)
        result = decode_frames(read_log(args.log), mapping)
    except (Error, OSError) as e:
        print(f'road2track can decode: {e}', file=sys.stderr)
        return 2
    c = result.decoder.counts
    print(f'log      {args.log}')
    print(f'mapping  {mapping.source} (DBC {mapping.dbc_path.name}, trigger {mapping.trigger})')
    print(f'states   {len(result.states)}   keypad ratings {len(result.keypad)}')
    if result.states:
        t0, t1 = result.states[0].stamp_s, result.states[-1].stamp_s
        rate = (len(result.states) - 1) / (t1 - t0) if t1 > t0 else math.nan
        print(f'span     {t1 - t0:.3f} s   state rate {rate:.1f} Hz')
    for k in ('frames_rx', 'frames_accepted', 'ignored', 'dlc_errors', 'crc_errors',
              'counter_errors', 'range_errors', 'decode_errors', 'frames_lost', 'error_frames',
              'bus_off', 'timeouts', 'stale_fields'):
        print(f'  {k:16s} {c[k]}')
    if result.decoder.last_error:
        print(f'last rejected: {result.decoder.last_error}')
    cons = result.consistency()
    k = cons['slope']
    if math.isnan(k):
        print('sign check: too little turning in the log to check the signs of a_y and r')
    else:
        verdict = ('OK' if 0.5 < k < 1.5 else 'WRONG SIGN of a_y or yaw rate?' if k < -0.5
                   else 'unclear (check units and scale)')
        print(f'sign check: a_y = {k:+.2f} * v * r over {int(cons["samples"])} turning samples '
              f'({100 * cons["same_sign"]:.0f} % same sign): {verdict}')
    if args.csv:
        n = write_states_csv(result.states, args.csv)
        print(f'wrote {n} rows to {args.csv}')
    return 0


def _serve(args: argparse.Namespace) -> int:
    from can_bridge_node.errors import TransportError
    from can_bridge_node.transport import start_remote_server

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
