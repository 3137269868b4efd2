"""The hot loop of the project: one world tick of boids defenders and the attacker, compiled with numba.

Implements ARCHITECTURE.md section 5 (paper section 4, reference-facts sections 2 and 5):

1. flocking half-step, simultaneous for every defender, on neighbours with 0 < d < r:
   separation = mean of unit(x_i - x_j)/d_ij within r_s, alignment = mean neighbour velocity within r_a,
   cohesion = seek(mean neighbour position) within r_c, each a Reynolds steering force
   limit(setMag(desired, max_speed) - v, max_steer); a = λ_s·sep + λ_a·ali + λ_c·coh;
   v = limit(v + a, max_speed); x += v. The attacker has no flocking force: x += v.
2. drive half-step: v = limit(v, drive_speed) + f; x += v, with f = m_w·unit(w_k - x) for defenders and the
   commanded acceleration for the attacker.
3. the shared waypoint index advances (cyclically) when any defender is within ``waypoint_radius`` of it.

Neighbours are found with a uniform grid (a counting sort of the agents by cell), so a tick costs O(N·k) for
k candidates nearby instead of O(N²). ``tick_batch`` and ``simulate_defenders`` work on a batch of B
independent worlds (``simulate_defenders`` on numba's threads), which is how DSS runs its n candidate
simulations in one call (paper section 3.2.1).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from swarm_sim.params import PARAMETER_INDEX

_RS, _RA, _RC, _WS, _WA, _WC, _MW, _VMAX, _FMAX, _VDRIVE = (
    PARAMETER_INDEX[name]
    for name in (
        "separation_radius",
        "alignment_radius",
        "cohesion_radius",
        "separation_weight",
        "alignment_weight",
        "cohesion_weight",
        "waypoint_force",
        "max_speed",
        "max_steer",
        "drive_speed",
    )
)
_CELLS_PER_RADIUS = 2.0
"""Grid cells per largest rule radius: smaller cells mean fewer candidates that are out of reach."""
_LANES = 4
"""float64 lanes of the vectorized neighbour loop (AVX2 and numba's default 256-bit AVX-512)."""
_REASSOCIATE = {"reassoc", "nsz", "contract", "arcp"}
"""Fast-math flags of the neighbour sums: reassociation lets LLVM vectorize them (results stay deterministic).
The kernels also use numpy's error model: a Python zero-division check in the inner loop would stop that."""


@nb.njit(cache=True, inline="always")
def limit(x: float, y: float, m: float) -> tuple[float, float]:
    n2 = x * x + y * y
    if n2 > m * m:
        s = m / math.sqrt(n2)
        return x * s, y * s
    return x, y


@nb.njit(cache=True, inline="always")
def _steer(dx: float, dy: float, vx: float, vy: float, vmax: float, fmax: float) -> tuple[float, float]:
    """Reynolds steering: limit(setMag(desired, vmax) - v, fmax); setMag of a zero vector leaves it zero."""
    n = math.sqrt(dx * dx + dy * dy)
    if n > 0.0:
        dx, dy = dx * vmax / n, dy * vmax / n
    return limit(dx - vx, dy - vy, fmax)


@nb.njit(cache=True)
def sort_into_cells(px, py, x0, y0, inv_cell, cols, rows, keys, order, starts):
    """Counting sort of points by grid cell into the given buffers: afterwards the points of cell
    ``k = row * cols + col`` are ``order[starts[k]:starts[k + 1]]``, in index order."""
    n = px.shape[0]
    cells = cols * rows
    starts[: cells + 1] = 0
    for i in range(n):
        k = int((py[i] - y0) * inv_cell) * cols + int((px[i] - x0) * inv_cell)
        keys[i] = k
        starts[k + 1] += 1
    for k in range(cells):
        starts[k + 1] += starts[k]
    for i in range(n):
        order[starts[keys[i]]] = i
        starts[keys[i]] += 1
    for k in range(cells, 0, -1):
        starts[k] = starts[k - 1]
    starts[0] = 0


@nb.njit(cache=True)
def grid_sort(px: np.ndarray, py: np.ndarray, cell: float):
    """Counting sort of points by grid cell: (order, starts, origin x, origin y, columns, rows)."""
    n = px.shape[0]
    x0, y0 = px.min(), py.min()
    inv_cell = 1.0 / cell
    cols = int((px.max() - x0) * inv_cell) + 1
    rows = int((py.max() - y0) * inv_cell) + 1
    keys = np.empty(n, np.int64)
    order = np.empty(n, np.int64)
    starts = np.empty(cols * rows + 1, np.int64)
    sort_into_cells(px, py, x0, y0, inv_cell, cols, rows, keys, order, starts)
    return order, starts, x0, y0, cols, rows


@nb.njit(cache=True)
def _cell_budget(m: int) -> int:
    """Most grid cells of one flocking step over m agents (a sparse world gets fewer, larger cells)."""
    return max(4 * m, 256)


@nb.njit(cache=True, fastmath=_REASSOCIATE, error_model="numpy")
def _flocking_accel(px, py, vx, vy, n_def, params, ax, ay, keys, order, starts, sx, sy, ex, ey, sums):
    """Flocking acceleration of the first ``n_def`` agents; agents beyond n_def are neighbours only.

    Agents are sorted by grid cell (cells of r/2), so the candidates of one agent lie in a few contiguous
    runs of the sorted arrays, one per grid row; the inner loop is branch-free, which lets LLVM vectorize it.
    Each run is read to a whole number of vector lanes (``_LANES``), the agents past its end masked out, so
    no scalar remainder loop runs. ``keys``, ``order`` are work buffers of at least m entries, ``sx`` ...
    ``ey`` of m + _LANES - 1, ``starts`` of ``_cell_budget(m) + 1``.
    """
    rs, ra, rc = params[_RS], params[_RA], params[_RC]
    rmax = max(rs, ra, rc)
    m = px.shape[0]
    if rmax <= 0.0 or m < 2:
        ax[:n_def] = 0.0
        ay[:n_def] = 0.0
        return
    x0 = x1 = px[0]
    y0 = y1 = py[0]
    for i in range(1, m):
        x0, x1 = min(x0, px[i]), max(x1, px[i])
        y0, y1 = min(y0, py[i]), max(y1, py[i])
    inv_cell = _CELLS_PER_RADIUS / rmax
    extent = max(x1 - x0, y1 - y0)
    while (extent * inv_cell + 1.0) ** 2 > _cell_budget(m):
        inv_cell *= 0.5
    reach = math.ceil(rmax * inv_cell)
    cols = int((x1 - x0) * inv_cell) + 1
    rows = int((y1 - y0) * inv_cell) + 1
    sort_into_cells(px, py, x0, y0, inv_cell, cols, rows, keys, order, starts)
    for s in range(m):
        i = order[s]
        sx[s], sy[s], ex[s], ey[s] = px[i], py[i], vx[i], vy[i]
    pad = m + _LANES - 1  # finite values past the last run's end, read and masked out
    sx[m:pad] = 0.0
    sy[m:pad] = 0.0
    ex[m:pad] = 0.0
    ey[m:pad] = 0.0
    rs2, ra2, rc2 = rs * rs, ra * ra, rc * rc
    for s in range(m):
        i = order[s]
        if i >= n_def:
            continue
        xi, yi = sx[s], sy[s]
        ci = int((xi - x0) * inv_cell)
        ri = int((yi - y0) * inv_cell)
        c_lo, c_hi = max(ci - reach, 0), min(ci + reach, cols - 1)
        sep_x = sep_y = ali_x = ali_y = coh_x = coh_y = 0.0
        n_sep = n_ali = n_coh = 0.0
        for r in range(max(ri - reach, 0), min(ri + reach + 1, rows)):
            # Unsigned bounds: numba then knows j >= 0 and drops negative-index wraparound, which would
            # otherwise turn the contiguous loads into gathers (1.4x at 240 defenders, 1.9x at 1000).
            lo = starts[r * cols + c_lo]
            end = starts[r * cols + c_hi + 1]
            for j in range(np.uint64(lo), np.uint64(lo + -(-(end - lo) // _LANES) * _LANES)):
                dx = xi - sx[j]
                dy = yi - sy[j]
                d2 = dx * dx + dy * dy
                # 0 < d: never oneself, nor an agent on the same spot, nor one past the run's end
                d2 = d2 if (d2 > 0.0) & (j < end) else math.inf
                in_sep = 1.0 if d2 < rs2 else 0.0
                in_ali = 1.0 if d2 < ra2 else 0.0
                in_coh = 1.0 if d2 < rc2 else 0.0
                w = in_sep / d2  # unit(x_i - x_j) / d = (x_i - x_j) / d^2
                sep_x += dx * w
                sep_y += dy * w
                n_sep += in_sep
                ali_x += in_ali * ex[j]
                ali_y += in_ali * ey[j]
                n_ali += in_ali
                coh_x += in_coh * sx[j]
                coh_y += in_coh * sy[j]
                n_coh += in_coh
        sums[0, i], sums[1, i], sums[2, i] = sep_x, sep_y, n_sep
        sums[3, i], sums[4, i], sums[5, i] = ali_x, ali_y, n_ali
        sums[6, i], sums[7, i], sums[8, i] = coh_x, coh_y, n_coh
    _rules_accel(sums, px, py, vx, vy, n_def, params, ax, ay)


@nb.njit(cache=True, error_model="numpy")
def _rules_accel(sums, px, py, vx, vy, n_def, params, ax, ay):
    """a = λ_s·sep + λ_a·ali + λ_c·coh from the neighbour sums; branch-free, so it vectorizes across agents."""
    vmax, fmax = params[_VMAX], params[_FMAX]
    ws, wa, wc = params[_WS], params[_WA], params[_WC]
    for i in range(n_def):
        sep_x, sep_y, n_sep = sums[0, i], sums[1, i], sums[2, i]
        ali_x, ali_y, n_ali = sums[3, i], sums[4, i], sums[5, i]
        coh_x, coh_y, n_coh = sums[6, i], sums[7, i], sums[8, i]
        gx, gy = _steer(sep_x / n_sep, sep_y / n_sep, vx[i], vy[i], vmax, fmax)
        use = (n_sep > 0.0) & ((sep_x != 0.0) | (sep_y != 0.0))
        fx = ws * gx if use else 0.0
        fy = ws * gy if use else 0.0
        gx, gy = _steer(ali_x / n_ali, ali_y / n_ali, vx[i], vy[i], vmax, fmax)
        fx += wa * gx if n_ali > 0.0 else 0.0
        fy += wa * gy if n_ali > 0.0 else 0.0
        gx, gy = _steer(coh_x / n_coh - px[i], coh_y / n_coh - py[i], vx[i], vy[i], vmax, fmax)
        fx += wc * gx if n_coh > 0.0 else 0.0
        fy += wc * gy if n_coh > 0.0 else 0.0
        ax[i] = fx
        ay[i] = fy


@nb.njit(cache=True)
def _workspace(n: int):
    """Work buffers of one world tick with n defenders, room for the attacker and for the lanes read past the
    last run: positions and velocities in agent order, the same sorted by cell, cell keys and order, cell
    starts, accelerations, rule sums.
    Separate 1-d arrays, not rows of one 2-d array: numba types rows as non-contiguous, which stops
    the neighbour loop from vectorizing."""
    m = n + _LANES
    return (
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(m, np.int64),
        np.empty(m, np.int64),
        np.empty(_cell_budget(m) + 1, np.int64),
        np.empty(n),
        np.empty(n),
        np.empty((9, n)),
    )


@nb.njit(cache=True, error_model="numpy")
def _tick_world(
    b, pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_acc, see_attacker, waypoint_radius, work
):
    """Advance world ``b`` of the batch by one tick, in place (the two half-steps of the module docstring)."""
    px, py, qx, qy, sx, sy, ex, ey, keys, order, starts, ax, ay, sums = work
    n = pos.shape[1]
    p = params[b]
    for i in range(n):
        px[i], py[i] = pos[b, i, 0], pos[b, i, 1]
        qx[i], qy[i] = vel[b, i, 0], vel[b, i, 1]
    m = n
    if see_attacker and n > 0:
        # The attacker joins the neighbour search only when it can be somebody's neighbour: a far
        # attacker would only stretch the grid.
        reach = max(p[_RS], p[_RA], p[_RC])
        xa, ya = att_pos[b, 0], att_pos[b, 1]
        if (px[:n].min() - reach < xa < px[:n].max() + reach) and (py[:n].min() - reach < ya < py[:n].max() + reach):
            px[n], py[n] = xa, ya
            qx[n], qy[n] = att_vel[b, 0], att_vel[b, 1]
            m = n + 1
    _flocking_accel(px[:m], py[:m], qx[:m], qy[:m], n, p, ax, ay, keys, order, starts, sx, sy, ex, ey, sums)
    vmax, vdrive, mw = p[_VMAX], p[_VDRIVE], p[_MW]
    wx, wy = waypoints[wp_index[b], 0], waypoints[wp_index[b], 1]
    rw2 = waypoint_radius * waypoint_radius
    reached = 0
    for i in range(n):  # branch-free, so it vectorizes across defenders
        # 1. flocking half-step
        ux, uy = limit(qx[i] + ax[i], qy[i] + ay[i], vmax)
        x, y = px[i] + ux, py[i] + uy
        # 2. drive half-step towards the current waypoint
        ux, uy = limit(ux, uy, vdrive)
        dx, dy = wx - x, wy - y
        d = math.sqrt(dx * dx + dy * dy)
        ux += mw * dx / d if d > 0.0 else 0.0
        uy += mw * dy / d if d > 0.0 else 0.0
        x += ux
        y += uy
        pos[b, i, 0], pos[b, i, 1] = x, y
        vel[b, i, 0], vel[b, i, 1] = ux, uy
        reached += 1 if (wx - x) * (wx - x) + (wy - y) * (wy - y) <= rw2 else 0
    if reached:
        wp_index[b] = (wp_index[b] + 1) % waypoints.shape[0]
    # the attacker: x += v, then v = limit(v, drive_speed) + u; x += v
    vx_a, vy_a = att_vel[b, 0], att_vel[b, 1]
    xa, ya = att_pos[b, 0] + vx_a, att_pos[b, 1] + vy_a
    vx_a, vy_a = limit(vx_a, vy_a, vdrive)
    vx_a += att_acc[b, 0]
    vy_a += att_acc[b, 1]
    att_pos[b, 0], att_pos[b, 1] = xa + vx_a, ya + vy_a
    att_vel[b, 0], att_vel[b, 1] = vx_a, vy_a


@nb.njit(cache=True)
def tick_batch(pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_acc, see_attacker, waypoint_radius):
    """Advance B worlds by one tick, in place.

    Parameters
    ----------
    pos, vel : (B, N, 2) float64
        Defender positions and velocities.
    wp_index : (B,) int64
        Shared waypoint index of each world.
    waypoints : (K, 2) float64
        Waypoints, common to the batch (K >= 1).
    params : (B, P) float64
        Boids parameters of each world, in ``PARAMETER_NAMES`` order.
    att_pos, att_vel, att_acc : (B, 2) float64
        Attacker state and commanded acceleration (already clipped by the caller).
    see_attacker : bool
        Whether defenders count the attacker as a flock-mate (the original game does).
    waypoint_radius : float
        A defender this close to the current waypoint advances the shared index.
    """
    work = _workspace(pos.shape[1])
    for b in range(pos.shape[0]):
        _tick_world(
            b, pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_acc, see_attacker, waypoint_radius, work
        )


@nb.njit(cache=True, parallel=True)
def simulate_defenders(pos, vel, wp_index, waypoints, params, ticks, waypoint_radius, out):
    """Advance B defender-only worlds by ``ticks`` ticks in place, recording positions in ``out``.

    ``out`` has shape (K, B, N, 2) with K dividing ``ticks``: it receives the positions after every
    (ticks / K)-th tick (K = ticks: every tick; K = 1: the final positions only). The attacker is not part
    of these worlds (a model's view of the swarm, whose future does not depend on the attacker's action).
    The worlds are independent, so they run in parallel on numba's threads (``numba.set_num_threads``);
    results do not depend on the thread count.
    """
    batch, n = pos.shape[0], pos.shape[1]
    every = ticks // out.shape[0]
    att = np.zeros((batch, 2))
    att_v = np.zeros((batch, 2))
    att_a = np.zeros((batch, 2))
    for b in nb.prange(batch):
        work = _workspace(n)
        for t in range(ticks):
            _tick_world(b, pos, vel, wp_index, waypoints, params, att, att_v, att_a, False, waypoint_radius, work)
            if (t + 1) % every == 0:
                out[(t + 1) // every - 1, b] = pos[b]


@nb.njit(cache=True, parallel=True)
def simulate_with_attacker(pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_accels, waypoint_radius, out):
    """Advance B worlds in place with the attacker on a prescribed course and the defenders counting it as a
    flock-mate; ``att_accels`` (T, B, 2) is the attacker's acceleration at each tick (already clipped) and
    ``out`` (T, B, N, 2) receives the defender positions after every tick.

    This is the interaction-aware forecast of a candidate plan: the same tick as the world's, so the
    defenders' pull towards (cohesion, alignment) and push away from (separation) the attacker are those of
    the real swarm. Worlds run in parallel on numba's threads; results do not depend on the thread count.
    """
    batch, n = pos.shape[0], pos.shape[1]
    for b in nb.prange(batch):
        work = _workspace(n)
        for t in range(att_accels.shape[0]):
            _tick_world(
                b, pos, vel, wp_index, waypoints, params, att_pos, att_vel, att_accels[t], True, waypoint_radius, work
            )
            out[t, b] = pos[b]
