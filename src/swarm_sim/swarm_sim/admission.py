"""What a node takes in, checked against the episode it belongs to (ARCHITECTURE.md section 9).

Any peer on the ROS domain can publish on the graph's topics. A node admits a message only if it fits the
episode it is in; every other message is dropped and counted by cause, never raised:

- ``lengths``, ``non_finite``, ``too_large``, ``stamp``, ``invalid``: the message itself is unusable
  (:class:`swarm_msgs_py.convert.MalformedMessageError`); a stamp must be the sim time of the message's tick
  and fit ``builtin_interfaces/Time``, so that nothing derived from it can fail to serialize;
- ``not_newer``: its tick is not after the last one admitted (states only move forward; a model output may
  repeat the last tick, as DSS does with every iteration on the same newest state, but not go back);
- ``tick_jump``: its tick is more than ``max_jump`` ticks ahead of the last one while that stream is live
  (a message was admitted less than ``silence_s`` ago). After a silence the jump is taken: a node that was
  stopped for a while goes on from the newest tick, while forged far-future ticks never get in as long as
  the simulator keeps publishing;
- ``swarm_size``: its number of defenders is not the episode's (fixed by the first state admitted);
- ``no_state``: a model output before any state, or one computed from a tick further ahead of the newest
  state than ``max_jump``.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from typing import Any

from swarm_msgs_py.convert import STAMP_LIMIT_NS, MalformedMessageError, WorldArrays, unpack_world_state
from swarm_sim.scenario import TICKS_PER_SECOND, tick_stamp_ns

MAX_DEFENDERS = 100_000
"""The most defenders an episode can have (the simulator's ``defenders`` parameter has the same bound)."""
MAX_TICK = -(-STAMP_LIMIT_NS * TICKS_PER_SECOND // 1_000_000_000) - 1
"""The last tick whose stamp ``builtin_interfaces/Time`` can hold (about 68 years of sim time)."""
MAX_FORECAST_TICKS = 100_000
"""The longest HAS forecast a planner takes (about 28 minutes of sim time)."""
MAX_WAYPOINTS = 10_000
"""The most waypoints a DSS estimate may hold."""
PARAMETER_LIMIT = 1e4
"""Boids parameters in an estimate lie in [0, PARAMETER_LIMIT] (radii in px, weights, speeds, forces)."""
MAX_TICK_JUMP = 600
"""Ticks (10 s of sim time) a message may be ahead of the previous one while the stream is live."""
SILENCE_S = 1.0
"""Seconds without an admitted message after which a stream takes a larger jump."""


def check_tick(tick: int) -> int:
    """``tick`` if it can be stamped, else :class:`MalformedMessageError` (cause ``stamp``)."""
    if not 0 <= tick <= MAX_TICK:
        raise MalformedMessageError(f"tick {tick} cannot be stamped: expected 0 <= tick <= {MAX_TICK}", "stamp")
    return tick


class TickStream:
    """Ticks that only move forward, in steps of at most ``max_jump`` while the stream is live; with
    ``repeats`` a tick may also come again (a model's later iteration on the same newest state)."""

    def __init__(self, max_jump: int, silence_s: float, repeats: bool = False) -> None:
        self.max_jump = max_jump
        self.silence_s = silence_s
        self.repeats = repeats
        self.tick: int | None = None
        self.at = -math.inf

    def cause(self, tick: int, now_s: float) -> str | None:
        """Why ``tick``, arriving at ``now_s`` (any monotonic clock, seconds), is not admitted (None: it is,
        and it becomes the last tick)."""
        if self.tick is not None:
            if tick < self.tick or (tick == self.tick and not self.repeats):
                return "not_newer"
            if tick - self.tick > self.max_jump and now_s - self.at < self.silence_s:
                return "tick_jump"
        self.tick, self.at = tick, now_s
        return None


class EpisodeAdmission:
    """One node's view of its episode: the states and model outputs it admitted, and what it dropped."""

    def __init__(
        self, max_defenders: int = MAX_DEFENDERS, max_jump: int = MAX_TICK_JUMP, silence_s: float = SILENCE_S
    ) -> None:
        self.max_defenders = max_defenders
        self.states = TickStream(max_jump, silence_s)
        self.outputs = TickStream(max_jump, silence_s, repeats=True)
        self.defenders: int | None = None
        self.dropped: Counter[str] = Counter()

    def _drop(self, stream: str, cause: str) -> None:
        self.dropped[f"{stream}.{cause}"] += 1

    def admit_state(self, msg: Any, now_s: float) -> WorldArrays | None:
        """The arrays of a WorldState arriving at ``now_s`` if it fits the episode, else None (counted as
        ``state.<cause>``)."""
        try:
            world = unpack_world_state(msg, self.max_defenders)
            check_tick(world.tick)
            if world.stamp_ns != tick_stamp_ns(world.tick):
                raise MalformedMessageError(f"stamp {world.stamp_ns} ns is not tick {world.tick}'s", "stamp")
        except MalformedMessageError as exc:
            return self._drop("state", exc.cause)
        if self.defenders is not None and len(world.defender_pos) != self.defenders:
            return self._drop("state", "swarm_size")
        cause = self.states.cause(world.tick, now_s)
        if cause is not None:
            return self._drop("state", cause)
        self.defenders = len(world.defender_pos)
        return world

    def sensed(self, tick: int, now_s: float) -> None:
        """A sensed snapshot at ``tick``, admitted by :class:`swarm_models.perception.Perception` (sensing mode has
        no states): the newest tick that model outputs are checked against."""
        self.states.tick, self.states.at = tick, now_s

    def admit_output(self, read: Callable[[Any], dict[str, Any]], msg: Any, now_s: float) -> dict[str, Any] | None:
        """A model output read by ``read`` (which returns its ``tick`` and raises
        :class:`MalformedMessageError`), arriving at ``now_s``, if it was computed from this episode's states
        and is newer than the last one; else None (counted as ``model.<cause>``)."""
        try:
            output = read(msg)
            check_tick(output["tick"])
        except MalformedMessageError as exc:
            return self._drop("model", exc.cause)
        newest = self.states.tick
        if newest is None or output["tick"] > newest + self.states.max_jump:
            return self._drop("model", "no_state")
        cause = self.outputs.cause(output["tick"], now_s)
        if cause is not None:
            return self._drop("model", cause)
        return output

    def counts(self) -> dict[str, int]:
        """Drops by cause, for /diagnostics (``dropped.state.not_newer`` ...), and their totals."""
        totals = {
            "states_dropped": sum(v for k, v in self.dropped.items() if k.startswith("state.")),
            "model_dropped": sum(v for k, v in self.dropped.items() if k.startswith("model.")),
        }
        return {**totals, **{f"dropped.{k}": v for k, v in sorted(self.dropped.items())}}
