"""Writing test bags with the project's writer (msgs_adapter.mcap.BagWriter)."""
from __future__ import annotations

from pathlib import Path


def write_bag(path: Path, msgs, **writer_kw) -> Path:
    """A bag at ``path`` holding ``msgs``: recorded messages (objects with topic,
    type_name, data, log_time_ns, publish_time_ns, as msgs_adapter.mcap's reader yields)
    or tuples (topic, type name, rclpy message or CDR bytes, log time ns, publish time
    ns). ``writer_kw`` go to BagWriter (log_time=, custom_data=, ...)."""
    from rclpy.serialization import serialize_message

    from msgs_adapter.mcap import BagWriter

    with BagWriter(path, **writer_kw) as bag:
        for m in msgs:
            if isinstance(m, tuple):
                topic, typ, msg, t, pub = m
                data = msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg)
                bag.write(topic, typ, data, t, pub)
            else:
                bag.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
    return path
