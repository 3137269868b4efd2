"""``ros2 run swarm_models model`` (``swarm-model``): learns the swarm on-line and publishes the model.

``model:=NAME`` picks a model of :mod:`swarm_models.registry`: ``has`` publishes /swarm_model/ellipses
(EllipseForecast) after every update on new samples of the ellipse series (paper 3.1), each bounded by
``budget_ms``; ``dss1`` / ``dss3`` publish /swarm_model/estimate (SwarmEstimate) after every learning
iteration (paper 3.2). Each cycle starts from the
newest state; all states are kept in a deep reader queue, so the learners never miss one while a cycle runs.
States that do not fit the episode (older ticks, another swarm size, ...: :mod:`swarm_sim.admission`) are
dropped and counted by cause. ``input:=detections`` learns from what a robot senses instead
(:mod:`swarm_models.sensed_input`, ARCHITECTURE.md section 11).
Cycle times, fit failures, cut-offs and order switches (HAS), the estimates, the drive target's error and the
waypoint inference's counts (DSS) go to /diagnostics. ``waypoints:=centroid`` makes DSS use only the paper's
W~ (see :mod:`swarm_models.dss`).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numba

from swarm_models.perception import Perception
from swarm_models.registry import model, models
from swarm_models.sensed_input import input_parameters, subscribe_sensed
from swarm_msgs_py.convert import WorldState
from swarm_msgs_py.diagnostics import OK, WARN, DiagnosticArray, RollingStats, diagnostic_array
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    QOS_RELIABLE_LATEST,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    QoSProfile,
    message_type,
    run_node,
)
from swarm_msgs_py.runtime.parameters import union_of
from swarm_sim.admission import EpisodeAdmission

STATE_QUEUE = QoSProfile(depth=256)
"""Deep enough to hold every state that arrives while a learning cycle runs."""


def parameters() -> tuple[ParameterSpec, ...]:
    """The node's parameters: which model, its seed and threads, then every registered model's settings
    (one spec per name; the chosen model reads its own)."""
    common = (
        ParameterSpec("model", "has", ParameterDescriptor("swarm model", choices=tuple(models()))),
        ParameterSpec("seed", 0, ParameterDescriptor("seed of the model's random draws", from_value=0)),
        ParameterSpec(
            "threads",
            1,
            ParameterDescriptor(
                "numba threads over DSS's batch of simulations (1 leaves the other cores to the simulator and planner)",
                from_value=1,
                to_value=numba.config.NUMBA_NUM_THREADS,
            ),
        ),
    )
    return union_of((*common, *input_parameters()), models().values(), "model")


class ModelNode(Node):
    def __init__(self) -> None:
        super().__init__("swarm_model")
        p = self.declare_parameters(parameters())
        numba.set_num_threads(p["threads"])
        self.kind = p["model"]
        entry = model(self.kind)
        self.model = entry.build(p, p["seed"])
        self.clock = time.perf_counter
        self.out = self.create_publisher(message_type(entry.message), entry.topic, QOS_RELIABLE_LATEST)
        self.model.warm_up()  # before subscribing: the world's tick 0 waits for this node's subscription
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.latest: Any = None
        self.episode = EpisodeAdmission()
        self.perception: Perception | None = None
        if p["input"] == "detections":
            self.perception = subscribe_sensed(self, p, self.on_snapshot)
        else:
            self.create_subscription(WorldState, "/swarm/state", self.on_state, STATE_QUEUE, sent_at=True)
        self.cycle = RollingStats(300)
        self.cycles = 0
        self.create_timer(0.002, self.run_cycle)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_state(self, msg: Any, sent_ns: int) -> None:
        world = self.episode.admit_state(msg, sent_ns / 1e9)
        if world is None:
            return
        self.on_snapshot(world)

    def on_snapshot(self, world: Any) -> None:
        """An admitted state, or a sensed snapshot (``input:=detections``)."""
        self.latest = world
        self.model.observe(world)

    def run_cycle(self) -> None:
        if self.latest is None:
            return
        t0 = time.perf_counter()
        message = self.model.update(self.clock)
        if message is not None:
            self.out.publish(message)
            self.cycle.add((time.perf_counter() - t0) * 1e3)
            self.cycles += 1

    def publish_diagnostics(self) -> None:
        values: dict[str, Any] = {
            "model": self.kind,
            "cycles": self.cycles,
            **(self.episode.counts() if self.perception is None else self.perception.counts()),
            "dropped.undecodable": self.undecodable(),
            **self.cycle.summary("cycle_ms"),
            **self.model.diagnostics(),
        }
        dropped = self.episode.dropped if self.perception is None else self.perception.dropped
        level = WARN if dropped or values.get("fit_failures", 0) else OK
        stamp = self.latest.stamp_ns if self.latest is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, f"swarm_model: {self.kind}", values, level))


def main(args: list[str] | None = None) -> int:
    return run_node(ModelNode, prog="model", description=__doc__.splitlines()[0], parameters=parameters(), args=args)


if __name__ == "__main__":
    sys.exit(main())
