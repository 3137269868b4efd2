"""DSS waypoint learning and the current-waypoint estimate (paper section 3.2.2).

During the observation phase the swarm's centre of mass is recorded every j ticks (the ordered set M); M is
then simplified over consecutive triples (w_i, w_i+1, w_i+2): the middle point is dropped when the angle
between w_i+1 -> w_i and w_i+1 -> w_i+2 is within β of a straight line (180°), i.e. the three points are
nearly collinear. Angles are computed in radians with arccos of the normalised dot product and compared in
degrees, with no mixing (reference-facts 6.1 lists the original's bugs that this does not reproduce).
"""

from __future__ import annotations

import itertools
import math

import numpy as np


def simplify(points: np.ndarray, beta_deg: float = 10.0) -> np.ndarray:
    """The estimated waypoints W~ of the ordered centroid samples M (first and last points are kept)."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 3:
        return pts.copy()
    v0 = pts[:-2] - pts[1:-1]
    v1 = pts[2:] - pts[1:-1]
    norms = np.linalg.norm(v0, axis=1) * np.linalg.norm(v1, axis=1)
    cos = np.einsum("ij,ij->i", v0, v1) / np.where(norms > 0, norms, 1.0)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    straight = (norms > 0) & (angle >= 180.0 - beta_deg)
    duplicate = norms == 0  # a sample on top of its neighbour adds nothing either
    keep = np.concatenate([[True], ~(straight | duplicate), [True]])
    return pts[keep]


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    nu, nv = float(np.hypot(*u)), float(np.hypot(*v))
    if nu == 0.0 or nv == 0.0:
        return math.pi
    return math.acos(max(-1.0, min(1.0, float(np.dot(u, v)) / (nu * nv))))


def current_waypoint(waypoints: np.ndarray, position: np.ndarray, heading: np.ndarray) -> int:
    """Paper 3.2.2: the waypoint w_c closest to ``position``, or w_c+1 when the heading points more
    towards w_c+1 than towards w_c (angles between the heading and the vectors to each waypoint)."""
    wps = np.asarray(waypoints, dtype=np.float64)
    c = int(np.argmin(np.linalg.norm(wps - position, axis=1)))
    nxt = (c + 1) % len(wps)
    beta_1 = _angle(heading, wps[c] - position)
    beta_2 = _angle(heading, wps[nxt] - position)
    return c if beta_1 < beta_2 else nxt


def waypoint_hit_rate(estimated: np.ndarray, trajectory: np.ndarray, lap_starts: list[int], radius: float) -> float:
    """Share of (estimated waypoint, lap) pairs in which some defender passes within ``radius`` of the
    waypoint (paper 4.2.1). ``trajectory`` is (T, N, 2); ``lap_starts`` are the ticks where laps begin."""
    bounds = [*lap_starts, len(trajectory)]
    hits = total = 0
    for lo, hi in itertools.pairwise(bounds):
        lap = trajectory[lo:hi].reshape(-1, 2)
        for wp in estimated:
            total += 1
            hits += bool(np.any(np.sum((lap - wp) ** 2, axis=1) <= radius**2))
    return hits / total if total else 0.0
