"""Episodes through the launcher: end to end with recording, exit statuses, no process left behind,
a recorder killed with SIGKILL, replay into a model node, and the run report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from swarm_infiltration.recording.bag import read_recording
from swarm_infiltration.recording.report import report
from swarm_msgs_py.convert import stamp_ns, unpack_ellipse_forecast
from swarm_msgs_py.runtime import QOS_RELIABLE_LATEST, Node, message_type
from swarm_sim.scenario import load_scenario, stamp_tick

from conftest import spin_until, swarm_processes

pytestmark = pytest.mark.slow
CLI = str(Path(sys.executable).parent / "swarm-infiltration")


def cli(args, env, timeout=300):
    return subprocess.run([CLI, *args], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def naive_episode(tmp_path_factory, module_domain_id):
    folder = tmp_path_factory.mktemp("naive")
    record = folder / "naive.mcap"
    env = {**os.environ, "ROS_DOMAIN_ID": str(module_domain_id)}
    proc = cli(
        [
            "run",
            "--planner",
            "naive",
            "--scenario",
            "easy",
            "--defenders",
            "20",
            "--seed",
            "3",
            "--record",
            str(record),
            "--rate-hz",
            "120",
            "--json",
        ],
        env,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), record


def test_naive_on_easy_reaches_the_target_and_is_recorded(naive_episode):
    summary, record = naive_episode
    assert summary["outcome"] == "reached" and summary["time_to_target_s"] > 0
    assert {"ticks", "planner", "scenario", "defenders", "seed", "decisions_per_s", "model"} <= set(summary)
    assert summary["decisions_per_s"] > 30
    with AnyReader([record]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        status = [c for c in reader.connections if c.topic == "/episode/status"]
        final = [reader.deserialize(raw, con.msgtype) for con, _, raw in reader.messages(connections=status)][-1]
    assert counts["/swarm/state"] == ("swarm_msgs/msg/WorldState", summary["ticks"] + 1)  # every tick, none lost
    assert counts["/attacker/cmd_accel"][0] == "geometry_msgs/msg/AccelStamped"
    assert counts["/clock"][1] >= 0.9 * summary["ticks"] and counts["/swarm/defender_poses"][1] > 0
    assert final.outcome == "reached" and final.tick == summary["ticks"]
    with record.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}["swarm_infiltration"]
        channel = next(c for c in reader.get_summary().channels.values() if c.topic == "/swarm/state")
        first = next(reader.iter_decoded_messages(topics=["/swarm/state"]))[3]
    assert json.loads(meta["config"])["seed"] == 3 and meta["seed"] == "3" and meta["version"]
    assert "reliability: reliable" in channel.metadata["offered_qos_profiles"]
    assert len(first.defender_x) == 20


def test_report_reads_the_run_and_draws_it(naive_episode, tmp_path):
    _summary, record = naive_episode
    png = tmp_path / "run.png"
    proc = subprocess.run(
        [CLI, "report", str(record), "--json", "--png", str(png)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "reached" and not rep["truncated"]
    assert rep["command_latency_ticks"]["p50"] <= 2 and rep["decisions_per_s"] > 30
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--scenario", "insane"], "expected one of hard, medium, easy or a YAML scenario file"),
        (["run", "--defenders", "-3"], "--defenders: '-3' is out of range"),
        (["run", "--planner", "dss2"], "invalid choice: 'dss2'"),
        (["run", "--sim-param", "rate_hz"], "expected NAME:=VALUE"),
        (["run", "--record", "/no/such/folder/x.mcap"], "folder does not exist"),
        (["replay", "/no/such/file.mcap"], "no such file"),
        (["report", __file__], "is not an MCAP file"),
    ],
)
def test_usage_errors_exit_2(args, message):
    proc = subprocess.run([CLI, *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_a_failing_node_fails_the_episode_and_nothing_is_left_behind(domain_id):
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    proc = cli(["run", "--planner-param", "no_such_parameter:=1"], env, timeout=120)
    assert proc.returncode == 1 and "node 'planner' exited with status 2" in proc.stderr
    assert swarm_processes(domain_id) == []


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_every_child_and_sets_the_exit_status(signum, status, domain_id):
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    proc = subprocess.Popen(
        [CLI, "run", "--planner", "has", "--defenders", "30"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while len(swarm_processes(domain_id)) < 4 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(swarm_processes(domain_id)) >= 4  # launcher, simulator, model, planner up
    proc.send_signal(signum)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == status and f"interrupted by {signal.Signals(signum).name}" in err
    assert swarm_processes(domain_id) == []


def test_recorder_killed_with_sigkill_leaves_a_readable_file(tmp_path, node_env):
    record = tmp_path / "killed.mcap"
    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "swarm_sim.simulator_node",
            "--ros-args",
            "-p",
            "defenders:=240",
            "-p",
            "expected_subscribers:=1",
            "-p",
            "time_limit_s:=60",
        ],
        env=node_env,
    )
    rec = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "swarm_infiltration.recording.recorder",
            "--ros-args",
            "-p",
            f"output:={record}",
            "-p",
            "chunk_size:=65536",
        ],
        env=node_env,
    )
    try:
        deadline = time.monotonic() + 60
        while (not record.exists() or record.stat().st_size < 400_000) and time.monotonic() < deadline:
            time.sleep(0.1)
        rec.kill()
        rec.wait(timeout=10)
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=30)
    recording = read_recording(str(record))
    assert recording.truncated
    states = recording.decoded("/swarm/state")
    assert len(states) > 20 and len(states[-1][1].defender_x) == 240
    ticks = [m.tick for _, m in states]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))


def test_has_on_a_replay_gives_the_ellipses_it_gave_live(tmp_path, node_env, context, another_domain_id):
    record = tmp_path / "has.mcap"
    live_env = {**os.environ, "ROS_DOMAIN_ID": str(another_domain_id)}
    proc = cli(
        [
            "run",
            "--planner",
            "has",
            "--scenario",
            "medium",
            "--defenders",
            "60",
            "--time-limit-s",
            "9",
            "--rate-hz",
            "30",
            "--record",
            str(record),
            "--model-param",
            "budget_ms:=0",
            "--json",
        ],
        live_env,
    )
    assert proc.returncode == 0, proc.stderr
    # at half the speed, so that the live model, which updates on every sample here, takes every one
    assert int(json.loads(proc.stdout)["model"]["samples_skipped"]) == 0, proc.stdout
    live = {
        s.source_tick: s
        for s in (unpack_ellipse_forecast(m) for _, m in read_recording(str(record)).decoded("/swarm_model/ellipses"))
    }
    assert len(live) > 10
    model = subprocess.Popen(
        [sys.executable, "-m", "swarm_models.model_node", "--ros-args", "-p", "model:=has", "-p", "budget_ms:=0"],
        env=node_env,
    )
    replayed: dict = {}
    node = Node("collector", context=context)
    node.create_subscription(
        message_type("swarm_msgs/msg/EllipseForecast"),
        "/swarm_model/ellipses",
        lambda m: replayed.__setitem__(m.source_tick, unpack_ellipse_forecast(m)),
        QOS_RELIABLE_LATEST,
    )
    probe = node.create_publisher(message_type("swarm_msgs/msg/WorldState"), "/swarm/state", QOS_RELIABLE_LATEST)
    try:  # the replay starts once the model listens (it takes seconds to start), or it misses the first states
        assert spin_until(context, lambda: probe.get_subscription_count() >= 1, timeout=60)
        # at a quarter of the simulator's usual speed, so that this model never skips a sample either (the
        # live run had the whole machine; this one shares it with the replay and the test)
        replay = subprocess.Popen(
            [CLI, "replay", str(record), "--topics", "/swarm/state", "--rate", "0.5"], env=node_env
        )
        assert spin_until(context, lambda: replay.poll() is not None, timeout=120)
        spin_until(context, lambda: max(replayed, default=0) >= max(live), timeout=60)
    finally:
        model.send_signal(signal.SIGINT)
        model.wait(timeout=30)
    common = sorted(set(live) & set(replayed))
    assert len(common) >= 0.8 * len(live)
    for tick in common:
        np.testing.assert_allclose(replayed[tick].observed, live[tick].observed, rtol=0, atol=1e-9)
        # without a budget, one update per sample, in order: the forecast is a function of the samples alone
        np.testing.assert_allclose(replayed[tick].forecast, live[tick].forecast, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("waypoints", ["inferred", "centroid"])
def test_dss_episode_learns_and_plans_with_its_estimate(tmp_path, waypoints, domain_id):
    record = tmp_path / "dss.mcap"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    proc = cli(
        [
            "run",
            "--planner",
            "dss1",
            "--scenario",
            "hard",
            "--defenders",
            "40",
            "--time-limit-s",
            "24",
            "--record",
            str(record),
            "--model-param",
            f"waypoints:={waypoints}",
            "--json",
        ],
        env,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert int(summary["model"]["iteration"]) > 10
    assert 20.0 <= float(summary["model"]["estimate.separation_radius"]) <= 60.0
    estimates = [m for _, m in read_recording(str(record)).decoded("/swarm_model/estimate")]
    assert estimates and list(estimates[-1].parameter_names) == ["separation_radius"]
    published = np.column_stack([estimates[-1].waypoint_x, estimates[-1].waypoint_y])
    assert 0 <= estimates[-1].current_waypoint < len(published)
    if waypoints == "inferred":  # from the states received over DDS: hard's two true waypoints
        assert int(summary["model"]["waypoints_inferred"]) == 2
        assert int(summary["model"]["waypoint_inferences_rejected"]) == 0
        truth = load_scenario("hard").waypoint_array
        assert np.allclose(published, truth, atol=1e-6) or np.allclose(published, truth[::-1], atol=1e-6)
    else:  # the paper's W~ and the drive target
        assert int(summary["model"]["waypoints_inferred"]) == 0
        assert len(published) >= 3
        assert 0.0 <= float(summary["model"]["drive_target_error_px"]) < 100.0  # px per defender after e ticks
    # the planner moved the attacker with the model, not with the naive fallback
    assert summary["naive_fallbacks"] is not None and summary["naive_fallbacks"] < 30
    # holding still while the model observes is not deciding: the rate is that of the acting phase, as the
    # recording measures it
    rec = read_recording(str(record))
    commands = [(stamp_tick(stamp_ns(c.header)), c.accel.linear) for _, c in rec.decoded("/attacker/cmd_accel")]
    assert all(a.x == a.y == 0.0 for tick, a in commands if tick < 1000)
    assert any(a.x != 0.0 or a.y != 0.0 for tick, a in commands if tick >= 1000)
    measured = report(rec)["decisions_per_s"]
    assert summary["decisions_per_s"] > 10 and summary["decisions_per_s"] == pytest.approx(measured, rel=0.2)


@pytest.mark.parametrize("planner", ["dss1_cem", "has_cem"])
def test_the_sequence_search_drives_the_attacker_with_either_model(planner, domain_id):
    """The sequence search over DDS: every acting decision comes from it (no naive fallback), and its
    diagnostics say what the plan predicts and how many candidates each cycle weighed."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    run = ["run", "--planner", planner, "--scenario", "hard", "--defenders", "40", "--time-limit-s", "14", "--json"]
    observe = ["--sim-param", "observe_ticks:=300", "--model-param", "observe_ticks:=300"]  # 5 s, not 16.7
    proc = cli([*run, *observe], env)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    status = summary["planner_status"]
    assert status["search"] == "cem" and summary["naive_fallbacks"] == 0
    assert float(status["decisions"]) > 30 and float(status["candidates_p50"]) > 48
    assert 0.0 <= float(status["predicted_capture_probability"]) <= 1.0
    assert float(status["predicted_clearance_px"]) >= 0.0 or float(status["predicted_clearance_px"]) == -1.0
    assert {"predicted_ticks_to_target", "rounds", "rescored", "cycle_ms_p50"} <= set(status)
    if planner == "has_cem":
        assert "stale_forecasts" in status
    else:
        assert float(status["forecast_error_px.lag_10"]) >= 0.0


def test_offered_qos_profiles_are_plain_rosbag2_yaml():
    import yaml

    from swarm_infiltration.recording.recorder import offered_qos_yaml
    from swarm_msgs_py.runtime import QOS_LATCHED

    text = offered_qos_yaml(QOS_LATCHED)
    assert "&" not in text and "*" not in text  # no YAML anchors: every reader parses it
    (profile,) = yaml.safe_load(text)
    assert (profile["history"], profile["depth"], profile["reliability"], profile["durability"]) == (
        "keep_last",
        1,
        "reliable",
        "transient_local",
    )
    assert profile["deadline"] == {"sec": 9223372036, "nsec": 854775807}
