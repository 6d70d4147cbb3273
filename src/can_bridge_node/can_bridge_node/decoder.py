"""The receive side of the bridge: checked frames -> vehicle states and keypad ratings.

:class:`BusDecoder` is fed every received frame.  Frames of messages the mapping does not list
are counted as ignored without decoding (a production bus carries many).  A listed message is
checked — DLC, checksum, enforced DBC ranges (:meth:`road2track_core.can.codec.Codec.decode`),
its alive counter, then the plausibility range of every state field it carries (SI,
:attr:`FieldMap.plausible`) — and a frame that fails any check is counted by kind
(implausible values also per field) and never used.  Standard and extended ids are different
messages.  After start-up, a timeout or a counter error a message's counter is
resynchronised: its first frame only seeds the counter, the next one in sequence is used.
Each accepted frame of the trigger message produces one :class:`DecodedState` stamped with
that frame's time stamp, combining the latest accepted values of the other listed messages if
they are fresh (else those fields are NaN and counted as stale).  Timeouts are supervised on
the receiver's monotonic clock.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time

from can_bridge_node.mapping import (
    EXTRA_FIELDS,
    FIELDS,
    POSE,
    FieldMap,
    VehicleMapping,
    is_suite_mapping,
    suite_ids,
)
from road2track_core.can import FrameError, suite_codec

#: SocketCAN error-frame class bits (linux/can/error.h), in the frame's CAN id
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_LOSTARB = 0x002
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_TRX = 0x010
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100

#: the counter keys of :attr:`BusDecoder.counts`, with what they mean
COUNT_KEYS = {
    'frames_rx': 'frames received (all ids, error frames included)',
    'frames_accepted': 'frames of listed messages that passed every check',
    'ignored': 'frames of ids the mapping does not list (not decoded)',
    'dlc_errors': 'frames with a data length other than the DBC length',
    'crc_errors': 'frames whose CRC does not match',
    'counter_errors': 'frames with a repeated or out-of-window alive counter',
    'range_errors': 'frames with a signal outside its enforced DBC range',
    'plausibility_errors': 'frames with a state field outside its plausibility range '
                           '(per field: implausible_<field>)',
    'decode_errors': 'frames cantools could not decode',
    'frames_lost': 'frames missing between accepted alive-counter values',
    'resync_frames': 'frames used only to (re)synchronise the alive counter',
    'error_frames': 'CAN error frames',
    'bus_off': 'error frames reporting bus-off',
    'states': 'vehicle states produced',
    'stale_fields': 'state fields left NaN because their message was stale',
    'keypad_events': 'keypad ratings accepted',
    'keypad_repeats': 'keypad frames repeating an accepted press (same counter)',
    'timeouts': 'message timeouts (a listed message stopped arriving)',
    'foreign_frames': "frames on one of the suite's own ids from another sender (a length "
                      'the suite never sends, a rate no keypad produces, or an id the suite '
                      'sends itself); never used',
}

#: Most keypad frames in any second: a person pressing keys, each press sent a few times. More
#: is another sender on the keypad's id (a car's cyclic message sends 10-100 per second)
KEYPAD_MAX_FRAMES_PER_S = 20
#: A foreign sender's fault ends after this long without a foreign frame [s]
FOREIGN_QUIET_S = 5.0


@dataclass
class DecodedState:
    """One vehicle state in SI units (REP 103), plain Python.

    :param stamp_s: the trigger frame's bus time stamp [s].
    :param sequence: running frame sequence (alive-counter steps, lost frames included).
    :param values: VehicleState field -> value (NaN where not mapped or stale).
    :param has_pose: x_m, y_m, heading_rad are valid.
    :param extra: path-follower feedback (``follow_index``, ``engaged``, ...), when mapped.
    """

    stamp_s: float
    sequence: int
    values: dict[str, float]
    has_pose: bool
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class KeypadEvent:
    """One MISC rating entered on the CAN keypad."""

    stamp_s: float
    value: int
    counter: int | None


class _MsgState:
    """What the decoder knows of one listed message (updated per accepted frame)."""

    __slots__ = ('counter', 'signals', 'values', 'stamp_s', 'rx_time', 'timed_out', 'seen',
                 'synced')

    def __init__(self) -> None:
        self.counter: int | None = None
        self.signals: dict[str, float] | None = None
        self.values: dict[str, float] = {}
        self.stamp_s = -math.inf
        self.rx_time = -math.inf
        self.timed_out = False
        self.seen = False
        self.synced = False


@dataclass(frozen=True)
class _Rx:
    """A listed message as the receive path needs it (built once per decoder)."""

    name: str
    st: _MsgState
    check: Callable[[bytes], tuple[dict[str, float], int | None]]
    mod: int
    jump: int
    #: (field, value getter, plausible low, high, the field's map) per mapped field
    fields: tuple[tuple[str, Callable[[dict[str, float]], float], float, float, FieldMap], ...]
    trigger: bool


#: a state with no field known
_NAN_STATE = {f: math.nan for f in FIELDS}
_X, _Y, _HEADING = POSE
_finite = math.isfinite


class BusDecoder:
    """Stateful decoder of one vehicle bus (see the module docstring).

    :param mapping: the loaded YAML mapping (codec, trigger, timing, fields).
    :param suite_keypad: when the mapping has no keypad section, decode the suite's keypad
        frame (``R2T_Keypad`` of road2track.dbc) anyway, unless the mapping's DBC uses its id
        (so a production DBC such as VW MQB still gets the experimenter's keypad).
    :param own_frames_expected: the frames include the suite's own (an offline decode of a
        test-track log): a valid suite frame on one of the suite's ids is not a foreign
        sender.  On the bus the bridge never receives its own frames, so any frame there is.
    """

    def __init__(self, mapping: VehicleMapping, suite_keypad: bool = True,
                 own_frames_expected: bool = False) -> None:
        self.mapping = mapping
        self.codec = mapping.codec
        self.counts: Counter[str] = Counter({k: 0 for k in COUNT_KEYS})
        for f in mapping.fields:
            if f in FIELDS:
                self.counts[f'implausible_{f}'] = 0
        #: per-kind count of the last rejection reasons, for diagnostics
        self.last_error: str = ''
        self._msgs = {name: _MsgState() for name in mapping.messages}
        self._ids: dict[tuple[int, bool], str] = {}
        for n in mapping.messages:
            m = mapping.codec.message(n)
            self._ids[(m.frame_id, bool(m.is_extended_frame))] = n
        self._init_keypad(mapping, suite_keypad)
        self._init_foreign(mapping, own_frames_expected)
        self._sequence = 0
        self._init_rx(mapping)
        self._has_pose = mapping.has_pose
        self.last_rx_time = -math.inf
        self.last_accepted_time = -math.inf
        self._epoch = time.monotonic()

    def _init_keypad(self, mapping: VehicleMapping, suite_keypad: bool) -> None:
        self._keypad_id = None
        self._keypad_ext = False
        self._keypad_counter: int | None = None
        self._keypad_codec = mapping.codec
        self._keypad_signal = ''
        if mapping.keypad is not None:
            km = mapping.codec.message(mapping.keypad.message)
            self._keypad_id, self._keypad_ext = km.frame_id, bool(km.is_extended_frame)
            self._keypad_signal = mapping.keypad.signal
        elif suite_keypad:
            suite = suite_codec()
            km = suite.message('R2T_Keypad')
            dbc_msg = mapping.codec.message(km.frame_id, False) if mapping.codec.has(
                km.frame_id, False) else None
            if dbc_msg is None or dbc_msg.name in mapping.absent_messages:
                self._keypad_id, self._keypad_codec = km.frame_id, suite
                self._keypad_signal = 'MiscValue'
        self._keypad_length = (self._keypad_codec.message(self._keypad_id, self._keypad_ext).length
                               if self._keypad_id is not None else 0)
        self._keypad_times: deque[float] = deque()

    def _init_foreign(self, mapping: VehicleMapping, own_frames_expected: bool) -> None:
        """The suite's own ids no other sender may use, and the foreign-sender fault state."""
        self._suite_check = suite_codec().decode if own_frames_expected else None

        listed = set(self._ids)
        #: (id, extended) -> the suite message the suite itself sends there (not received)
        self._own_tx = {k: v for k, v in suite_ids(sent_only=True).items() if k not in listed}
        if is_suite_mapping(mapping):
            self._own_tx = {}  # the simulated vehicle's bus: the suite's DBC is the car's
        self.foreign_fault = ''
        self._foreign_until = -math.inf
        self._foreign_new = False

    def _init_rx(self, mapping: VehicleMapping) -> None:
        """Build the receive path's per-message tables (counters, checks, fields, assembly)."""
        #: message -> (counter modulo, largest accepted counter step): a step of half the
        #: counter's range or more may be a step back
        self._counter: dict[str, tuple[int, int]] = {}
        for n, timing in mapping.messages.items():
            mod = mapping.codec.counter_modulo(n)
            self._counter[n] = (mod, min(timing.protection.max_counter_jump, max(1, mod // 2)))
        self._by_msg: dict[str, list] = {}
        for f in mapping.fields.values():
            self._by_msg.setdefault(f.message, []).append(f)
        # per listed (id, extended): everything a frame needs, looked up once
        self._rx: dict[tuple[int, bool], _Rx] = {}
        for key, n in self._ids.items():
            mod, jump = self._counter[n]
            self._rx[key] = _Rx(name=n, st=self._msgs[n], check=self.codec.frame_checker(*key),
                                mod=mod, jump=jump,
                                fields=tuple((f.field, f.getter, *f.plausible, f)
                                             for f in self._by_msg.get(n, ())),
                                trigger=n == mapping.trigger)
        # state assembly: (message state, timeout, ((field, into extra, a state field), ...))
        self._assembly = tuple(
            (self._msgs[n], mapping.messages[n].timeout_s,
             tuple((f.field, f.field in EXTRA_FIELDS, f.field in FIELDS) for f in fmaps))
            for n, fmaps in self._by_msg.items())

    # -- frames -----------------------------------------------------------------------------
    def feed(self, frame_id: int, data: bytes | bytearray, stamp_s: float,
             is_error_frame: bool = False, rx_time: float | None = None,
             is_extended: bool | None = None) -> DecodedState | KeypadEvent | None:
        """Check and use one received frame.

        :param frame_id: CAN id (29 bits at most; flags are separate arguments).
        :param is_extended: an extended id; None: taken as extended above 0x7FF.
        :param data: payload.
        :param stamp_s: the frame's bus time stamp [s] (becomes the state's stamp).
        :param is_error_frame: a CAN error frame (counted, bus-off detected, never decoded).
        :param rx_time: receiver's monotonic time [s]; default ``time.monotonic()``.
        :returns: a state (trigger message), a keypad event, or None.
        """
        now = time.monotonic() if rx_time is None else rx_time
        c = self.counts
        c['frames_rx'] += 1
        self.last_rx_time = now
        if is_error_frame:
            return self._error_frame(frame_id)
        ext = frame_id > 0x7FF if is_extended is None else bool(is_extended)
        if frame_id == self._keypad_id and ext == self._keypad_ext:
            return self._keypad(frame_id, data, stamp_s, now)
        rx = self._rx.get((frame_id, ext))
        if rx is None:
            own = self._own_tx.get((frame_id, ext)) if self._own_tx else None
            if own is not None and not self._is_suite_frame(frame_id, data, ext):
                self._foreign(now, f'a frame on 0x{frame_id:X}, the id of {own} that the suite '
                                   f'sends itself: another sender on this bus uses it')
                return None
            c['ignored'] += 1
            return None
        try:
            signals, counter = rx.check(bytes(data))
        except FrameError as e:
            c[f'{e.kind}_errors'] += 1
            self.last_error = str(e)
            return None
        st = rx.st
        step = 1 if counter is None else self._counter_step(rx, counter)
        if step is None:
            return None
        st.counter = counter
        values = self._plausible_values(rx, signals)
        if values is None:
            return None
        self._accept(st, signals, values, stamp_s, now)
        if not rx.trigger:
            return None
        self._sequence += step
        return self._state(stamp_s)

    def _accept(self, st: _MsgState, signals: dict[str, float], values: dict[str, float],
                stamp_s: float, now: float) -> None:
        """A frame passed every check: its values become the message's latest."""
        st.signals = signals
        st.values = values
        st.stamp_s = stamp_s
        st.rx_time = now
        st.timed_out = False
        st.seen = True
        self.counts['frames_accepted'] += 1
        self.last_accepted_time = now

    def _error_frame(self, frame_id: int) -> None:
        self.counts['error_frames'] += 1
        if frame_id & CAN_ERR_BUSOFF:
            self.counts['bus_off'] += 1
            self.last_error = 'bus-off reported by the CAN controller'
        else:
            self.last_error = f'error frame class 0x{frame_id:03X}'

    def _counter_step(self, rx: _Rx, counter: int) -> int | None:
        """The alive counter's step since the last accepted frame; None: not to be used."""
        st, c = rx.st, self.counts
        if not st.synced:
            # (re)synchronisation after start, a timeout or a counter error: a frame is
            # accepted only once it follows its predecessor by exactly one step, so a
            # sender with a frozen counter never gets a frame through
            if st.counter is None or (counter - st.counter) % rx.mod != 1:
                st.counter = counter
                c['resync_frames'] += 1
                return None
            st.synced = True
            return 1
        step = (counter - st.counter) % rx.mod
        if step == 0 or step > rx.jump:
            c['counter_errors'] += 1
            self.last_error = (f'{rx.name}: alive counter {st.counter} -> {counter} '
                               f'({"repeated" if step == 0 else f"jump of {step}"})')
            st.counter = counter
            st.synced = False
            return None
        c['frames_lost'] += step - 1
        return step

    def _plausible_values(self, rx: _Rx, signals: dict[str, float]) -> dict[str, float] | None:
        """The frame's state fields in SI, or None (counted) if one is implausible."""
        values = {}
        for key, get, lo, hi, f in rx.fields:
            v = get(signals)
            if v < lo or v > hi:                 # NaN (an invalid value) is plausible
                c = self.counts
                c['plausibility_errors'] += 1
                c[f'implausible_{key}'] += 1
                self.last_error = (f'{rx.name}: {key} = {v:.6g} is outside its '
                                   f'plausibility range [{lo:g}, {hi:g}] '
                                   f'({f.message}.{f.signal})')
                return None
            values[key] = v
        return values

    def _is_suite_frame(self, frame_id: int, data: bytes | bytearray, ext: bool) -> bool:
        """True if a frame is a valid suite frame and the suite's own are expected."""
        if self._suite_check is None:
            return False
        try:
            self._suite_check(frame_id, bytes(data), ext)
        except FrameError:
            return False
        return True

    def _foreign(self, now: float, text: str) -> None:
        """A frame of another sender on one of the suite's own ids: counted, a fault."""
        self.counts['foreign_frames'] += 1
        if now > self._foreign_until:
            self._foreign_new = True
        self._foreign_until = now + FOREIGN_QUIET_S
        self.foreign_fault = text
        self.last_error = text

    def take_foreign_fault(self) -> str | None:
        """Return the fault text once when a foreign sender appears (again), else None.

        A foreign sender is a frame on one of the suite's own ids that the suite's devices do
        not send (see ``foreign_frames`` in :data:`COUNT_KEYS`); the fault lasts until
        :data:`FOREIGN_QUIET_S` pass without one (:meth:`foreign_active`).
        """
        if not self._foreign_new:
            return None
        self._foreign_new = False
        n = self.counts['foreign_frames']
        return (f'foreign sender on the suite\'s own CAN id: {self.foreign_fault} '
                f'({n} such frame{"s" if n != 1 else ""} so far, none used)')

    def foreign_active(self, now: float | None = None) -> bool:
        """True while a foreign sender's fault lasts (:meth:`take_foreign_fault`)."""
        return (time.monotonic() if now is None else now) <= self._foreign_until

    def _keypad_foreign(self, data: bytes | bytearray, now: float) -> str | None:
        """Why a frame on the keypad's id is not from a keypad, or None."""
        kid = self._keypad_id
        if len(data) != self._keypad_length:
            return (f'a frame on 0x{kid:X}, the keypad\'s id, with {len(data)} data bytes (the '
                    f'keypad sends {self._keypad_length})')
        times = self._keypad_times
        times.append(now)
        while times and times[0] < now - 1.0:
            times.popleft()
        if len(times) > KEYPAD_MAX_FRAMES_PER_S:
            return (f'{len(times)} frames within 1 s on 0x{kid:X}, the keypad\'s id (a keypad '
                    f'sends at most {KEYPAD_MAX_FRAMES_PER_S}): another sender on this bus')
        if now <= self._foreign_until:
            return self.foreign_fault  # every keypad frame is suspect while the fault lasts
        return None

    def _keypad(self, frame_id: int, data: bytes | bytearray, stamp_s: float, now: float
                ) -> KeypadEvent | None:
        c = self.counts
        foreign = self._keypad_foreign(data, now)
        if foreign is not None:
            self._foreign(now, foreign)
            return None
        try:
            _, signals, counter = self._keypad_codec.decode(frame_id, data, self._keypad_ext)
        except FrameError as e:
            c[f'{e.kind}_errors'] += 1
            self.last_error = f'keypad: {e}'
            return None
        if counter is not None and counter == self._keypad_counter:
            c['keypad_repeats'] += 1
            return None
        value = signals[self._keypad_signal]
        if value != int(value) or not 0 <= value <= 10:
            c['range_errors'] += 1
            self.last_error = f'keypad: MISC value {value} is not an integer 0..10'
            return None
        self._keypad_counter = counter
        c['keypad_events'] += 1
        return KeypadEvent(stamp_s=stamp_s, value=int(value), counter=counter)

    def _state(self, stamp_s: float) -> DecodedState:
        values = dict(_NAN_STATE)
        extra: dict[str, float] = {}
        stale = 0
        for st, timeout_s, fmaps in self._assembly:
            if (st.signals is not None and not st.timed_out
                    and abs(stamp_s - st.stamp_s) <= timeout_s):
                got = st.values
                for name, is_extra, _ in fmaps:
                    (extra if is_extra else values)[name] = got[name]
            else:
                stale += sum(1 for *_, is_field in fmaps if is_field)
        if stale:
            self.counts['stale_fields'] += stale
        has_pose = self._has_pose and _finite(values[_X]) and _finite(values[_Y]) and \
            _finite(values[_HEADING])
        self.counts['states'] += 1
        return DecodedState(stamp_s=stamp_s, sequence=self._sequence, values=values,
                            has_pose=has_pose, extra=extra)

    # -- supervision ------------------------------------------------------------------------
    def check_timeouts(self, now: float | None = None) -> list[str]:
        """Mark listed messages with no accepted frame within their timeout.

        A message that was never received times out too, counted from the decoder's creation
        or the last :meth:`reset_timeouts`.

        :returns: the messages that timed out since the last call (each counted once).
        """
        now = time.monotonic() if now is None else now
        out = []
        for name, st in self._msgs.items():
            if st.timed_out:
                continue
            ref = st.rx_time if st.seen else self._epoch
            if now - ref > self.mapping.messages[name].timeout_s:
                st.timed_out = True
                st.synced = False
                self.counts['timeouts'] += 1
                out.append(name)
        return out

    def reset_timeouts(self, now: float | None = None) -> None:
        """Start timeout supervision afresh (after (re)connecting the bus)."""
        self._epoch = time.monotonic() if now is None else now
        for st in self._msgs.values():
            st.seen = False
            st.timed_out = False
            st.counter = None
            st.synced = False

    def timed_out(self) -> list[str]:
        """Return the listed messages currently timed out."""
        return [n for n, st in self._msgs.items() if st.timed_out]

    def healthy(self) -> bool:
        """True if every listed message has arrived and none is timed out."""
        return all(st.seen and not st.timed_out for st in self._msgs.values())

    def healthy_trigger(self) -> bool:
        """True if the trigger message has arrived since (re)connecting and is not timed out."""
        st = self._msgs[self.mapping.trigger]
        return st.seen and not st.timed_out
