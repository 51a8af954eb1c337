"""Small MCAP files written record by record, for tests of what the reader does with one odd channel."""

from __future__ import annotations

from pathlib import Path

from mcap.writer import Writer


def one_message_mcap(path: Path, *, schema_encoding: str, message_encoding: str, schema_data: bytes,
                     data: bytes = b"\x0a\x00", topic: str = "/skeleton",
                     schema_name: str = "foxglove.FrameTransforms", log_time: int = 2_000_000_000) -> Path:
    """An MCAP with one schema, one channel and one message, exactly as given (nothing is checked)."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        schema = writer.register_schema(schema_name, schema_encoding, schema_data)
        channel = writer.register_channel(topic, message_encoding, schema)
        writer.add_message(channel, log_time=log_time, publish_time=log_time, data=data)
        writer.finish()
    return path
