"""Seeing a run (issue 18): ``run --live`` serves the graph to a real WebSocket client speaking the Foxglove
protocol, on 127.0.0.1 only; ``run`` draws a live status line on a terminal; ``render`` animates the
recording to GIF (and MP4 where ffmpeg is installed)."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import pty
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import websockets
from PIL import Image

from swarm_infiltration.cli import parser
from swarm_infiltration.launch.progress import status_text
from swarm_infiltration.view.live import live_port_problem, live_warning
from swarm_msgs_py.convert import WorldArrays
from swarm_msgs_py.definitions import typestore
from swarm_msgs_py.runtime.discovery import is_loopback

from conftest import protobuf_class

CLI = str(Path(sys.executable).parent / "swarm-infiltration")
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
WANTED = ("/swarm/state", "/scene", "/attacker/plan", "/swarm_model/estimate")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listeners(port: int) -> list[str]:
    """Local addresses of the TCP sockets listening on ``port`` (from /proc/net/tcp and tcp6)."""
    found = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:
                raw = bytes.fromhex(address)
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, width // 2, 4))
                found.append(socket.inet_ntop(socket.AF_INET if width == 8 else socket.AF_INET6, words))
    return found


async def foxglove_client(port: int, deadline: float, wanted: tuple[str, ...] = WANTED) -> dict:
    """Connect as the Foxglove app does, subscribe to ``wanted`` and keep the first message of each."""
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.5)
    got: dict = {"subprotocol": ws.subprotocol, "listening": listeners(port), "messages": {}, "channels": {}}
    async with ws:
        subscribed: dict[int, str] = {}
        while time.monotonic() < deadline and len(got["messages"]) < len(wanted):
            try:
                frame = await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic()))
            except websockets.ConnectionClosed:  # the episode ended: the caller asserts on what arrived
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                got.setdefault("ops", []).append(op["op"])
                if op["op"] == "serverInfo":
                    got["server_info"] = op
                if op["op"] == "advertise":
                    new = [c for c in op["channels"] if c["topic"] in wanted]
                    got["channels"].update({c["topic"]: c for c in op["channels"]})
                    subs = [{"id": 100 + c["id"], "channelId": c["id"]} for c in new]
                    subscribed.update({100 + c["id"]: c["topic"] for c in new})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif frame[0] == 0x01:  # message data: opcode, subscription id, log time, payload
                sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                got["messages"].setdefault(subscribed[sub_id], frame[13:])
    return got


@pytest.fixture(scope="module")
def live_episode(tmp_path_factory, module_domain_id):
    """A DSS-1 sequence-search episode with ``--live`` and a recording, its stderr on a terminal."""
    folder = tmp_path_factory.mktemp("live")
    record, port = folder / "live.mcap", free_port()
    env = {**os.environ, "ROS_DOMAIN_ID": str(module_domain_id)}
    # a 5-s observation phase leaves the 30-s episode 25 s of plans and estimates to serve
    args = ["run", "--planner", "dss1_cem", "--scenario", "hard", "--defenders", "24", "--time-limit-s", "30"]
    args += ["--model-param", "observe_ticks:=300", "--record", str(record), "--live", "--live-port", str(port)]
    master, slave = pty.openpty()
    proc = subprocess.Popen([CLI, *args], env=env, stdout=subprocess.PIPE, stderr=slave, text=True)
    os.close(slave)
    terminal = bytearray()

    def read_terminal() -> None:
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # EIO: the last writer closed the terminal
                return
            if not chunk:
                return
            terminal.extend(chunk)

    reader = threading.Thread(target=read_terminal, daemon=True)
    reader.start()
    try:
        got = asyncio.run(foxglove_client(port, time.monotonic() + 120))
        out, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=10)
    os.close(master)
    assert proc.returncode == 0, terminal.decode(errors="replace")[-3000:]
    assert set(got["messages"]) == set(WANTED), (sorted(got["messages"]), terminal.decode(errors="replace")[-3000:])
    return {"client": got, "terminal": terminal.decode(errors="replace"), "stdout": out, "record": record}


@pytest.mark.slow
def test_a_foxglove_client_negotiates_subscribes_and_decodes_the_world_state(live_episode):
    got = live_episode["client"]
    assert got["subprotocol"] in SUBPROTOCOLS
    assert got["ops"][:2] == ["serverInfo", "advertise"]
    state = got["channels"]["/swarm/state"]
    assert (state["encoding"], state["schemaEncoding"], state["schemaName"]) == (
        "cdr",
        "ros2msg",
        "swarm_msgs/msg/WorldState",
    )
    assert "float64[] defender_x" in state["schema"]
    # the payload is the CDR the simulator published, read here by rosbags (an independent CDR reader)
    world = typestore().deserialize_cdr(got["messages"]["/swarm/state"], "swarm_msgs/msg/WorldState")
    assert len(world.defender_x) == 24 and world.capture_radius == 6.0 and world.header.frame_id == "world"
    plan = typestore().deserialize_cdr(got["messages"]["/attacker/plan"], "nav_msgs/msg/Path")
    assert 10 <= len(plan.poses) <= 101
    estimate = typestore().deserialize_cdr(got["messages"]["/swarm_model/estimate"], "swarm_msgs/msg/SwarmEstimate")
    assert list(estimate.parameter_names) == ["separation_radius"]


@pytest.mark.slow
def test_the_scene_holds_what_a_person_reads_at_a_glance(live_episode):
    got = live_episode["client"]
    channel = got["channels"]["/scene"]
    assert (channel["encoding"], channel["schemaName"]) == ("protobuf", "foxglove.SceneUpdate")
    scene_type = protobuf_class(base64.b64decode(channel["schema"]), "foxglove.SceneUpdate")
    scene = scene_type.FromString(got["messages"]["/scene"])
    entities = {e.id: e for e in scene.entities}
    assert {"defenders", "attacker", "target", "status"} <= set(entities)
    assert len(entities["defenders"].spheres) == 24
    assert all(e.frame_id == "world" for e in scene.entities)


@pytest.mark.slow
def test_replay_live_serves_the_recording_to_foxglove(live_episode, domain_id):
    port = free_port()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    cmd = [CLI, "replay", str(live_episode["record"]), "--rate", "2", "--live", "--live-port", str(port)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        got = asyncio.run(foxglove_client(port, time.monotonic() + 90, ("/swarm/state", "/scene")))
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and out.startswith("replayed "), err
    world = typestore().deserialize_cdr(got["messages"]["/swarm/state"], "swarm_msgs/msg/WorldState")
    assert len(world.defender_x) == 24 and "/scene" in got["messages"]


@pytest.mark.slow
def test_the_live_view_listens_on_loopback_only(live_episode):
    assert live_episode["client"]["listening"] == ["127.0.0.1"]
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")


def test_a_live_host_beyond_loopback_is_warned_about(capsys):
    live_warning("run", parser().parse_args(["run", "--live", "--live-host", "0.0.0.0"]))
    assert "warning: --live-host 0.0.0.0: the live view is unauthenticated" in capsys.readouterr().err
    live_warning("run", parser().parse_args(["run", "--live"]))
    assert capsys.readouterr().err == ""
    proc = subprocess.run([CLI, "run", "--live-port", "70000"], capture_output=True, text=True)
    assert proc.returncode == 2 and "'70000' is invalid: expected a TCP port in [0, 65535]" in proc.stderr


def test_a_live_port_in_use_is_one_line_that_names_a_free_one(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for command in (["run"], ["replay", str(tmp_path / "none.mcap")]):
            proc = subprocess.run([CLI, *command, "--live", "--live-port", str(port)], capture_output=True, text=True)
            assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
            assert f"error: --live-port {port}: the port is in use on 127.0.0.1; try --live-port " in proc.stderr
            free = int(proc.stderr.split("try --live-port ")[1])
            assert free != port and live_port_problem("127.0.0.1", free) is None


@pytest.mark.slow
def test_run_draws_one_live_status_line_on_a_terminal(live_episode):
    text = live_episode["terminal"]
    assert "\r" in text and "decisions/s" in text and "nearest defender" in text and "model it" in text
    assert "running, tick" in text and "observing, tick" in text
    assert live_episode["stdout"].startswith("outcome: ")


def test_status_text_reads_the_state_and_the_diagnostics():
    world = WorldArrays(
        120,
        0,
        np.array([[10.0, 0.0], [0.0, 30.0]]),
        np.zeros((2, 2)),
        np.zeros(2),
        np.zeros(2),
        np.array([30.0, 40.0]),
        10,
        6,
    )
    text = status_text(world, "running", {"decisions_per_s": "59.6"}, {"iteration": "17"})
    assert text == "running, tick 120, 2.0 s, target 50 px, nearest defender 10 px, 60 decisions/s, model it 17"
    assert status_text(world, "", {"decisions_per_s": "junk"}, {}).startswith("starting, tick 120")


@pytest.mark.slow
def test_render_animates_the_recording_as_a_gif(live_episode, tmp_path):
    out = tmp_path / "run.gif"
    proc = subprocess.run(
        [
            CLI,
            "render",
            str(live_episode["record"]),
            "--out",
            str(out),
            "--fps",
            "10",
            "--speed",
            "4",
            "--width",
            "320",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    gif = Image.open(out)
    assert gif.format == "GIF" and gif.width == 320 and gif.n_frames > 10
    first = gif.convert("RGB")
    gif.seek(gif.n_frames - 1)
    assert first.tobytes() != gif.convert("RGB").tobytes()  # the swarm moved
    assert f"{gif.n_frames} frames" in proc.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed (Debian: apt install ffmpeg)")
def test_render_writes_an_mp4_through_ffmpeg(live_episode, tmp_path):
    out = tmp_path / "run.mp4"
    proc = subprocess.run(
        [CLI, "render", str(live_episode["record"]), "--out", str(out), "--speed", "4"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    probe = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=codec_name,nb_read_frames",
            "-of",
            "json",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    stream = json.loads(probe.stdout)["streams"][0]
    assert stream["codec_name"] == "h264" and int(stream["nb_read_frames"]) > 30


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "x.avi"], "expected a .mp4 or .gif file"),
        (["--out", "/nowhere/x.gif"], "folder does not exist"),
        (["--out", "x.gif", "--fps", "0"], "'0' is invalid: expected a positive number"),
    ],
)
def test_render_usage_errors_exit_2(args, message, tmp_path):
    proc = subprocess.run(
        [CLI, "render", str(tmp_path / "none.mcap"), *args], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
