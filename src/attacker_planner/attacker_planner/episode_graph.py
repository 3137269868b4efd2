"""Which nodes an episode of each planner runs, with which parameters: the one place that maps a registered
planner (:mod:`attacker_planner.registry`) to the simulator, model and planner nodes' parameters. Used by
``swarm-infiltration run`` (:mod:`swarm_infiltration.launch.launcher`), the offline episode loop and ``ros2 launch
attacker_planner episode.launch.py``. Plain Python (no numpy, no DDS), so that a launch file can import it.
"""

from __future__ import annotations

from typing import Any

from attacker_planner.registry import planner as planner_spec

OBSERVE_TICKS = 1000
"""l of paper 4.2.2: HAS and DSS observe the swarm this long before the attacker may move."""
MODEL_ACCEL = 0.1
"""The attacker's largest acceleration with a planner on a model (the Monte Carlo planners, paper 4.2.2)."""
NAIVE_ACCEL = 0.5
"""The attacker's largest acceleration with a planner that acts on the state alone (naive, paper 4.2.2)."""
START_TIMEOUT_S = 180.0


def episode_settings(planner: str, sensed: bool = False) -> dict[str, Any]:
    """What the episode's world takes from its planner: the observation phase and the attacker's largest
    acceleration. With ``sensed`` (sensing mode, ARCHITECTURE.md section 11) there is no still observation
    phase: the planner approaches and holds by itself (:mod:`attacker_planner.approach`)."""
    learns = planner_spec(planner).learns
    return {
        "observe_ticks": OBSERVE_TICKS if learns and not sensed else 0,
        "max_accel": MODEL_ACCEL if learns else NAIVE_ACCEL,
    }


def node_parameters(
    planner: str,
    scenario: str,
    defenders: int,
    seed: int,
    rate_hz: float,
    time_limit_s: float,
    start_bearing_deg: float | None = None,
    recorders: int = 0,
    sensing: dict[str, Any] | None = None,
    perception: dict[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """The parameters of the simulator, the model (planners on a model only) and the planner node of one
    episode; ``recorders`` is how many recorders also subscribe to /swarm/state before tick 0.

    Sensing mode (ARCHITECTURE.md section 11): ``sensing`` holds the simulator's sensing parameters (``sensing``,
    ``sensing.*``, ``metres_per_px``) and ``perception`` the model's and planner's input parameters that match
    them (:func:`swarm_models.perception.perception_params`); both nodes then take ``input:=detections`` and
    tick 0 waits for their subscriptions to the detections instead of /swarm/state."""
    spec = planner_spec(planner)
    sensed = sensing is not None
    takers = 1 + spec.learns
    sim: dict[str, Any] = {
        "scenario": scenario,
        "defenders": defenders,
        "seed": seed,
        "rate_hz": rate_hz,
        "time_limit_s": time_limit_s,
        **episode_settings(planner, sensed),
        "start_timeout_s": START_TIMEOUT_S,
        "expected_subscribers": recorders + (0 if sensed else takers),
    }
    if start_bearing_deg is not None:
        sim["start_bearing_deg"] = start_bearing_deg
    inputs: dict[str, Any] = {}
    if sensed:
        sim.update(sensing, expected_sensing_subscribers=takers)
        inputs = {"input": "detections", **(perception or {})}
    nodes = {"simulator": sim}
    if spec.learns:
        nodes["model"] = {"model": spec.model, "seed": seed, **inputs}
        if spec.model_spec.truth:  # the oracle: the truth comes from the episode's scenario
            nodes["model"]["scenario"] = scenario
    nodes["planner"] = {"planner": planner, "seed": seed, **inputs}
    return nodes
