"""The registries (swarm_models.registry, attacker_planner.registry): a toy model and a toy planner, each one
module plus one entry-point line, run through the offline loop, the plots, ``run`` and ``sweep`` with no
other edit; and no model or planner name is compared outside the registries."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from attacker_planner import registry as planner_registry
from swarm_models import registry as model_registry

from conftest import REPO

TOY = textwrap.dedent(
    '''
    """A toy model (the swarm's centroid as its one waypoint) and a toy planner (go for the target, away
    from that waypoint when it is near), as a user's own package would add them."""
    from dataclasses import dataclass

    import numpy as np

    from attacker_planner.planners import BasePlanner
    from attacker_planner.registry import PlannerSpec
    from swarm_models.registry import ModelSpec
    from swarm_msgs_py.convert import SwarmEstimate, header
    from swarm_msgs_py.settings import setting


    @dataclass(frozen=True)
    class CentroidParams:
        every: int = setting(5, "toy: ticks between estimates", low=1)


    class Centroid:
        def __init__(self, params, seed=0):
            self.params, self.latest, self.sent = params, None, -1

        def warm_up(self):
            pass

        def observe(self, world):
            self.latest = world

        def update(self, clock):
            w = self.latest
            if w is None or w.tick - self.sent < self.params.every or not len(w.defender_pos):
                return None
            self.sent = w.tick
            c = w.defender_pos.mean(axis=0)
            return SwarmEstimate(
                header=header(w.stamp_ns), source_tick=w.tick, parameter_names=[], parameter_values=[],
                waypoint_x=[float(c[0])], waypoint_y=[float(c[1])], current_waypoint=0, iteration=w.tick,
                fit_error=0.0,
            )

        def diagnostics(self):
            return {"toy_estimates": self.sent}

        def quality(self, scenario, published, states):
            return {"toy_estimates": len(published)}


    @dataclass(frozen=True)
    class AvoidParams:
        avoid_px: float = setting(150.0, "toy: distance below which it turns away from the centroid", low=0.0)


    class Avoid(BasePlanner):
        def plan(self, world, output, clock):
            if output is None:
                return np.zeros(2)
            go = world.target - world.attacker_pos
            away = world.attacker_pos - output["waypoints"][0]
            if np.linalg.norm(away) < self.params.avoid_px:
                go = go / np.linalg.norm(go) + 2.0 * away / max(np.linalg.norm(away), 1e-9)
            return 0.1 * go / max(np.linalg.norm(go), 1e-9)


    MODEL = ModelSpec(
        "toy_centroid", "toy_plugins:Centroid", "toy_plugins:CentroidParams", "/swarm_model/toy",
        "swarm_msgs/msg/SwarmEstimate", "swarm_models.outputs:estimate_of", "toy centroid",
    )
    PLANNER = PlannerSpec(
        "toy_avoid", "toy_plugins:Avoid", "toy_plugins:AvoidParams", "toy_centroid", "toy avoid", "tab:cyan"
    )
    '''
)
ENTRY_POINTS = """
[swarm_infiltration.models]
toy_centroid = toy_plugins:MODEL

[swarm_infiltration.planners]
toy_avoid = toy_plugins:PLANNER
"""


@pytest.fixture
def toy_plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder holding the toy module and its distribution's entry points, on sys.path; the registries
    as they were are restored afterwards."""
    (tmp_path / "toy_plugins.py").write_text(TOY)
    info = tmp_path / "toy_plugins-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-plugins\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    planners_before, models_before = dict(planner_registry.PLANNERS), dict(model_registry.MODELS)
    monkeypatch.setattr(planner_registry.PLANNERS, "plugins_loaded", False)
    monkeypatch.setattr(model_registry.MODELS, "plugins_loaded", False)
    yield tmp_path
    for table, before in ((planner_registry.PLANNERS, planners_before), (model_registry.MODELS, models_before)):
        table.clear()
        table.update(before)
    sys.modules.pop("toy_plugins", None)


def test_a_toy_model_and_planner_run_offline_and_appear_in_the_plots(toy_plugins, tmp_path):
    from swarm_infiltration.experiments.offline import OfflineEpisode
    from swarm_infiltration.experiments.plots import plot
    from swarm_infiltration.experiments.sweep import EpisodeSpec, ResultsFile, episode_row
    from swarm_sim.scenario import load_scenario

    assert "toy_avoid" in planner_registry.planners() and "toy_centroid" in model_registry.models()
    row = OfflineEpisode(load_scenario("medium"), 20, "toy_avoid", time_limit_s=25.0).run()
    assert row["decisions"] > 100 and row["model_updates"] > 100 and row["toy_estimates"] == row["model_updates"]
    assert row["outcome"] in ("reached", "captured", "timeout")
    out = tmp_path / "results"
    out.mkdir()
    results = ResultsFile(out)
    for seed, outcome in enumerate(("reached", "captured")):
        spec = EpisodeSpec("medium", 20, "toy_avoid", seed, seed, planner_params=("avoid_px:=90",))
        summary = {
            "outcome": outcome,
            "ticks": 1500,
            "time_to_target_s": 25.0 if outcome == "reached" else None,
            "time_after_learning_s": None,
            "decisions_per_s": 60.0,
            "planner_cycle_ms_p50": 0.1,
            "naive_fallbacks": 0,
            "command_latency_ticks_p50": 1,
            "tick_rate_hz": 60.0,
            "tick_jitter_ms_p99": 1.0,
            "tick_overruns": 0,
            "version": "0.1.0",
        }
        results.append(episode_row(spec, summary, {}) | {"domain_id": 1, "host": "h", "wall_s": 1, "commit": "c"})
    plot(out)
    table = (out / "results.md").read_text()
    assert "| medium | 20 | toy_avoid[planner.avoid_px=90] | 2 | 50% " in table


@pytest.mark.slow
def test_a_toy_planner_runs_as_a_node_graph_through_run_and_sweep(toy_plugins, tmp_path, node_env):
    env = {**node_env, "PYTHONPATH": os.pathsep.join([str(toy_plugins), node_env.get("PYTHONPATH", "")])}
    cli = str(Path(sys.executable).parent / "swarm-infiltration")
    short = ["--defenders", "20", "--time-limit-s", "6", "--sim-param", "observe_ticks:=60"]
    run = subprocess.run(
        [cli, "run", "--planner", "toy_avoid", *short, "--json", "--model-param", "every:=3"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["planner"] == "toy_avoid" and float(summary["model"]["toy_estimates"]) > 0
    assert float(summary["planner_status"]["decisions"]) > 30
    sweep = subprocess.run(
        [
            cli,
            "sweep",
            "--out",
            str(tmp_path / "out"),
            "--scenarios",
            "medium",
            "--planners",
            "toy_avoid",
            "--repeats",
            "1",
            "--planner-param",
            "avoid_px:=90",
            *short,
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert sweep.returncode == 0, sweep.stderr
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) == 2 and ',toy_avoid,"toy_avoid[sim.observe_ticks=60,planner.avoid_px=90]",' in rows[1]


KIND_COMPARISON = re.compile(
    r"""(==|!=|\bin\b)\s*\(?\s*["'](naive|naive_flee|has|dss|dss1|dss3|has_cem|dss1_cem|dss3_cem)["']"""
    r"""|["'](naive|naive_flee|has|dss|dss1|dss3|has_cem|dss1_cem|dss3_cem)["']\s*(==|!=)"""
    r"""|\.(startswith|endswith)\(["'](dss|has|_cem)"""
)


def test_no_model_or_planner_name_is_compared_outside_the_registries():
    offenders = []
    for folder in ("src", "launch_scripts"):
        for path in (REPO / folder).rglob("*.py"):
            if path.name == "registry.py":
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if KIND_COMPARISON.search(line):
                    offenders.append(f"{path.relative_to(REPO)}:{number}: {line.strip()}")
    assert offenders == []
