"""The experiment campaign: episode planning, domain claims, the results file and its resumption, the
statistics and figures, and two-episode sweeps end to end, locally and through a real local Ray cluster."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarm_infiltration.experiments import sweep as sweeping
from swarm_infiltration.experiments.campaign import (
    Config,
    fisher_p,
    group,
    learning_curves,
    load_results,
    markdown_table,
    mean_interval,
    success_interval,
    welch_p,
)
from swarm_infiltration.experiments.campaign_spec import CampaignSpecError, Series, load_campaign
from swarm_infiltration.experiments.plots import FIGURES, plot
from swarm_infiltration.experiments.sweep import (
    COLUMNS,
    RESULTS_FILE,
    SWEEP_LOG,
    EpisodeSpec,
    ResultsFile,
    SweepError,
    claimed_domain_id,
    episode_row,
    plan_episodes,
    run_episode,
)

from conftest import REPO

CLI = str(Path(sys.executable).parent / "swarm-infiltration")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def cli(args: list[str], env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], env=env, capture_output=True, text=True, timeout=timeout)


def summary(outcome: str, time_s: float | None, planner: str = "naive") -> dict:
    return {
        "outcome": outcome,
        "ticks": 1200,
        "time_to_target_s": time_s,
        "time_after_learning_s": None if time_s is None else time_s - (0 if planner == "naive" else 1000 / 60),
        "decisions_per_s": 50.0,
        "planner_cycle_ms_p50": 3.0,
        "naive_fallbacks": 0.0,
        "command_latency_ticks_p50": 1.0,
        "tick_rate_hz": 60.0,
        "tick_jitter_ms_p99": 0.3,
        "tick_overruns": 0.0,
        "model": {} if planner == "naive" else {"cycle_ms_p50": "12.5", "cycles": "300"},
        "version": "test",
    }


def synthetic_rows(tmp_path: Path) -> Path:
    """A results file of two scenarios x two planners with known outcomes."""
    results = ResultsFile(tmp_path)
    dss = {
        "dss_errors": {
            "separation_radius": {"nse_final": 0.01, "curve": [[1000 / 60, 0.25], [20.0, 0.04], [30.0, 0.01]]}
        },
    }
    captured = summary("captured", None)
    for scenario in ("medium", "hard"):
        for seed in range(6):
            naive = EpisodeSpec(scenario, 60, "naive", seed, seed)
            ours = EpisodeSpec(scenario, 60, "dss1", seed, seed)
            results.append(episode_row(naive, summary("reached", 100.0 + seed) if seed < 5 else captured, {}))
            mc = summary("reached", 60.0 + seed, "dss1") if seed % 2 == 0 else summary("captured", None, "dss1")
            results.append(episode_row(ours, mc, dss))
    return tmp_path


def test_plan_is_repeat_major_with_paired_seeds():
    specs = plan_episodes(["medium", "hard"], [60, 120], ["naive", "has"], repeats=3, seed=10)
    assert len(specs) == 2 * 2 * 2 * 3 and len({s.key for s in specs}) == len(specs)
    assert [s.repeat for s in specs[:8]] == [0] * 8  # every configuration once before any second repeat
    assert {s.seed for s in specs if s.repeat == 2} == {12}
    assert specs[0].key == "medium/60/naive/10"


def test_provenance_is_the_commit_of_this_checkout_or_the_installed_version():
    here = Path(sweeping.__file__).resolve()
    if REPO / "launch_scripts" in here.parents:  # run from the checkout: its HEAD, +dirty with uncommitted changes
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert sweeping.provenance().partition("+")[0] == head.strip() and len(head.strip()) == 40
    else:
        assert sweeping.provenance().endswith(" (installed)")


def test_claimed_domains_are_exclusive_and_released(tmp_path):
    with claimed_domain_id(tmp_path) as first, claimed_domain_id(tmp_path) as second:
        assert first != second and min(first, second) >= 101
    with claimed_domain_id(tmp_path) as again:
        assert again == first


def test_a_failed_episode_is_tried_once_more_and_its_failed_attempts_are_kept(monkeypatch):
    spec = plan_episodes(["easy"], [20], ["naive"], 1, 0)[0]
    outcomes = iter([{"key": spec.key, "error": "node 'planner' was killed by SIGKILL"}, {"key": spec.key, "x": 1}])
    monkeypatch.setattr(sweeping, "_attempt", lambda *_: next(outcomes))
    row = run_episode(spec)
    assert row["x"] == 1 and row["failed_attempts"] == [
        {"attempt": 1, "key": spec.key, "error": "node 'planner' was killed by SIGKILL"}
    ]
    twice = iter([{"key": spec.key, "error": "first"}, {"key": spec.key, "error": "second"}])
    monkeypatch.setattr(sweeping, "_attempt", lambda *_: next(twice))
    row = run_episode(spec)
    assert row["error"] == "second" and [a["error"] for a in row["failed_attempts"]] == ["first", "second"]


def test_results_file_resumes_and_refuses_other_columns(tmp_path):
    folder = synthetic_rows(tmp_path)
    rows = ResultsFile(folder).rows
    assert len(rows) == 24 and list(rows[0]) == COLUMNS
    assert "hard/60/dss1/3" in ResultsFile(folder).finished
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / RESULTS_FILE).write_text("key,outcome\nx,reached\n")
    with pytest.raises(SweepError, match="other columns"):
        ResultsFile(tmp_path / "other")


def test_intervals_and_tests_match_known_values():
    mean, half = mean_interval([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5 and half == pytest.approx(5.841 * 1.2910 / 2, rel=1e-3)  # t(0.995, 3) s / sqrt(n)
    low, high = success_interval(5, 10)
    assert low < 0.5 < high and low == pytest.approx(1 - high)
    assert success_interval(0, 5)[0] == 0.0
    assert math.isnan(mean_interval([7.0])[1])
    a = Config("hard", 60, "dss1", [{"success": 1.0}] * 10)
    b = Config("hard", 60, "naive", [{"success": 0.0}] * 10)
    assert fisher_p(a, b) < 0.01 and fisher_p(a, a) == 1.0
    assert welch_p([60.0, 61.0, 62.0, 60.5], [100.0, 101.0, 99.0, 100.5]) < 0.01
    assert math.isnan(welch_p([60.0], [100.0, 101.0]))


def test_table_and_learning_curves_from_results(tmp_path):
    rows = load_results(synthetic_rows(tmp_path))
    configs = group(rows)
    assert list(configs) == [
        ("medium", 60, "naive"),
        ("medium", 60, "dss1"),
        ("hard", 60, "naive"),
        ("hard", 60, "dss1"),
    ]
    table = markdown_table(configs)
    line = next(x for x in table.splitlines() if x.startswith("| hard | 60 | dss1 |"))
    assert "| 6 | 50% [" in line and "≤ 75 %" in line and "≈ 55" in line
    assert "62.0 ± " in line and "(3)" in line  # successes only: seeds 0, 2, 4 (60, 62, 64 s)
    grid, med, _q1, _q3, n = learning_curves(rows, "dss1", "separation_radius")
    assert n == 12 and grid[0] == 0.0 and med[0] == pytest.approx(0.25) and med[-1] == pytest.approx(0.01)


def test_plot_writes_every_figure_and_the_table(tmp_path):
    written = plot(synthetic_rows(tmp_path))
    assert {p.name for p in written} == {*FIGURES.values(), "results.md", "README.md"}
    for name in FIGURES.values():
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    assert "| medium | 60 | dss1 |" in (tmp_path / "results.md").read_text()
    page = (tmp_path / "README.md").read_text()
    # one row per series: medium/60 and hard/60 cells, then all; dss1 reached on seeds 0, 2, 4 of 0-5 per cell
    assert "| dss1 | 3/6, 62.0 s | 3/6, 62.0 s | 6/12, 62.0 s | unrecorded |" in page
    assert "LOG.md" not in page  # no log in this folder to link


def test_a_campaign_file_gives_series_and_the_command_line_overrides_it(tmp_path):
    path = tmp_path / "campaign.yaml"
    path.write_text(
        "scenarios: [hard]\ndefenders: [120]\nrepeats: 2\nseed: 5\ntime_limit_s: 90\n"
        "planner_params: {threads: 1}\n"
        "series:\n  - planner: dss1_cem\n  - planner: dss1_cem\n    planner_params: {budget_ms: 36}\n"
    )
    spec = load_campaign(path)
    assert spec.options == {"scenarios": ["hard"], "defenders": [120], "repeats": 2, "seed": 5, "time_limit_s": 90.0}
    assert spec.series == (
        Series("dss1_cem", planner_params=("threads:=1",)),
        Series("dss1_cem", planner_params=("budget_ms:=36", "threads:=1")),
    )
    specs = plan_episodes(["hard"], [120], spec.series, 2, 5)
    assert [s.key for s in specs[:2]] == [
        "hard/120/dss1_cem[planner.threads=1]/5",
        "hard/120/dss1_cem[planner.budget_ms=36,planner.threads=1]/5",
    ]
    assert specs[1].params == {"planner": {"budget_ms": 36, "threads": 1}}


def test_bad_campaign_files_are_one_line_errors(tmp_path):
    for text, needle in [
        ("repeat: 3", "unknown key 'repeat'"),
        ("planners: [dqn]", "planner 'dqn' is not a planner"),
        ("defenders: [0]", "expected a list of positive integers"),
        ("series: [{planner: naive, planer_params: {}}]", "series[0] has unknown key 'planer_params'"),
        ("planners: [naive]\nseries: []", "not both"),
        ("[1, 2", "not YAML"),
    ]:
        path = tmp_path / "campaign.yaml"
        path.write_text(text)
        with pytest.raises(CampaignSpecError, match=re.escape(needle)):
            load_campaign(path)


def test_bad_sweep_and_plot_arguments_exit_2(tmp_path):
    for args, needle in [
        (["sweep", "--out", str(tmp_path), "--scenarios", "nowhere"], "--scenarios"),
        (["sweep", "--out", str(tmp_path), "--planners", "dqn"], "invalid choice: 'dqn'"),
        (["sweep", "--out", str(tmp_path), "--repeats", "0"], "--repeats"),
        (["sweep", "--out", str(tmp_path), "--campaign", str(tmp_path / "none.yaml")], "cannot be read"),
        (["sweep", "--out", str(tmp_path), "--planners", "naive", "--planner-param", "bogus:=1"], "no parameter"),
        (["plot", str(tmp_path / "missing")], "has no results.csv"),
    ]:
        proc = cli(args)
        assert proc.returncode == 2 and needle in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as stream:
        return list(csv.DictReader(stream))


SWEEP = ["sweep", "--scenarios", "easy", "--defenders", "20", "--planners", "naive", "--repeats", "2"]


def check_rows(rows: list[dict[str, str]]) -> None:
    assert sorted(r["key"] for r in rows) == ["easy/20/naive/0", "easy/20/naive/1"]
    for row in rows:
        assert list(row) == COLUMNS
        assert row["outcome"] in {"reached", "captured", "timeout"}
        assert int(row["ticks"]) > 100 and float(row["decisions_per_s"]) > 10
        assert (row["outcome"] == "reached") == (row["time_to_target_s"] != "") == (row["success"] == "1")
        assert int(row["domain_id"]) >= 101 and row["version"]


@pytest.mark.slow
def test_two_episode_sweep_resumes_and_plots(tmp_path):
    out = tmp_path / "campaign"
    proc = cli([*SWEEP, "--out", str(out), "--concurrency", "2"])
    assert proc.returncode == 0, proc.stderr
    assert "2 episodes run, 0 already finished, 0 failed" in proc.stdout
    assert "2/2" in proc.stderr  # the progress bar
    rows = read_csv(out / RESULTS_FILE)
    check_rows(rows)
    assert rows[0]["domain_id"] != rows[1]["domain_id"]  # concurrent episodes on separate domains
    before = (out / RESULTS_FILE).read_bytes()
    again = cli([*SWEEP, "--out", str(out)])
    assert again.returncode == 0 and "0 episodes run, 2 already finished" in again.stdout
    assert (out / RESULTS_FILE).read_bytes() == before
    invocations = [json.loads(line) for line in (out / SWEEP_LOG).read_text().splitlines()]
    assert [len(i["episodes"]) for i in invocations] == [2, 2]
    # a third repeat, stopped with SIGTERM while its nodes run: exit 143, its nodes stop, the results stay as they were
    sweep = subprocess.Popen([CLI, *SWEEP[:-1], "3", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert wait_until(lambda: episode_nodes(seed=2), timeout=120)
    sweep.send_signal(signal.SIGTERM)
    _, err = sweep.communicate(timeout=60)
    assert sweep.returncode == 143 and b"interrupted after 0 of 1 episodes" in err, err
    assert wait_until(lambda: not episode_nodes(seed=2), timeout=30)
    assert (out / RESULTS_FILE).read_bytes() == before
    drawn = cli(["plot", str(out)])
    assert drawn.returncode == 0, drawn.stderr
    assert all((out / name).read_bytes().startswith(PNG_MAGIC) for name in FIGURES.values())
    assert "| easy | 20 | naive | 2 |" in (out / "results.md").read_text()


def episode_nodes(seed: int) -> list[int]:
    """The pids of this test's node processes (easy, 20 defenders) of one seed."""
    marks = (b"swarm_sim.simulator_node", b'scenario:="easy"', b"defenders:=20", f"seed:={seed}\0".encode())
    found = []
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes() if entry.name.isdigit() else b""
        except OSError:
            continue
        if all(mark in cmdline for mark in marks):
            found.append(int(entry.name))
    return found


def wait_until(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.slow
def test_two_episode_sweep_through_a_local_ray_cluster(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional extra [ray]")
    ray = str(Path(sys.executable).parent / "ray")
    # loopback only: the node address is 127.0.0.1 and nothing reports usage
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    port = free_port()
    temp = Path("/tmp") / f"ray-test-{os.getpid()}"  # Ray's socket paths must stay short
    head = [ray, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2"]
    started = subprocess.run(
        [*head, "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert started.returncode == 0, started.stderr
    try:
        out = tmp_path / "ray-campaign"
        proc = cli([*SWEEP, "--out", str(out), "--ray-address", f"127.0.0.1:{port}"], env)
        assert proc.returncode == 0, proc.stderr
        assert "2 episodes run, 0 already finished, 0 failed" in proc.stdout
        check_rows(read_csv(out / RESULTS_FILE))
    finally:
        stopped = subprocess.run([ray, "stop", "--force"], env=env, capture_output=True, text=True, timeout=120)
    assert stopped.returncode == 0, stopped.stderr
