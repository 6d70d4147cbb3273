"""The topics a recorder records: their types, offered QoS and type hashes, and their channels.

Topics are declared from any thread (:meth:`TopicTable.declare`); the writer thread registers
them as channels of each file it opens, before a topic's first message, so every file lists
every subscribed topic (no rclpy).
"""

from __future__ import annotations

import threading
from typing import Any

from recorder_node.errors import ConfigError
from road2track_core.io import SchemaError, installed_type_hash, normalize_type


class TopicTable:
    """The declared topics, and the channel ids of the file being written.

    :param lock: the recorder's lock (declarations come from other threads).
    """

    def __init__(self, lock: threading.Lock) -> None:
        self._lock = lock
        #: topic -> (type, offered QoS YAML)
        self.declared: dict[str, tuple[str, str]] = {}
        #: topic -> type_description_hash (RIHS01_...; the publishers', see declare)
        self.type_hashes: dict[str, str] = {}
        #: topic -> channel id in the open file
        self.channel_ids: dict[str, int] = {}
        #: True when a topic or a file is new (the writer registers channels then)
        self.changed = False

    def declare(self, topic: str, type_name: str, qos_yaml: str,
                type_hash: str | None) -> None:
        """Declare ``topic`` (see :meth:`McapRecorder.add_topic`).

        :raises ConfigError: the topic was declared with another type.
        """
        full = normalize_type(type_name)
        with self._lock:
            known = self.declared.get(topic)
            if known is not None and known[0] != full:
                raise ConfigError(f'topic {topic}: recorded as {known[0]}, now offered as {full}')
            self.declared[topic] = (full, qos_yaml)
            self.type_hashes[topic] = (installed_type_hash(full) if type_hash is None
                                       else type_hash)
            self.changed = True

    def snapshot(self) -> dict[str, tuple[str, str]]:
        """Return ``{topic: (type, offered QoS YAML)}`` of every declared topic."""
        with self._lock:
            return dict(self.declared)

    def new_file(self) -> None:
        """A new file is open: its channels are to be registered."""
        self.channel_ids = {}
        self.changed = True

    def register_all(self, writer: Any) -> list[tuple[str, SchemaError]]:
        """Register every declared topic not yet a channel of ``writer``'s file (None: none).

        :returns: ``(topic, error)`` of the topics whose type has no definition here.
        """
        with self._lock:
            self.changed = False
            channels = dict(self.declared)
        failed = []
        if writer is None:
            return failed
        for topic, (type_name, qos_yaml) in channels.items():
            if topic not in self.channel_ids:
                try:
                    self.channel_ids[topic] = writer.channel(topic, type_name, qos_yaml,
                                                             self.type_hashes.get(topic, ''))
                except SchemaError as e:
                    failed.append((topic, e))
        return failed

    def register(self, writer: Any, topic: str) -> int:
        """Return the channel id of ``topic`` in ``writer``'s file, registering it now.

        :raises ConfigError: ``topic`` was never declared.
        :raises SchemaError: its type has no definition here.
        """
        with self._lock:
            type_name, qos = self.declared.get(topic, ('', ''))
        if not type_name:
            raise ConfigError(f'topic {topic}: message queued before add_topic()')
        cid = self.channel_ids[topic] = writer.channel(topic, type_name, qos,
                                                       self.type_hashes.get(topic, ''))
        return cid
