"""Built-in, user and random scenario files; malformed or out-of-range files name the offending field."""

import numpy as np
import pytest

from swarm_infiltration import cli
from swarm_sim.random_scenario import RANGES, random_scenario, random_scenario_data
from swarm_sim.scenario import BUILTIN_WAYPOINTS, ScenarioError, load_scenario
from swarm_sim.world import reset, step


def test_builtin_scenarios_use_the_original_dss_waypoints():
    assert load_scenario("hard").waypoints == ((550.0, 535.0), (550.0, 485.0))
    assert len(load_scenario("medium").waypoints) == 3 and len(load_scenario("easy").waypoints) == 4
    easy = load_scenario("easy")
    assert (easy.target, easy.target_radius, easy.capture_radius, easy.spawn) == (
        (550.0, 500.0),
        10.0,
        6.0,
        (450.0, 510.0),
    )
    assert easy.boids.separation_radius == 30.0 and easy.defenders_see_attacker


def test_scenario_file_sets_every_field(tmp_path):
    path = tmp_path / "ring.yaml"
    path.write_text(
        "name: ring\nwaypoints: [[100, 100], [200, 100.5]]\ntarget: [150, 150]\ntarget_radius: 12\n"
        "capture_radius: 4\nspawn: [120, 120]\ndefenders_see_attacker: false\n"
        "boids: {separation_radius: 25, waypoint_force: 0.05}\n"
    )
    scenario = load_scenario(str(path))
    assert scenario.name == "ring" and scenario.waypoints == ((100.0, 100.0), (200.0, 100.5))
    assert (scenario.target, scenario.target_radius, scenario.capture_radius) == ((150.0, 150.0), 12.0, 4.0)
    assert not scenario.defenders_see_attacker
    assert (scenario.boids.separation_radius, scenario.boids.waypoint_force, scenario.boids.alignment_radius) == (
        25.0,
        0.05,
        70.0,
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("waypoints: []\n", "field 'waypoints' = [] is invalid: expected a non-empty list of [x, y] pairs"),
        ("waypoints: [[1, 2, 3]]\n", "field 'waypoints'"),
        ("target: [1, 2]\n", "field 'waypoints' = None is invalid"),
        (
            "waypoints: [[1, 2]]\ncapture_radius: -1\n",
            "field 'capture_radius' = -1 is invalid: expected a finite number > 0",
        ),
        ("waypoints: [[1, 2]]\ntarget: [1, .nan]\n", "field 'target'"),
        ("waypoints: [[1, 2]]\nspeed: 3\n", "field 'speed' = 3 is invalid: expected a known field"),
        ("waypoints: [[1, 2]]\nboids: {separation_radius: fast}\n", "field 'boids.separation_radius' = 'fast'"),
        ("waypoints: [[1, 2]]\nboids: {radius: 3}\n", "field 'boids.radius' = 3 is invalid: expected a boids"),
        ("waypoints: [[1, 2]]\ndefenders_see_attacker: 2\n", "field 'defenders_see_attacker' = 2"),
        ("- just a list\n", "expected a mapping of scenario fields"),
        ("waypoints: [unclosed\n", "not valid YAML"),
    ],
)
def test_bad_scenario_files_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert message in str(info.value) and "\n" not in str(info.value)


def test_unknown_scenario_name():
    with pytest.raises(ScenarioError, match="expected one of " + ", ".join(BUILTIN_WAYPOINTS)):
        load_scenario("insane")


def test_random_scenarios_are_valid_seeded_and_unlike_the_builtins(tmp_path):
    shapes = set()
    for seed in range(40):
        data = random_scenario_data(seed)
        assert data == random_scenario_data(seed)  # one seed, one scenario
        path = tmp_path / f"r{seed}.yaml"
        assert cli.main(["scenario", "--random", "--seed", str(seed), "--out", str(path)]) == 0
        scenario = load_scenario(str(path))  # validated like any user file
        assert scenario == random_scenario(seed)
        boids = scenario.boids
        for name in ("separation_radius", "alignment_radius", "cohesion_radius", "waypoint_force"):
            low, high = RANGES[name]
            assert low <= getattr(boids, name) <= high
        assert RANGES["count"][0] <= len(set(scenario.waypoints)) <= RANGES["count"][1]
        assert scenario.waypoints not in BUILTIN_WAYPOINTS.values()
        shapes.add((boids.alignment_radius == boids.cohesion_radius, len(scenario.waypoints)))
        world = reset(scenario, 30, np.random.default_rng(seed))
        for _ in range(120):
            world = step(world, np.zeros(2), scenario, 10**9)
        assert np.all(np.isfinite(world.defender_pos))
    assert len(shapes) >= 5  # the draws vary: route lengths, unequal r_a and r_c
    assert random_scenario_data(0) != random_scenario_data(1)


def test_scenario_command_copies_a_builtin_and_rejects_bad_use(tmp_path, capsys):
    out = tmp_path / "medium.yaml"
    assert cli.main(["scenario", "medium", "--out", str(out)]) == 0
    assert load_scenario(str(out)).waypoints == load_scenario("medium").waypoints
    assert cli.main(["scenario"]) == 2
    assert cli.main(["scenario", "medium", "--random"]) == 2
    assert cli.main(["scenario", "nowhere.yaml"]) == 2
    assert cli.main(["scenario", "--random", "--out", str(tmp_path / "no" / "x.yaml")]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert len(errors) == 4 and all(line.startswith("swarm-infiltration scenario: error:") for line in errors)
