"""A hostile peer for fault injection: a node on the episode's ROS domain that publishes malformed and
out-of-episode messages of every type the graph's nodes take in (ARCHITECTURE.md section 9).

Each round sends one message of every kind in :data:`KINDS`, built around the newest real tick it has seen:
states with ticks beyond ``builtin_interfaces/Time``, older ticks, far jumps, another swarm size, NaN, arrays
of unequal length, a stamp of another tick and (every ``huge_every`` rounds) 200 001 defenders; HAS forecasts
and DSS estimates that are inconsistent, non-finite, out of range, oversized or from the future; commands
that are non-finite or stamped in the future or long ago; statuses with an unknown phase; diagnostics whose
values are not numbers; and, on each of those topics, a message whose frame_id is not UTF-8. None of them is a
valid message of the episode, so every node must drop and count each one and go on; a forged *valid*
message (a plausible next state, a final status) is what only DDS Security can keep out (README,
"Faults, hostile input and security").
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from swarm_msgs_py.convert import (
    AccelStamped,
    EllipseSeries,
    EpisodeStatus,
    SwarmEstimate,
    WorldArrays,
    WorldState,
    header,
    pack_ellipse_forecast,
    pack_world_state,
)
from swarm_msgs_py.diagnostics import diagnostic_array
from swarm_msgs_py.runtime import Node, message_type
from swarm_msgs_py.topics import BY_NAME
from swarm_sim.admission import MAX_TICK_JUMP, EpisodeAdmission
from swarm_sim.scenario import tick_stamp_ns

FAR = 10**12
"""A tick whose stamp no ``builtin_interfaces/Time`` can hold."""


def _state(tick: int, n: int, stamp_tick: int | None = None, value: float = 300.0) -> Any:
    pos = np.full((n, 2), value)
    stamp = tick_stamp_ns(min(tick if stamp_tick is None else stamp_tick, 10**9))
    msg = pack_world_state(WorldArrays(0, stamp, pos, pos, pos[0], pos[0], pos[0], 10.0, 6.0))
    msg.tick = tick
    return msg


def _forecast(tick: int, rows: int = 10, value: float = 1.0, axes: float = 5.0) -> Any:
    forecast = np.tile([300.0, 300.0, axes, axes, 0.0], (rows, 1))
    forecast[:, 0] = value
    msg = pack_ellipse_forecast(
        EllipseSeries(0, tick_stamp_ns(min(tick, 10**9)), forecast[0] if rows else np.ones(5), forecast)
    )
    msg.source_tick = tick
    return msg


def _estimate(tick: int, names: list[str], values: list[float], waypoints: int = 3) -> Any:
    return SwarmEstimate(
        header=header(tick_stamp_ns(min(tick, 10**9))),
        source_tick=tick,
        parameter_names=names,
        parameter_values=values,
        waypoint_x=[300.0] * waypoints,
        waypoint_y=[300.0] * waypoints,
        current_waypoint=0,
        iteration=1,
        fit_error=0.0,
    )


def _command(stamp_tick: int, ax: float) -> Any:
    msg = AccelStamped(header=header(tick_stamp_ns(stamp_tick)))
    msg.accel.linear.x, msg.accel.linear.y = ax, 0.0
    return msg


def _unequal_state(t: int, n: int) -> Any:
    msg = _state(t + 1, n)
    msg.defender_vy = msg.defender_vy[:-1] if n else [1.0]
    return msg


def _status(t: int) -> Any:
    return EpisodeStatus(header=header(tick_stamp_ns(t)), phase=200, tick=t, elapsed_s=0.0, outcome="")


KINDS: dict[str, tuple[str, Callable[[int, int], Any]]] = {
    "state_far_tick": ("/swarm/state", lambda t, n: _state(FAR, n)),
    "state_older_tick": ("/swarm/state", lambda t, n: _state(max(t - 5, 0), n)),
    "state_jump": ("/swarm/state", lambda t, n: _state(t + 50 * MAX_TICK_JUMP, n)),
    "state_swarm_size": ("/swarm/state", lambda t, n: _state(t + 1, n + 7)),
    "state_nan": ("/swarm/state", lambda t, n: _state(t + 1, n, value=float("nan"))),
    "state_unequal_arrays": ("/swarm/state", _unequal_state),
    "state_stamp_of_another_tick": ("/swarm/state", lambda t, n: _state(t + 1, n, stamp_tick=t + 3)),
    "forecast_far_tick": ("/swarm_model/ellipses", lambda t, n: _forecast(FAR)),
    "forecast_future": ("/swarm_model/ellipses", lambda t, n: _forecast(t + 50 * MAX_TICK_JUMP)),
    "forecast_inf": ("/swarm_model/ellipses", lambda t, n: _forecast(t, value=float("inf"))),
    "forecast_negative_axes": ("/swarm_model/ellipses", lambda t, n: _forecast(t, axes=-3.0)),
    "forecast_empty": ("/swarm_model/ellipses", lambda t, n: _forecast(t, rows=0)),
    "estimate_far_tick": ("/swarm_model/estimate", lambda t, n: _estimate(FAR, ["separation_radius"], [30.0])),
    "estimate_future": (
        "/swarm_model/estimate",
        lambda t, n: _estimate(t + 50 * MAX_TICK_JUMP, ["separation_radius"], [30.0]),
    ),
    "estimate_unknown_parameter": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["warp_factor"], [9.0])),
    "estimate_nan": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["separation_radius"], [float("nan")])),
    "estimate_out_of_range": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["max_speed"], [-1e300])),
    "estimate_lengths": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["max_speed", "drive_speed"], [1.0])),
    "estimate_no_waypoints": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["max_speed"], [3.0], 0)),
    "command_nan": ("/attacker/cmd_accel", lambda t, n: _command(t, float("nan"))),
    "command_future": ("/attacker/cmd_accel", lambda t, n: _command(t + 100_000, 0.1)),
    "command_old": ("/attacker/cmd_accel", lambda t, n: _command(0, 0.1)),
    "status_unknown_phase": ("/episode/status", lambda t, n: _status(t)),
    "diagnostics_not_numbers": (
        "/diagnostics",
        lambda t, n: diagnostic_array(0, "planner", {"naive_fallbacks": "many", "cycle_ms_p50": ""}, 0),
    ),
}
HUGE: dict[str, tuple[str, Callable[[int, int], Any]]] = {
    "state_huge": ("/swarm/state", lambda t, n: _state(t + 1, 200_001)),
    "forecast_huge": ("/swarm_model/ellipses", lambda t, n: _forecast(t, rows=100_001)),
    "estimate_huge": ("/swarm_model/estimate", lambda t, n: _estimate(t, ["max_speed"], [3.0], 20_000)),
}


class HostilePeer:
    """Publishes :data:`KINDS` around the newest real tick; ``sent`` counts the messages by kind.

    It tracks the simulator's states as a node of the episode would (:class:`~swarm_sim.admission.EpisodeAdmission`),
    so its own messages, which it hears too, never move its idea of the newest tick; it starts only once it
    has seen a real state, so the first state it admits is the simulator's. A peer that cannot hear the episode
    (a stranger to a secure graph) is given its swarm size, ``defenders``, and starts at once around tick 0."""

    def __init__(self, node: Node, huge_every: int = 200, defenders: int | None = None) -> None:
        self.huge_every = huge_every
        self.episode = EpisodeAdmission()
        self.assumed_defenders = defenders
        self.rounds = 0
        self.sent: Counter[str] = Counter()
        topics = {topic for topic, _ in (*KINDS.values(), *HUGE.values())}
        self.pubs = {t: node.create_publisher(message_type(BY_NAME[t].type), t, BY_NAME[t].qos) for t in topics}
        # the huge messages on writers of their own: with the topics' depth 1, the next round's small message
        # on a shared writer replaced a huge one before its fragments were through on a slow machine
        self.huge_pubs = {
            t: node.create_publisher(message_type(BY_NAME[t].type), t, BY_NAME[t].qos) for t, _ in HUGE.values()
        }
        node.create_subscription(WorldState, "/swarm/state", self._on_state, BY_NAME["/swarm/state"].qos, sent_at=True)

    def _on_state(self, msg: Any, sent_ns: int) -> None:
        self.episode.admit_state(msg, sent_ns / 1e9)

    def _bad_utf8(self, topic: str, msg: Any) -> None:
        """``msg`` with its frame_id bytes made invalid UTF-8: it passes Cyclone DDS's checks (which refuse
        plain random bytes at the writer) and fails to decode at the reader (``<topic>_bad_utf8``)."""
        self.pubs[topic].publish_raw(msg.serialize().replace(b"world", b"w\xffrld", 1))
        self.sent[f"{topic}_bad_utf8"] += 1

    def _round(self) -> Iterator[tuple[str, str, Any]]:
        kinds = dict(KINDS)
        if self.rounds % self.huge_every == self.huge_every - 1:
            kinds.update(HUGE)
        tick, defenders = self.episode.states.tick or 0, self.episode.defenders or self.assumed_defenders
        for kind, (topic, build) in kinds.items():
            yield kind, topic, build(tick, defenders)

    def publish_round(self) -> bool:
        """One message of every kind (and of the huge kinds every ``huge_every`` rounds); False (nothing
        sent) until the first real state has arrived, unless the swarm size was given."""
        if self.episode.defenders is None and self.assumed_defenders is None:
            return False
        corrupted: set[str] = set()
        for kind, topic, msg in self._round():
            (self.huge_pubs if kind in HUGE else self.pubs)[topic].publish(msg)
            self.sent[kind] += 1
            if topic not in corrupted:
                corrupted.add(topic)
                self._bad_utf8(topic, msg)
        self.rounds += 1
        return True
