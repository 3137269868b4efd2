"""Reading a recording back (an MCAP file of the ROS 2 profile), for replays, reports, traces and renders.

A recording that is missing, not MCAP, or truncated (a recorder killed before it wrote its summary) gets a
one-line error, never a traceback: a truncated file is read up to its last complete chunk. A message that
cannot be decoded, or that a node would not admit (:mod:`swarm_sim.admission`), is skipped and counted per topic
(``skipped``).
"""

from __future__ import annotations

import json
import struct
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from swarm_infiltration.recording.recorder import METADATA_NAME
from swarm_msgs_py.convert import (
    MalformedMessageError,
    WorldArrays,
)
from swarm_msgs_py.runtime import message_type
from swarm_sim.admission import EpisodeAdmission

MCAP_MAGIC = b"\x89MCAP0\r\n"

_CUT_OFF = (McapError, EOFError, ValueError, AssertionError, OSError, struct.error)
"""What the mcap reader raises on a file that ends early (OSError: too short to seek back from its end)."""


class RecordingError(ValueError):
    """A file that cannot be read as a recording (one line, for the user)."""


@dataclass
class Recording:
    """Messages by topic as (log_time_ns, publish_time_ns, cdr bytes), the schema names and the metadata."""

    path: Path
    messages: dict[str, list[tuple[int, int, bytes]]] = field(default_factory=lambda: defaultdict(list))
    types: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    truncated: bool = False
    skipped: Counter[str] = field(default_factory=Counter)

    def _decode(self, topic: str) -> list[tuple[int, int, Any]]:
        """The topic's messages as (log time, publish time, message); undecodable ones skipped and counted."""
        if topic not in self.types:
            return []
        cls, out = message_type(self.types[topic]), []
        for log, pub, data in self.messages[topic]:
            try:
                out.append((log, pub, cls.deserialize(data, has_header=True)))
            except Exception:  # any CDR the type cannot hold: the decoder's error types are not specified
                self.skipped[topic] += 1
        return out

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """The topic's messages as (log time, message); undecodable ones are skipped and counted."""
        return [(log, msg) for log, _pub, msg in self._decode(topic)]

    def read(self, topic: str, unpack: Callable[[Any], Any]) -> list[tuple[int, Any]]:
        """The topic's messages through ``unpack``; those it rejects as malformed are skipped and counted."""
        out = []
        for log, msg in self.decoded(topic):
            try:
                out.append((log, unpack(msg)))
            except MalformedMessageError:
                self.skipped[topic] += 1
        return out

    @cached_property
    def world_states(self) -> list[tuple[int, WorldArrays]]:
        """The states of /swarm/state that a node of the episode would admit, as (log time, arrays)."""
        episode, worlds = EpisodeAdmission(), []
        for log, pub, msg in self._decode("/swarm/state"):
            world = episode.admit_state(msg, pub / 1e9)
            if world is not None:
                worlds.append((log, world))
        self.skipped["/swarm/state"] += sum(episode.dropped.values())
        return worlds

    def config(self) -> dict[str, Any]:
        return json.loads(self.metadata.get("config", "{}"))


def _complete_records(stream: Any, rec: Recording) -> list[tuple[Any, Any, Any]]:
    """The messages of a file without a summary, record by record, up to the first incomplete record."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    out = []
    try:
        for record in StreamReader(stream, skip_magic=False).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                channel = channels[record.channel_id]
                out.append((schemas[channel.schema_id], channel, record))
            elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                rec.metadata = dict(record.metadata)
    except _CUT_OFF:
        pass  # the cut-off tail
    return sorted(out, key=lambda item: item[2].log_time)


def read_recording(path: str) -> Recording:
    file = Path(path)
    if not file.is_file():
        raise RecordingError(f"{path!r}: no such file")
    with file.open("rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f"{path!r} is not an MCAP file")
        stream.seek(0)
        rec = Recording(file)
        try:
            reader = make_reader(stream)
            reader.get_summary()
            records = list(reader.iter_messages(log_time_order=True))
            rec.metadata = next((m.metadata for m in reader.iter_metadata() if m.name == METADATA_NAME), {})
        except _CUT_OFF:
            stream.seek(0)
            rec.truncated = True
            records = _complete_records(stream, rec)
    for schema, channel, message in records:
        rec.types[channel.topic] = schema.name
        rec.messages[channel.topic].append((message.log_time, message.publish_time, message.data))
    if not records:
        raise RecordingError(f"{path!r} holds no complete message")
    return rec
