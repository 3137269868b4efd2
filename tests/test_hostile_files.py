"""Broken files into the CLI: recordings with malformed or undecodable messages are read with those skipped and
counted; zero-length, random-byte and cut MCAP files and broken scenario files get one line and exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from swarm_msgs_py.convert import EpisodeStatus, WorldArrays, header, pack_world_state
from swarm_msgs_py.definitions import schema_text
from swarm_sim.scenario import tick_stamp_ns

CLI = str(Path(sys.executable).parent / "swarm-infiltration")
RNG = np.random.default_rng(7)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=120)


def world_state(tick: int) -> bytes:
    pos = np.full((4, 2), 100.0 + tick)
    world = WorldArrays(tick, tick_stamp_ns(tick), pos, pos, np.zeros(2), np.zeros(2), np.ones(2), 10.0, 6.0)
    return pack_world_state(world).serialize()


def write_recording(path: Path, states: list[bytes], chunk_size: int = 1 << 20) -> None:
    """A recording of /swarm/state messages as given, then a final status."""
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=chunk_size)
        writer.start(profile="ros2")
        ids = {}
        for topic, kind in (
            ("/swarm/state", "swarm_msgs/msg/WorldState"),
            ("/episode/status", "swarm_msgs/msg/EpisodeStatus"),
        ):
            schema = writer.register_schema(kind, "ros2msg", schema_text(kind).encode())
            ids[topic] = writer.register_channel(topic, "cdr", schema)
        for i, data in enumerate(states):
            writer.add_message(ids["/swarm/state"], log_time=i * 16_666_667, data=data, publish_time=0)
        status = EpisodeStatus(header=header(tick_stamp_ns(9)), phase=3, tick=9, elapsed_s=0.15, outcome="captured")
        writer.add_message(
            ids["/episode/status"], log_time=len(states) * 16_666_667, data=status.serialize(), publish_time=0
        )
        writer.finish()


def test_report_skips_and_counts_what_a_node_would_not_take(tmp_path):
    bad_lengths = pack_world_state(
        WorldArrays(5, tick_stamp_ns(5), np.ones((4, 2)), np.ones((4, 2)), *(np.zeros(2),) * 2, np.ones(2), 10.0, 6.0)
    )
    bad_lengths.defender_vy = bad_lengths.defender_vy[:1]
    states = [world_state(t) for t in range(5)] + [
        bad_lengths.serialize(),  # arrays of unequal length
        RNG.bytes(40),  # bytes no WorldState decodes from
        world_state(3),  # an old tick
        *(world_state(t) for t in range(6, 10)),
    ]
    record = tmp_path / "hostile.mcap"
    write_recording(record, states)
    proc = cli("report", str(record), "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "captured" and rep["ticks"] == 9 and rep["defenders_seen"] == 4
    assert rep["skipped"] == {"/swarm/state": 3}
    text = cli("report", str(record))
    assert text.returncode == 0 and "skipped (undecodable or not of this episode): 3 on /swarm/state" in text.stdout
    png = tmp_path / "hostile.png"
    assert cli("report", str(record), "--png", str(png)).returncode == 0 and png.stat().st_size > 0


@pytest.mark.parametrize("command", ["report", "replay"])
@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "is not an MCAP file"),
        (RNG.bytes(5000), "is not an MCAP file"),
        (b"\x89MCAP0\r\n" + RNG.bytes(5000), "holds no complete message"),
    ],
    ids=["zero-length", "random bytes", "MCAP magic then random bytes"],
)
def test_files_that_are_no_recording_get_one_line_and_exit_2(tmp_path, command, content, message):
    path = tmp_path / "broken.mcap"
    path.write_bytes(content)
    proc = cli(command, str(path))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_recording_cut_anywhere_is_read_up_to_its_last_complete_message_or_refused(tmp_path):
    whole = tmp_path / "whole.mcap"
    write_recording(whole, [world_state(t) for t in range(200)], chunk_size=2000)
    data, read = whole.read_bytes(), []
    for cut in np.linspace(8, len(data) - 1, 16).astype(int):
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        proc = cli("report", str(path), "--json")
        assert "Traceback" not in proc.stderr
        assert proc.returncode == 2 or json.loads(proc.stdout)["truncated"], proc.stderr
        read.append(proc.returncode == 0)
    assert sum(read) >= 8  # most cuts keep complete chunks, and those are read


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "expected a mapping"),
        (RNG.bytes(300), "scenario"),
        (b"waypoints: [[1e400, 2]]\n", "waypoints"),
        (b"waypoints: []\n", "waypoints"),
    ],
    ids=["zero-length", "random bytes", "infinite waypoint", "no waypoints"],
)
def test_broken_scenario_files_get_one_line_and_exit_2(tmp_path, content, message):
    path = tmp_path / "broken.yaml"
    path.write_bytes(content)
    proc = cli("run", "--scenario", str(path))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
