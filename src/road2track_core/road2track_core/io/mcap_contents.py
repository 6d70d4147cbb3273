"""The one whole-file reader behind ``report`` and ``msdv``: :func:`read_file`.

Metadata, the chosen topics decoded, and the VehicleState topics as numpy columns. A file closed
cleanly is read through its index (:mod:`road2track_core.io.mcap_states`); a file cut short
record by record up to the damage (:mod:`road2track_core.io.mcap_reader`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import Any

from road2track_core.io.mcap_reader import (
    channel_decoder,
    decode_one,
    iter_records,
    read_metadata,
    read_summary,
    topic_types,
)
from road2track_core.io.mcap_repair import check_mcap
from road2track_core.io.mcap_states import StateColumns, indexed_payloads, state_columns


@dataclass(frozen=True)
class _Payload:
    """The part of a message record :func:`decode_one` needs."""

    data: bytes
    log_time: int


@dataclass
class Contents:
    """What :func:`read_file` read of one recording.

    :param messages: ``{key: [(message, log_time_ns), ...]}`` decoded, in log-time order.
    :param states: ``{key: StateColumns}`` for the keys read as VehicleState columns.
    :param damage: '' if the file was read whole, else a one-line description of the damage
        (what came before it is here).
    :param topics: ``{topic: type}`` of every topic seen.
    """

    path: Path
    metadata: dict[str, dict[str, str]]
    messages: dict[str, list[tuple[Any, int]]]
    states: dict[str, StateColumns]
    damage: str
    topics: dict[str, str]


def read_file(path: str | os.PathLike, select: Callable[[str], str | None] | None = None,
              states: Iterable[str] = (), on_damage: Callable[[str], None] | None = None,
              vectorised: bool = True) -> Contents:
    """Read a suite recording at once: metadata, chosen topics decoded, VehicleState columns.

    The one reader behind ``report`` and ``msdv``. Fast: a file closed cleanly is read
    through its index, the VehicleState topics without decoding or even parsing each
    message (:func:`decode_states` on the bytes the message index points to). Tolerant: a
    file cut short is read record by record up to the damage.

    :param select: maps a recorded topic to a key (e.g. ``'/car/vehicle/state'`` ->
        ``'vehicle/state'``) or None to skip it; None: every topic under its own name.
    :param states: the keys read as :class:`StateColumns` (VehicleState messages).
    :param on_damage: called with a one-line description if the file is damaged (what came
        before is returned); without it damage raises :class:`McapReadError`.
    :param vectorised: False decodes every message one by one (the plain path, for tests).
    :raises FileNotFoundError: no such file.
    :raises McapReadError: not MCAP; damaged (without ``on_damage``); a message or embedded
        definition that does not decode. Every message names the file.
    """
    path = check_mcap(path)
    select = select or (lambda topic: topic)
    topics = topic_types(path)
    keys = {t: select(t) for t in topics}
    out = _Read(path, {t: k for t, k in keys.items() if k is not None}, set(states))
    damage: list[str] = []

    def damaged(text: str) -> None:
        damage.append(text)
        if on_damage is not None:
            on_damage(text)

    summary = read_summary(path) if vectorised else None
    rest = set(out.keys)
    if summary is not None:
        rest -= _read_indexed(out, summary)
    if rest:
        _read_records(out, sorted(rest), damaged if on_damage is not None else None,
                      vectorised)
    for items in out.messages.values():
        items.sort(key=lambda item: item[1])
    return Contents(path, read_metadata(path), out.messages, out.cols,
                    damage[0] if damage else '', topics)


@dataclass
class _Read:
    """What :func:`read_file` gathers: the topics' keys, and the messages and columns read."""

    path: Path
    keys: dict[str, str]  # topic -> key
    state_keys: set[str]
    messages: dict[str, list[tuple[Any, int]]] = field(default_factory=dict)
    cols: dict[str, StateColumns] = field(default_factory=dict)


def _read_indexed(out: _Read, summary: Any) -> set[str]:
    """Read the chosen topics of a file closed cleanly through its index (no record parsing).

    :returns: the topics read (none when the index is not as expected: those topics are then
        read record by record).
    """
    path, keys = out.path, out.keys
    chosen = {c.id: c for c in summary.channels.values() if c.topic in keys}
    with open(path, 'rb') as f:
        try:
            got = indexed_payloads(f, summary, chosen)
        except Exception:  # noqa: BLE001 - read record by record instead
            got = None
    done = set()
    for cid, (logs, datas) in (got or {}).items():
        channel = chosen[cid]
        key = keys[channel.topic]
        schema = summary.schemas.get(channel.schema_id)
        decoder = channel_decoder(path, schema, channel)
        if key in out.state_keys:
            out.cols[key] = state_columns(path, channel.topic, datas, logs, decoder, True)
        else:
            items = out.messages.setdefault(key, [])
            for data, log in zip(datas, logs.tolist(), strict=True):
                items.append((decode_one(path, channel, _Payload(data, log), decoder,
                                         schema), log))
        done.add(channel.topic)
    return done


def _read_records(out: _Read, topics: list[str], on_damage: Callable[[str], None] | None,
                  vectorised: bool) -> None:
    """Read ``topics`` record by record (a file cut short, or no usable index)."""
    path = out.path
    raw: dict[str, tuple[str, list[bytes], list[int], Callable[[bytes], Any]]] = {}
    decoders: dict[int, Any] = {}
    for schema, channel, message in iter_records(path, topics, on_damage=on_damage,
                                                 log_time_order=False):
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = decoders[channel.id] = channel_decoder(path, schema, channel)
        key = out.keys[channel.topic]
        if key in out.state_keys:
            entry = raw.setdefault(key, (channel.topic, [], [], decoder))
            entry[1].append(message.data)
            entry[2].append(message.log_time)
        else:
            out.messages.setdefault(key, []).append(
                (decode_one(path, channel, message, decoder, schema), message.log_time))
    for key, (topic, datas, logs, decoder) in raw.items():
        out.cols[key] = state_columns(path, topic, datas, logs, decoder, vectorised)
