"""The live status line of ``swarm-infiltration run``: one tqdm bar on stderr, over the episode's sim-time
limit, whose text says the phase, tick, sim time, distance to the target, nearest defender, decisions per
second and the model's iteration. tqdm draws it only on a terminal (``disable=None``); ``--json`` turns it
off.
"""

from __future__ import annotations

import shutil
import sys
from typing import Any

import numpy as np
from tqdm import tqdm

from swarm_msgs_py.convert import WorldState, unpack_world_state
from swarm_sim.admission import MAX_DEFENDERS
from swarm_sim.scenario import TICKS_PER_SECOND

PHASES = {0: "observing", 1: "running", 2: "reached", 3: "captured", 4: "timeout"}
"""EpisodeStatus phases by number, as a person reads them."""
REFRESH_S = 0.25


def status_text(world: Any, phase: str, planner: dict[str, str], model: dict[str, str]) -> str:
    """The line's text for a state (:class:`~swarm_msgs_py.convert.WorldArrays`) and the newest diagnostics."""
    parts = [phase or "starting", f"tick {world.tick}", f"{world.tick / TICKS_PER_SECOND:.1f} s"]
    parts.append(f"target {np.hypot(*(world.attacker_pos - world.target)):.0f} px")
    if len(world.defender_pos):
        nearest = np.min(np.hypot(*(world.defender_pos - world.attacker_pos).T))
        parts.append(f"nearest defender {nearest:.0f} px")
    if "decisions_per_s" in planner:
        parts.append(f"{_number(planner['decisions_per_s']):.0f} decisions/s")
    iteration = model.get("iteration", model.get("cycles"))
    if iteration is not None:
        parts.append(f"model it {iteration}")
    return ", ".join(parts)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:  # a peer can publish any diagnostics
        return float("nan")


class Progress:
    """The bar; :meth:`state` takes /swarm/state samples (raw CDR) and :meth:`refresh` redraws at most every
    :data:`REFRESH_S` seconds from the newest one."""

    def __init__(self, limit_ticks: int, enabled: bool) -> None:
        # a terminal that reports no size (a bare pty) would get an empty line: 120 x 24 then
        size = shutil.get_terminal_size((120, 24))
        self.bar = tqdm(
            total=limit_ticks,
            unit="tick",
            file=sys.stderr,
            disable=None if enabled else True,
            ncols=size.columns,
            nrows=size.lines,
            mininterval=REFRESH_S,
            bar_format="{bar:12}| {desc}",
        )
        self.enabled = not self.bar.disable
        self.newest: bytes | None = None
        self.last = -1.0

    def state(self, data: bytes, _source_ns: int) -> None:
        self.newest = data

    def refresh(self, now: float, phase: str, planner: dict[str, str], model: dict[str, str]) -> None:
        if not self.enabled or self.newest is None or now - self.last < REFRESH_S:
            return
        self.last = now
        try:
            world = unpack_world_state(WorldState.deserialize(self.newest, has_header=True), MAX_DEFENDERS)
        except Exception:  # a peer's sample the line cannot show (any decode or check error): keep the old text
            return
        self.bar.set_description_str(status_text(world, phase, planner, model), refresh=False)
        self.bar.update(max(0, min(world.tick, self.bar.total) - self.bar.n))

    def close(self) -> None:
        self.bar.close()
