"""The one door to ``mcap_ros2._dynamic``: CDR encoders and decoders from ``ros2msg`` text.

Why private API: mcap-ros2-support's public face (``mcap_ros2.writer.Writer``,
``mcap_ros2.decoder.DecoderFactory``) works per file or per schema record. The suite needs an
encoder or decoder for a type from its definition text alone (the recorder's writer registers
its own schemas; the player decodes with the definition a recording embeds), which only the
underscore module ``mcap_ros2._dynamic`` offers. It may change without notice in any release, so
no other module imports it: a change is fixed here.

Checked against mcap-ros2-support 0.6.0 (pinned in requirements/suite.txt): both functions take
``(schema_name, schema_text)`` and return ``{type name: callable}`` for the type and every type
it nests.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic


def cdr_encoder(type_name: str, definition: str) -> Callable[[Any], bytes]:
    """Return the CDR encoder (dict or object with the field names -> bytes) of ``type_name``.

    :param type_name: ``pkg/msg/Type``.
    :param definition: its ``ros2msg`` text with every nested definition.
    """
    return serialize_dynamic(type_name, definition)[type_name]


def cdr_decoder(type_name: str, definition: str) -> Callable[[bytes], Any]:
    """Return the CDR decoder (bytes -> message object) of ``type_name`` (cf. cdr_encoder)."""
    return generate_dynamic(type_name, definition)[type_name]
