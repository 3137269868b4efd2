"""The ellipse abstraction of a swarm (HAS, paper section 3.1).

The swarm's positions are treated as a sample of a 2-D Gaussian: the ellipse is centred on their mean, its
axes are the eigenvectors of their covariance, and its semi-axes are ``sqrt(c'·λ_i)/2`` where the χ²₂ CDF of
c' is the configured confidence (99.9955 % gives c' = 20). θ is the angle of the largest eigenvector from
the x axis, in radians, in this world's own coordinates: a point is inside when
``(u/a)² + (v/b)² <= 1`` with ``u = dx·cosθ + dy·sinθ`` and ``v = -dx·sinθ + dy·cosθ``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

PAPER_CONFIDENCE = 0.999955
"""The paper's confidence level (section 4.2.2), for which c' = 20."""


class Ellipse(NamedTuple):
    xc: float
    yc: float
    a: float
    b: float
    theta: float


def chi2_scale(confidence: float = PAPER_CONFIDENCE) -> float:
    """c' such that the χ² CDF with 2 degrees of freedom at c' equals ``confidence``: that CDF is
    ``1 - exp(-c'/2)``, so ``c' = -2 ln(1 - confidence)``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r} is invalid: expected a probability in (0, 1)")
    return -2.0 * math.log1p(-confidence)


def fit_ellipse(positions: np.ndarray, c_prime: float, previous_theta: float | None = None) -> Ellipse:
    """The ellipse of (N, 2) positions (N >= 2). With ``previous_theta`` the angle is unwrapped against it:
    an ellipse is the same under θ + kπ, so the k closest to the previous angle is taken and a time series of
    angles has no artificial jumps."""
    pos = np.asarray(positions, dtype=np.float64)
    centre = pos.mean(axis=0)
    cov = np.cov(pos, rowvar=False) if len(pos) > 1 else np.zeros((2, 2))
    eigenvalues, eigenvectors = np.linalg.eigh(cov)  # ascending
    lam = np.clip(eigenvalues, 0.0, None)
    major = eigenvectors[:, 1]
    theta = math.atan2(major[1], major[0])
    if previous_theta is not None:
        theta += math.pi * round((previous_theta - theta) / math.pi)
    return Ellipse(
        float(centre[0]),
        float(centre[1]),
        math.sqrt(c_prime * lam[1]) / 2.0,
        math.sqrt(c_prime * lam[0]) / 2.0,
        theta,
    )


def inside(points: np.ndarray, xc, yc, a, b, theta) -> np.ndarray:
    """Whether each point lies inside (or on) the ellipse; the ellipse fields broadcast against the points."""
    pts = np.asarray(points, dtype=np.float64)
    dx, dy = pts[..., 0] - xc, pts[..., 1] - yc
    c, s = np.cos(theta), np.sin(theta)
    u, v = dx * c + dy * s, -dx * s + dy * c
    with np.errstate(divide="ignore", invalid="ignore"):
        return (u / a) ** 2 + (v / b) ** 2 <= 1.0


def coverage(points: np.ndarray, ellipse: Ellipse) -> float:
    """Share of points inside an ellipse (paper figure 8b)."""
    return float(np.mean(inside(points, *ellipse))) if len(points) else 0.0
