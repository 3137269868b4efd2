"""The live view's scene (issue 18) from decoded messages, and the committed Foxglove layout."""

from __future__ import annotations

import json

import numpy as np
from foxglove.messages import SceneUpdate

from swarm_infiltration.view.foxglove_layout import layout_json
from swarm_infiltration.view.scene import SceneInputs, ellipse_outline, scene_update
from swarm_msgs_py.convert import WorldArrays
from swarm_sim.params import BoidsParams

from conftest import REPO, protobuf_class

SCENE = protobuf_class(SceneUpdate.get_schema().data, "foxglove.SceneUpdate")


def decoded(update: SceneUpdate):
    """The update as the Foxglove app reads it (protobuf)."""
    return SCENE.FromString(update.encode())


def world(defenders: int = 5) -> WorldArrays:
    rng = np.random.default_rng(0)
    pos = rng.uniform(400, 700, (defenders, 2))
    return WorldArrays(
        1200,
        20 * 10**9,
        pos,
        np.zeros_like(pos),
        np.array([900.0, 500.0]),
        np.zeros(2),
        np.array([550.0, 500.0]),
        10,
        6,
    )


def test_the_scene_draws_every_input_it_has():
    forecast = np.tile([500.0, 500.0, 80.0, 40.0, 0.3], (800, 1))
    inputs = SceneInputs(
        world=world(),
        phase="running",
        true_waypoints=np.array([[300.0, 300.0], [700.0, 300.0]]),
        plan=np.array([[900.0, 500.0], [880.0, 500.0], [860.0, 510.0]]),
        ellipses={"observed": np.array([510.0, 505.0, 70.0, 30.0, 0.1]), "forecast": forecast},
        estimate={
            "waypoints": np.array([[300.0, 300.0], [700.0, 300.0]]),
            "current": 1,
            "params": BoidsParams().with_values(separation_radius=41.5),
            "learned": ["separation_radius"],
            "iteration": 12,
        },
        waypoints_kind="inferred",
    )
    entities = {e.id: e for e in decoded(scene_update(inputs)).entities}
    assert set(entities) == {
        "defenders", "attacker", "target", "status", "waypoints_true", "plan", "has_ellipses", "dss_estimate"
    }  # fmt: skip
    assert len(entities["defenders"].spheres) == 5
    assert len(entities["has_ellipses"].lines) == 4  # observed, then 1, 5 and 13 s ahead
    assert entities["dss_estimate"].texts[0].text == "DSS it 12 (inferred waypoints): separation 41.5"
    assert [c.size.x for c in entities["dss_estimate"].cubes] == [6.0, 12.0]  # the current waypoint larger
    assert entities["status"].texts[0].text == "running tick 1200"
    assert all(e.frame_id == "world" for e in entities.values())


def test_a_scene_leaves_out_what_has_not_arrived():
    assert list(decoded(scene_update(SceneInputs())).entities) == []
    short = {"observed": np.array([0.0, 0.0, 1.0, 1.0, 0.0]), "forecast": np.zeros((100, 5))}
    entities = {e.id: e for e in decoded(scene_update(SceneInputs(world=world(0), ellipses=short))).entities}
    assert len(entities["has_ellipses"].lines) == 2 and len(entities["defenders"].spheres) == 0


def test_ellipse_outline_lies_on_the_ellipse():
    xc, yc, a, b, theta = 10.0, -4.0, 30.0, 12.0, 0.7
    p = ellipse_outline(xc, yc, a, b, theta) - [xc, yc]
    u = p[:, 0] * np.cos(theta) + p[:, 1] * np.sin(theta)
    v = -p[:, 0] * np.sin(theta) + p[:, 1] * np.cos(theta)
    np.testing.assert_allclose((u / a) ** 2 + (v / b) ** 2, 1.0)


def test_the_committed_foxglove_layout_is_the_generated_one():
    committed = REPO / "docs/foxglove/swarm_infiltration_layout.json"
    assert committed.read_text() == layout_json()
    panels = json.dumps(json.loads(committed.read_text()))
    assert all(p in panels for p in ('"ThreeDee"', '"RawMessages"', '"DiagnosticsSummary"', '"Plot"', '"/scene"'))
