"""How close a plan comes to the predicted swarm, tick by tick (the clearance term of the sequence planner's
cost; beyond the paper, whose rollouts only know "collided" or not, section 3.3).

DSS: the distance from each rollout position to the nearest simulated defender of that tick, capped at
that tick's ``cap`` (nothing farther matters; the caller sets it per tick, as far out as its hazard can
still tell distances apart). The defenders of every forecast tick are binned once per cycle into a grid of
cells no smaller than the tick's cap (:class:`SwarmGrids`), so a query looks at 3x3 cells, however many
rollouts and search rounds ask.

HAS: the ellipse gives the swarm's spread, not its members (paper 3.1), so the clearance is replaced by the
expected number of defenders met: the ellipse is a Gaussian's contour (semi-axes sqrt(c'·λ)/2), and a tick
at a point of density f sweeps an area 2·r·v past the defenders.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from swarm_sim.kernels import sort_into_cells


class SwarmGrids(NamedTuple):
    """Per-tick grids of forecast defenders: tick t's cell k holds ``order[t, starts[offsets[t] + k] ...]``;
    ``cap[t]``: the farthest clearance tick t reports."""

    defenders: np.ndarray
    cap: np.ndarray
    order: np.ndarray
    starts: np.ndarray
    offsets: np.ndarray
    origin: np.ndarray
    shape: np.ndarray
    cell: np.ndarray


@nb.njit(cache=True)
def _build(defenders, cap):
    ticks, n = defenders.shape[0], defenders.shape[1]
    order = np.empty((ticks, n), np.int64)
    offsets = np.zeros(ticks + 1, np.int64)
    origin = np.zeros((ticks, 2))
    shape = np.ones((ticks, 2), np.int64)
    cell = cap.copy()
    budget = 4 * n + 1024
    for t in range(ticks):
        if n:
            x0, x1 = defenders[t, :, 0].min(), defenders[t, :, 0].max()
            y0, y1 = defenders[t, :, 1].min(), defenders[t, :, 1].max()
            size = cap[t]
            while ((x1 - x0) / size + 1.0) * ((y1 - y0) / size + 1.0) > budget:
                size *= 2.0  # a spread-out swarm: fewer, larger cells (a query still sees everything in reach)
            origin[t, 0], origin[t, 1], cell[t] = x0, y0, size
            shape[t, 0], shape[t, 1] = int((x1 - x0) / size) + 1, int((y1 - y0) / size) + 1
        offsets[t + 1] = offsets[t] + shape[t, 0] * shape[t, 1] + 1
    starts = np.zeros(offsets[ticks], np.int64)
    keys = np.empty(n, np.int64)
    for t in range(ticks):
        if n:
            cols, rows = shape[t, 0], shape[t, 1]
            view = starts[offsets[t] : offsets[t + 1]]
            sort_into_cells(
                defenders[t, :, 0],
                defenders[t, :, 1],
                origin[t, 0],
                origin[t, 1],
                1.0 / cell[t],
                cols,
                rows,
                keys,
                order[t],
                view,
            )
    return order, starts, offsets, origin, shape, cell


def swarm_grids(defenders: np.ndarray, cap: float | np.ndarray) -> SwarmGrids:
    """Grids of the forecast ``defenders`` (H, N, 2) whose clearance is capped at ``cap`` px (one for every
    tick, or (H,) per tick), with cells of at least the cap."""
    defenders = np.ascontiguousarray(defenders, dtype=np.float64)
    caps = np.array(np.broadcast_to(np.asarray(cap, dtype=np.float64), defenders.shape[:1]))
    return SwarmGrids(defenders, caps, *_build(defenders, caps))


@nb.njit(cache=True, inline="always")
def _nearest_in_cell(px, py, defenders, order, starts, t, k, best):
    """The smaller of ``best`` and the squared distance from (px, py) to the nearest defender of cell k."""
    for idx in range(starts[k], starts[k + 1]):
        j = order[t, idx]
        dx, dy = px - defenders[t, j, 0], py - defenders[t, j, 1]
        best = min(best, dx * dx + dy * dy)
    return best


@nb.njit(cache=True, error_model="numpy")
def _clearance(paths, defenders, order, starts, offsets, origin, shape, cell, cap):
    """The point's own cell first, then only the neighbouring cells that can hold a nearer defender than the
    nearest so far (the rectangle of the cell is nearer than it): the same minimum as scanning all nine."""
    ticks, count = paths.shape[0], paths.shape[1]
    out = np.empty((ticks, count))
    for t in range(ticks):
        out[t] = cap[t]
    if defenders.shape[1] == 0:
        return out
    for t in range(ticks):
        cols, rows, size = shape[t, 0], shape[t, 1], cell[t]
        x0, y0 = origin[t, 0], origin[t, 1]
        base = offsets[t]
        for r in range(count):
            px, py = paths[t, r, 0], paths[t, r, 1]
            ci, ri = math.floor((px - x0) / size), math.floor((py - y0) / size)
            if ci < -1 or ri < -1 or ci > cols or ri > rows:
                continue
            best = cap[t] * cap[t]
            if 0 <= ci < cols and 0 <= ri < rows:
                best = _nearest_in_cell(px, py, defenders, order, starts, t, base + ri * cols + ci, best)
            for rr in range(max(ri - 1, 0), min(ri + 2, rows)):
                gy = max(y0 + rr * size - py, py - (y0 + (rr + 1) * size), 0.0)
                for cc in range(max(ci - 1, 0), min(ci + 2, cols)):
                    if rr == ri and cc == ci:
                        continue
                    gx = max(x0 + cc * size - px, px - (x0 + (cc + 1) * size), 0.0)
                    if gx * gx + gy * gy < best:
                        best = _nearest_in_cell(px, py, defenders, order, starts, t, base + rr * cols + cc, best)
            out[t, r] = math.sqrt(best)
    return out


def clearance(paths: np.ndarray, grids: SwarmGrids) -> np.ndarray:
    """(H', V) distance from each rollout position to the nearest forecast defender of that tick, at most
    that tick's cap (the grids'); paths (H', V, 2) with H' <= the grids' ticks."""
    ticks = paths.shape[0]
    return _clearance(
        paths,
        grids.defenders[:ticks],
        grids.order[:ticks],
        grids.starts,
        grids.offsets,
        grids.origin[:ticks],
        grids.shape[:ticks],
        grids.cell[:ticks],
        grids.cap[:ticks],
    )


def ellipse_encounters(
    paths: np.ndarray,
    ellipses: np.ndarray,
    defenders: int,
    c_prime: float,
    capture_radius: float,
    inflation: np.ndarray,
) -> np.ndarray:
    """(H, V) expected defenders met at each tick of each rollout under HAS's ellipse (H, 5: xc, yc, a, b, θ),
    each semi-axis widened by ``inflation`` (H,) px, the forecast's measured error at that lookahead.

    The ellipse is a contour of the swarm's Gaussian: λ_i = 4·a_i²/c', so density(p) =
    exp(-c'·ρ²/8) · c' / (8π·a·b) with ρ the ellipse's normalised radius of p; a tick at p sweeps past the
    defenders an area of 2·r·v (v: a relative speed of 2 px per tick).
    """
    e = ellipses[:, None, :]
    a = e[..., 2] + inflation[:, None]
    b = e[..., 3] + inflation[:, None]
    dx, dy = paths[..., 0] - e[..., 0], paths[..., 1] - e[..., 1]
    c, s = np.cos(e[..., 4]), np.sin(e[..., 4])
    rho2 = ((dx * c + dy * s) / a) ** 2 + ((-dx * s + dy * c) / b) ** 2
    density = np.exp(-c_prime * rho2 / 8.0) * c_prime / (8.0 * math.pi * a * b)
    return defenders * density * (2.0 * capture_radius * 2.0)
