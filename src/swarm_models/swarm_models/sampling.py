"""Sampling a stream of states on a grid of ticks, whatever rate the states come at.

HAS samples its ellipse series every 10 ticks (paper 3.1) and DSS its centroid path every j = 10 ticks (3.2.2).
The simulator's states come every tick, so the states on the grid are taken; a sensor's come at its own rate
(ARCHITECTURE.md section 11), so the first state at or after each grid point is.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class GridSampler:
    """Takes the first state at or after each multiple of ``every`` ticks, from the first state seen on."""

    every: int
    due_: int | None = None
    start_: int | None = None

    def take(self, tick: int) -> bool:
        """Whether the state at ``tick`` is sampled (ticks must not go back)."""
        if self.due_ is None:
            self.start_ = (tick // self.every) * self.every
            self.due_ = -(-tick // self.every) * self.every
        if tick < self.due_:
            return False
        self.due_ = (tick // self.every + 1) * self.every
        return True
