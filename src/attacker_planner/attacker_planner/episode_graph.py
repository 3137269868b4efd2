"""Which nodes an episode of each planner runs, with which parameters: the one place that maps a planner
name (``dss1_cem``, ``has``, ``naive`` ...) to the simulator, model and planner nodes' parameters. Used by
``swarm-infiltration run`` (:mod:`swarm_infiltration.launcher`) and by ``ros2 launch attacker_planner
episode.launch.py``. Plain Python (no numpy, no DDS), so that a launch file can import it.
"""

from __future__ import annotations

from typing import Any

PAPER_MONTE_CARLO = ("has", "dss1", "dss3")
"""The paper's planners: a model, then constant-action Monte Carlo (``search:=paper``)."""
SEQUENCE = ("has_cem", "dss1_cem", "dss3_cem")
"""Our planners: the same models, then the sequence search (``search:=cem``, :mod:`attacker_planner.sequence`)."""
MONTE_CARLO = (*PAPER_MONTE_CARLO, *SEQUENCE)
"""Planners that learn a model (and observe first); the others are naive baselines."""
PLANNERS = ("naive", "naive_flee", *MONTE_CARLO)
DEFAULT_PLANNER = "dss1_cem"
"""What an episode uses unless told: the strongest planner of the committed campaign (docs/results)."""
OBSERVE_TICKS = 1000
"""l of paper 4.2.2: HAS and DSS observe the swarm this long before the attacker may move."""
START_TIMEOUT_S = 180.0


def model_of(planner: str) -> str:
    """The model node's ``model`` for a model-based planner: has, dss1 or dss3."""
    return planner.removesuffix("_cem")


def node_parameters(
    planner: str,
    scenario: str,
    defenders: int,
    seed: int,
    rate_hz: float,
    time_limit_s: float,
    start_bearing_deg: float | None = None,
    recorders: int = 0,
) -> dict[str, dict[str, Any]]:
    """The parameters of the simulator, the model (model-based planners only) and the planner node of one
    episode; ``recorders`` is how many recorders also subscribe to /swarm/state before tick 0."""
    if planner not in PLANNERS:
        raise ValueError(f"planner {planner!r} is invalid: expected one of {', '.join(PLANNERS)}")
    mc = planner in MONTE_CARLO
    sim: dict[str, Any] = {
        "scenario": scenario,
        "defenders": defenders,
        "seed": seed,
        "rate_hz": rate_hz,
        "time_limit_s": time_limit_s,
        "observe_ticks": OBSERVE_TICKS if mc else 0,
        "max_accel": 0.1 if mc else 0.5,
        "start_timeout_s": START_TIMEOUT_S,
        "expected_subscribers": 1 + mc + recorders,
    }
    if start_bearing_deg is not None:
        sim["start_bearing_deg"] = start_bearing_deg
    nodes = {"simulator": sim}
    if mc:
        nodes["model"] = {"model": model_of(planner), "seed": seed, "observe_ticks": OBSERVE_TICKS}
    decision: dict[str, Any] = {"planner": "dss" if planner.startswith("dss") else model_of(planner), "seed": seed}
    if mc:
        decision["search"] = "cem" if planner in SEQUENCE else "paper"
    nodes["planner"] = decision
    return nodes
