"""``swarm-record``: records every topic of the graph to MCAP with the ROS 2 profile (ARCHITECTURE.md 8).

Schemas are ``ros2msg`` text with dependencies, messages are the CDR bytes exactly as received (no decode and
re-encode), channels carry ``offered_qos_profiles`` (rosbag2 Jazzy's YAML) and ``topic_type_hash``, a
``rosbag2`` metadata record holds what rosbag2 writes there (so ``ros2 bag info`` and ``ros2 bag play`` read
the file as one of their own), and a ``swarm_infiltration`` one the episode's configuration, seed and
software version. The file is written in
chunks of ``chunk_size`` bytes, each flushed to the file as it completes, so a recorder killed with SIGKILL
leaves a file that is readable up to its last complete chunk; a clean stop (SIGINT, SIGTERM, or the episode's outcome
plus ``stop_after_outcome_s``) writes the indexes and summary.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from swarm_msgs_py import __version__
from swarm_msgs_py.convert import EpisodeStatus
from swarm_msgs_py.definitions import schema_text, type_hash
from swarm_msgs_py.runtime import (
    Node,
    ParameterDescriptor,
    ParameterSpec,
    QoSProfile,
    UsageError,
    message_type,
    run_node,
)
from swarm_msgs_py.topics import TOPICS

_INFINITE = {"sec": 9223372036, "nsec": 854775807}
METADATA_NAME = "swarm_infiltration"
ROS_DISTRO = "jazzy"
"""The ROS 2 distribution whose message definitions and rosbag2 format the recordings follow."""

PARAMETERS = (
    ParameterSpec("output", "episode.mcap", ParameterDescriptor("MCAP file to write")),
    ParameterSpec("metadata_json", "{}", ParameterDescriptor("JSON object stored in the metadata record")),
    ParameterSpec("chunk_size", 262144, ParameterDescriptor("bytes per MCAP chunk", from_value=1024)),
    ParameterSpec(
        "stop_after_outcome_s",
        1.5,
        ParameterDescriptor("stop this long after the episode's final status (0: only on a signal)", from_value=0.0),
    ),
)


def offered_qos_yaml(qos: QoSProfile) -> str:
    """rosbag2 (Jazzy) ``offered_qos_profiles`` metadata for one publisher with this profile."""
    profile = {
        **qos.as_dict(),
        "deadline": dict(_INFINITE),
        "lifespan": dict(_INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False)


def rosbag2_metadata(file_name: str, start_ns: int) -> dict[str, str]:
    """The ``rosbag2`` metadata record that rosbag2's MCAP storage (Jazzy) writes and ``ros2 bag info`` reads:
    the bag's metadata (version 9) as YAML, and ``ROS_DISTRO`` for older readers. Counts, duration and topics
    are left to the file's summary, from which rosbag2 takes them anyway."""
    bag = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": 0},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": 0,
        "topics_with_message_count": [],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }
    return {"serialized_metadata": yaml.safe_dump(bag, sort_keys=False), "ROS_DISTRO": ROS_DISTRO}


def _has_outcome(data: bytes) -> bool:
    """Whether an EpisodeStatus (CDR) holds the outcome; bytes it cannot hold count as no outcome."""
    try:
        return bool(EpisodeStatus.deserialize(data, has_header=True).outcome)
    except Exception:  # recorded as received all the same: the recording keeps what was on the topic
        return False


class Recorder(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        p = self.declare_parameters(PARAMETERS)
        try:
            metadata = json.loads(p["metadata_json"])
            if not isinstance(metadata, dict):
                raise ValueError
        except ValueError:
            raise UsageError(
                f"parameter 'metadata_json' = {p['metadata_json']!r} is invalid: expected a JSON object"
            ) from None
        path = Path(p["output"])
        if not path.parent.is_dir():
            raise UsageError(
                f"parameter 'output' = {p['output']!r} is invalid: folder {str(path.parent)!r} does not exist"
            )
        self.stream = path.open("wb")  # the writer flushes it after every chunk
        self.writer = Writer(self.stream, chunk_size=p["chunk_size"], compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library=f"swarm-infiltration {__version__}")
        self.writer.add_metadata("rosbag2", rosbag2_metadata(path.name, time.time_ns()))
        self.writer.add_metadata(
            METADATA_NAME,
            {
                "version": __version__,
                "seed": str(metadata.get("seed", "")),
                "config": json.dumps(metadata),
            },
        )
        self.counts: dict[str, int] = {}
        self.outcome_at: float | None = None
        self.stop_after = p["stop_after_outcome_s"]
        schemas: dict[str, int] = {}
        for topic in TOPICS:
            if topic.type not in schemas:
                schemas[topic.type] = self.writer.register_schema(
                    topic.type, "ros2msg", schema_text(topic.type).encode()
                )
            channel = self.writer.register_channel(
                topic.name,
                "cdr",
                schemas[topic.type],
                {
                    "offered_qos_profiles": offered_qos_yaml(topic.qos),
                    "topic_type_hash": type_hash(topic.type),
                },
            )
            reader_qos = topic.qos.with_depth(max(topic.qos.depth, 256))
            self.create_subscription(
                message_type(topic.type), topic.name, self._writer_for(topic.name, channel), reader_qos, raw=True
            )
            self.counts[topic.name] = 0
        self.create_timer(0.1, self.check_stop)

    def _writer_for(self, topic: str, channel: int):
        def write(data: bytes, source_ns: int) -> None:
            now = time.time_ns()
            self.writer.add_message(
                channel, log_time=now, data=data, publish_time=source_ns or now, sequence=self.counts[topic]
            )
            self.counts[topic] += 1
            if topic == "/episode/status" and self.outcome_at is None and _has_outcome(data):
                self.outcome_at = time.monotonic()

        return write

    def check_stop(self) -> None:
        if self.stop_after > 0 and self.outcome_at is not None and time.monotonic() - self.outcome_at > self.stop_after:
            self.context.request_stop(0)

    def destroy_node(self) -> None:
        if getattr(self, "writer", None) is not None:
            self.writer.finish()
            self.stream.close()
            self.writer = None
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(
        Recorder, prog="swarm-record", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args
    )


if __name__ == "__main__":
    sys.exit(main())
