"""The bridge's diagnostics: bus, vehicle state, plan stream and latency (no ROS).

:class:`BridgeDiagnostics` reads the parts of a :class:`~can_bridge_node.bridge.BridgeCore`
(its bus link, decoder, plan streamer, stop latch and MISC watch) and reports them as
:class:`road2track_core.status.Status` rows; the node publishes them on ``/diagnostics``.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from road2track_core import Level, Status

#: Status levels of the statuses (``diagnostic_msgs/DiagnosticStatus``).
OK, WARN, ERROR = Level.OK, Level.WARN, Level.ERROR
#: the link's counters on the bus status
BUS_COUNTS = ('tx_frames', 'tx_errors', 'connects', 'reconnects', 'interface_down',
              'callback_errors')
#: the bridge's counters on the plan stream status
PLAN_COUNTS = ('plans_accepted', 'plans_rejected', 'safety_violations', 'stops_latched')


class BridgeDiagnostics:
    """The diagnostic statuses of one bridge core (module docstring).

    :param core: the :class:`~can_bridge_node.bridge.BridgeCore` reported on.
    """

    def __init__(self, core: Any) -> None:
        self.core = core
        self._snapshot: Counter[str] = Counter()

    def latency_ms(self) -> dict[str, str]:
        """Latency percentiles over the last 500 vehicle states [ms].

        ``latency_*``: frame time stamp to state published; meaningful where the bus time
        stamps are on this PC's clock (SocketCAN, the remote bus).  ``processing_*``: decoding the
        frame that completes a state and handing the state on (publishing it): the bridge's own
        share of that latency; the rest is the bus, the operating system and the machine.
        """
        link = self.core.link
        out = {}
        for key, samples in (('latency', link.latency), ('processing', link.processing)):
            a = np.array(samples) * 1e3
            for q in (50, 99):
                out[f'{key}_p{q}_ms'] = f'{np.percentile(a, q):.3f}' if a.size else ''
        return out

    def statuses(self) -> list[Status]:
        """Return the statuses: bus, vehicle state, plan stream, MISC logger."""
        d = self.core.decoder.counts
        new = Counter({k: d[k] - self._snapshot[k] for k in d})
        self._snapshot = Counter(d)
        return [self._bus_status(new), self._state_status(new), self._plan_status(),
                self.core.misc.status(self.core.was_engaged)]

    def _bus_status(self, new: Counter[str]) -> Status:
        """``can_bridge: bus``; ``new``: the decoder's counts since the last report."""
        core, link = self.core, self.core.link
        dec = core.decoder
        bus = core.settings.bus
        if not link.connected:
            lvl, text = ERROR, link.bus_error or 'not connected'
        elif link.silent:
            lvl, text = ERROR, f'bus silent (no frame for {link.bus_silence_s:g} s)'
        elif new['bus_off']:
            lvl, text = ERROR, f'bus-off reported ({new["bus_off"]} since last report)'
        elif new['foreign_frames'] or dec.foreign_active(dec.last_rx_time):
            lvl, text = ERROR, f'foreign sender: {dec.foreign_fault}'
        elif new['error_frames']:
            lvl, text = WARN, f'{new["error_frames"]} error frames since last report'
        else:
            lvl, text = OK, f'connected ({bus.describe()})'
        vals = {'interface': bus.describe(), 'connected': str(link.connected),
                **{k: str(core.counts[k]) for k in BUS_COUNTS},
                **{k: str(dec.counts[k]) for k in ('frames_rx', 'error_frames', 'bus_off',
                                                   'foreign_frames')},
                'last_error': link.bus_error}
        return Status('can_bridge: bus', lvl, text, vals)

    def _state_status(self, new: Counter[str]) -> Status:
        """``can_bridge: vehicle state``; ``new``: the decoder's counts since the last report."""
        dec, mapping = self.core.decoder, self.core.mapping
        timed_out = dec.timed_out()
        bad = {k: new[k] for k in ('dlc_errors', 'crc_errors', 'counter_errors', 'range_errors',
                                   'plausibility_errors', 'decode_errors') if new[k]}
        if not self.core.link.connected:
            lvl, text = ERROR, 'no vehicle state: the CAN bus is down'
        elif mapping.trigger in timed_out or not dec.healthy_trigger():
            lvl, text = ERROR, f'no valid {mapping.trigger} (vehicle state lost)'
        elif timed_out:
            lvl, text = WARN, f'timed out: {", ".join(timed_out)}'
        elif bad:
            lvl, text = WARN, 'rejected frames: ' + ', '.join(f'{v} {k}' for k, v in bad.items())
        else:
            lvl, text = OK, 'vehicle state valid'
        vals = {k: str(v) for k, v in dec.counts.items()}
        vals.update(self.latency_ms())
        vals.update(timed_out=','.join(timed_out), last_error=dec.last_error,
                    mapping=mapping.source, trigger=mapping.trigger)
        return Status('can_bridge: vehicle state', lvl, text, vals)

    def _plan_status(self) -> Status:
        """``can_bridge: plan stream``."""
        core = self.core
        plan, streamer, latch = core.plan, core.streamer, core.latch
        if latch.reason not in ('none', 'plan_end'):
            lvl, text = ERROR, f'stop requested ({latch.reason}): {latch.text}'
        elif latch.reason == 'plan_end':
            lvl, text = OK, 'plan completed; stop requested'
        elif plan is None:
            lvl, text = WARN, core.last_rejection or 'waiting for a verified plan'
        elif core.engaged and streamer.progress_source == 'none':
            lvl, text = WARN, ('streaming without a progress source: the bus reports neither the '
                               'follower index nor a pose, and no plan/target arrives')
        else:
            lvl, text = OK, f'{core.state}: {plan.plan_id}'
        vals = {'state': core.state, 'plan_id': plan.plan_id if plan else '',
                'plan_sha256': plan.sha256 if plan else '',
                'expected_sha256': core.settings.expected_sha256,
                'area_sha256': core.settings.safety.area_sha256,
                'plan_area_sha256': streamer.plan_area_sha256 if plan else '',
                'progress_index': str(streamer.progress),
                'progress_source': streamer.progress_source,
                'window_end_index': str(streamer.window_end), 'engaged': str(core.engaged),
                'stop_reason': latch.reason, 'stop_text': latch.text,
                'last_rejection': core.last_rejection,
                **{k: str(core.counts[k]) for k in PLAN_COUNTS}}
        return Status('can_bridge: plan stream', lvl, text, vals)
