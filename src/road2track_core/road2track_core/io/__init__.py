"""road2track_core.io: the suite's files, in plain Python (no rclpy).

The public face of the package is :data:`__all__`: import from ``road2track_core.io``. The
modules, one job each (the MCAP part laid out as mcap's own Python is):

- :mod:`~road2track_core.io.files` — output guards (never write over an input), atomic writes,
  size-checked text reading;
- :mod:`~road2track_core.io.bag` — rosbag2 bag folders (``metadata.yaml``, split order);
- :mod:`~road2track_core.io.mcap_schema` — ``ros2msg`` definitions and type hashes of the
  installed interfaces;
- :mod:`~road2track_core.io.mcap_writer` — the MCAP writer (ros2 profile, zstd, embedded
  definitions, dict or CDR-bytes messages);
- :mod:`~road2track_core.io.mcap_repair` — is it MCAP, was it closed cleanly, the tolerant
  record stream, and :func:`recover` of a file cut short;
- :mod:`~road2track_core.io.mcap_reader` — the tolerant readers (messages, topics, metadata,
  summary);
- :mod:`~road2track_core.io.mcap_states` — the VehicleState column fast path (numpy);
- :mod:`~road2track_core.io.mcap_contents` — :func:`read_file`, the whole-file reader of the
  report and ``msdv``;
- :mod:`~road2track_core.io.plan_files` — the plan file format (CSV and MCAP) of a
  :class:`road2track_core.plan.TrackPlan`;
- :mod:`~road2track_core.io._ros2_dynamic` — the one user of mcap_ros2's private ``_dynamic``.
"""

from road2track_core.io import bag, files
from road2track_core.io.mcap_contents import Contents, read_file
from road2track_core.io.mcap_reader import (
    BIG_MESSAGE_BYTES,
    channel_decoder,
    decode_one,
    iter_records,
    read_messages,
    read_metadata,
    read_summary,
    recorded_qos,
    time_span_ns,
    topic_types,
    type_decoder,
    warn_damage,
)
from road2track_core.io.mcap_repair import (
    MAGIC,
    RECORD_SIZE_LIMIT,
    McapReadError,
    check_mcap,
    is_complete,
    recover,
    stream_reader,
)
from road2track_core.io.mcap_schema import (
    SchemaError,
    installed_type_hash,
    message_definition,
    normalize_type,
)
from road2track_core.io.mcap_states import STATE_FLOAT_FIELDS, StateColumns, decode_states
from road2track_core.io.mcap_writer import Writer, qos_profiles_yaml, type_encoder
from road2track_core.io.plan_files import (
    PLAN_TOPIC,
    PLAN_TYPE,
    load_plan,
    load_plan_csv,
    read_plan_metadata,
    save_plan,
    save_plan_csv,
)

__all__ = [
    # modules kept as namespaces (their names would clash at this level)
    'bag', 'files',
    # MCAP: schema, writer, check and repair
    'SchemaError', 'installed_type_hash', 'message_definition', 'normalize_type',
    'Writer', 'qos_profiles_yaml', 'type_encoder',
    'MAGIC', 'RECORD_SIZE_LIMIT', 'McapReadError', 'check_mcap', 'is_complete', 'recover',
    'stream_reader',
    # MCAP: readers
    'BIG_MESSAGE_BYTES', 'channel_decoder', 'decode_one', 'iter_records', 'read_messages',
    'read_metadata', 'read_summary', 'recorded_qos', 'time_span_ns', 'topic_types',
    'type_decoder', 'warn_damage',
    'Contents', 'read_file', 'STATE_FLOAT_FIELDS', 'StateColumns', 'decode_states',
    # plan files
    'PLAN_TOPIC', 'PLAN_TYPE', 'load_plan', 'load_plan_csv', 'read_plan_metadata', 'save_plan',
    'save_plan_csv',
]
