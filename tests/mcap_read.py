"""Reading run.mcap back in tests with the `mcap` reader library (and its protobuf decoder).

``read_mcap`` uses the indexed reader (the file must be complete: summary, statistics); ``read_stream``
reads records in order up to where the file ends (a killed run's file has no summary), as a streaming
reader does. Both give every message with its channel's topic, schema and encoding.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


@dataclass
class Recorded:
    """One message: topic, schema name and encoding, log time (ns), payload."""

    topic: str
    schema: Schema
    encoding: str
    log_time: int
    data: bytes

    def json(self) -> Any:
        assert self.encoding == "json", self.topic
        return json.loads(self.data)


@dataclass
class Recording:
    messages: list[Recorded] = field(default_factory=list)
    statistics: Any = None
    truncated: bool = False

    def on(self, topic: str) -> list[Recorded]:
        return [m for m in self.messages if m.topic == topic]

    def topics(self) -> dict[str, tuple[str, str]]:
        """topic -> (schema name, message encoding)."""
        return {m.topic: (m.schema.name, m.encoding) for m in self.messages}


#: Decoders by schema content. mcap_protobuf's DecoderFactory caches by schema id, and ids are per file:
#: one factory for every file read in a process decoded a RawImage with another file's schema of the
#: same id (a CompressedImage: its data empty), in whichever xdist worker read two recordings.
_decoders: dict[tuple[str, str, bytes], Any] = {}


def decode(message: Recorded) -> Any:
    """A protobuf message decoded with the schema the file carries (its FileDescriptorSet)."""
    schema = message.schema
    key = (schema.name, schema.encoding, bytes(schema.data))
    if key not in _decoders:
        _decoders[key] = DecoderFactory().decoder_for(message.encoding, schema)
    decoder = _decoders[key]
    assert decoder is not None, f"no decoder for {message.topic} ({schema.name})"
    return decoder(message.data)


def read_mcap(path: str | Path) -> Recording:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, f"{path} has no summary section"
        rec = Recording(statistics=summary.statistics)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            rec.messages.append(
                Recorded(channel.topic, schema, channel.message_encoding, message.log_time, message.data)
            )
    return rec


def read_stream(path: str | Path) -> Recording:
    """Every record up to where the file stops (a torn last chunk is where it stops)."""
    rec = Recording()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    rec.messages.append(
                        Recorded(
                            ch.topic, schemas[ch.schema_id], ch.message_encoding, record.log_time, record.data
                        )
                    )
        except (McapError, EOFError):
            rec.truncated = True
    return rec
