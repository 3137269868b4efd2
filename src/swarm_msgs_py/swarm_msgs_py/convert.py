"""numpy converters for the swarm_msgs types: whole arrays in and out, no Python loop over agents.

The flat ``float64[]`` fields map to contiguous float64 arrays: packing is one ``ndarray.tolist`` per field
(the DDS serializer then writes the list as a single block), unpacking one ``numpy.asarray`` per field.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from swarm_msgs_py.runtime import Time, message_type

WorldState = message_type("swarm_msgs/msg/WorldState")
EllipseForecast = message_type("swarm_msgs/msg/EllipseForecast")
SwarmEstimate = message_type("swarm_msgs/msg/SwarmEstimate")
Header = message_type("std_msgs/msg/Header")
EpisodeStatus = message_type("swarm_msgs/msg/EpisodeStatus")
AccelStamped = message_type("geometry_msgs/msg/AccelStamped")

FRAME_ID = "world"
STAMP_LIMIT_NS = 2**31 * 1_000_000_000
"""Stamps from 0 up to (not including) this fit ``builtin_interfaces/Time`` (``int32 sec``)."""


class WorldArrays(NamedTuple):
    """A world snapshot as arrays: defender positions and velocities are (N, 2), attacker ones (2,). A snapshot
    sensed rather than published by the simulator (:mod:`swarm_models.perception`) also has each defender's track
    ``ids`` (N,), stable from snapshot to snapshot, and ``position_sigma`` (N,), the standard deviation in px of
    each position per axis; the simulator's exact snapshots have neither (None)."""

    tick: int
    stamp_ns: int
    defender_pos: np.ndarray
    defender_vel: np.ndarray
    attacker_pos: np.ndarray
    attacker_vel: np.ndarray
    target: np.ndarray
    target_radius: float
    capture_radius: float
    ids: np.ndarray | None = None
    position_sigma: np.ndarray | None = None


class MalformedMessageError(ValueError):
    """A message to be dropped and counted under ``cause``: arrays that disagree in length (``lengths``), NaN
    or inf (``non_finite``), more elements than accepted (``too_large``), a stamp or tick that cannot be
    represented (``stamp``), or content the receiver cannot use (``invalid``)."""

    def __init__(self, message: str, cause: str = "invalid") -> None:
        super().__init__(message)
        self.cause = cause


def check_stamp(stamp_ns: int) -> int:
    """``stamp_ns`` if ``builtin_interfaces/Time`` can hold it, else :class:`MalformedMessageError`."""
    if not 0 <= stamp_ns < STAMP_LIMIT_NS:
        raise MalformedMessageError(
            f"stamp {stamp_ns} ns cannot be represented: expected 0 <= stamp < 2^31 s (int32 sec)", "stamp"
        )
    return stamp_ns


def header(stamp_ns: int) -> Any:
    """A header in the world frame; a stamp outside ``builtin_interfaces/Time`` raises (never fails later, in
    the serializer)."""
    return Header(stamp=Time(check_stamp(int(stamp_ns))).to_msg(), frame_id=FRAME_ID)


def stamp_ns(msg_header: Any) -> int:
    return Time.from_msg(msg_header.stamp).nanoseconds


def pack_world_state(world: WorldArrays) -> Any:
    """WorldState message of a snapshot."""
    pos = np.asarray(world.defender_pos, dtype=np.float64)
    vel = np.asarray(world.defender_vel, dtype=np.float64)
    return WorldState(
        header=header(world.stamp_ns),
        tick=int(world.tick),
        defender_x=pos[:, 0].tolist(),
        defender_y=pos[:, 1].tolist(),
        defender_vx=vel[:, 0].tolist(),
        defender_vy=vel[:, 1].tolist(),
        attacker_x=float(world.attacker_pos[0]),
        attacker_y=float(world.attacker_pos[1]),
        attacker_vx=float(world.attacker_vel[0]),
        attacker_vy=float(world.attacker_vel[1]),
        target_x=float(world.target[0]),
        target_y=float(world.target[1]),
        target_radius=float(world.target_radius),
        capture_radius=float(world.capture_radius),
    )


def finite(name: str, values: np.ndarray) -> np.ndarray:
    """``values``, or MalformedMessageError (cause ``non_finite``) naming ``name`` when one is NaN or inf."""
    if not np.all(np.isfinite(values)):
        raise MalformedMessageError(f"{name} holds NaN or inf", "non_finite")
    return values


def at_most(name: str, length: int, limit: int) -> None:
    """MalformedMessageError (cause ``too_large``) when ``name`` has more than ``limit`` elements."""
    if length > limit:
        raise MalformedMessageError(f"{name} has {length} elements; at most {limit} are accepted", "too_large")


def unpack_world_state(msg: Any, max_defenders: int | None = None) -> WorldArrays:
    """Arrays of a WorldState message; raise :class:`MalformedMessageError` if it is inconsistent, holds
    more than ``max_defenders`` defenders, or its stamp cannot be represented."""
    n = len(msg.defender_x)
    if not (len(msg.defender_y) == len(msg.defender_vx) == len(msg.defender_vy) == n):
        raise MalformedMessageError(
            f"defender arrays have lengths {n}, {len(msg.defender_y)}, {len(msg.defender_vx)}, "
            f"{len(msg.defender_vy)}; expected equal lengths",
            "lengths",
        )
    if max_defenders is not None:
        at_most("the defender arrays", n, max_defenders)
    pos = np.empty((n, 2))
    vel = np.empty((n, 2))
    pos[:, 0], pos[:, 1] = msg.defender_x, msg.defender_y
    vel[:, 0], vel[:, 1] = msg.defender_vx, msg.defender_vy
    scalars = np.array(
        [
            msg.attacker_x,
            msg.attacker_y,
            msg.attacker_vx,
            msg.attacker_vy,
            msg.target_x,
            msg.target_y,
            msg.target_radius,
            msg.capture_radius,
        ]
    )
    finite("defender positions", pos)
    finite("defender velocities", vel)
    finite("attacker and target fields", scalars)
    return WorldArrays(
        tick=int(msg.tick),
        stamp_ns=check_stamp(stamp_ns(msg.header)),
        defender_pos=pos,
        defender_vel=vel,
        attacker_pos=scalars[0:2].copy(),
        attacker_vel=scalars[2:4].copy(),
        target=scalars[4:6].copy(),
        target_radius=float(scalars[6]),
        capture_radius=float(scalars[7]),
    )


class EllipseSeries(NamedTuple):
    """An EllipseForecast as arrays: ``observed`` is (5,) and ``forecast`` (T, 5), columns xc, yc, a, b, θ;
    forecast row i is the ellipse predicted for tick ``source_tick + i + 1``."""

    source_tick: int
    stamp_ns: int
    observed: np.ndarray
    forecast: np.ndarray


def pack_ellipse_forecast(series: EllipseSeries) -> Any:
    obs = [float(v) for v in series.observed]
    f = np.asarray(series.forecast, dtype=np.float64).reshape(-1, 5)
    return EllipseForecast(
        header=header(series.stamp_ns),
        source_tick=int(series.source_tick),
        observed_xc=obs[0],
        observed_yc=obs[1],
        observed_a=obs[2],
        observed_b=obs[3],
        observed_theta=obs[4],
        xc=f[:, 0].tolist(),
        yc=f[:, 1].tolist(),
        a=f[:, 2].tolist(),
        b=f[:, 3].tolist(),
        theta=f[:, 4].tolist(),
    )


def unpack_ellipse_forecast(msg: Any, max_rows: int | None = None) -> EllipseSeries:
    """Arrays of an EllipseForecast; raise :class:`MalformedMessageError` if inconsistent, non-finite or
    longer than ``max_rows``."""
    columns = (msg.xc, msg.yc, msg.a, msg.b, msg.theta)
    if len({len(c) for c in columns}) != 1:
        raise MalformedMessageError(
            f"forecast arrays have lengths {[len(c) for c in columns]}; expected equal", "lengths"
        )
    if max_rows is not None:
        at_most("the forecast", len(msg.xc), max_rows)
    forecast = finite("forecast", np.array(columns, dtype=np.float64).reshape(5, -1).T.copy())
    observed = finite(
        "observed ellipse",
        np.array([msg.observed_xc, msg.observed_yc, msg.observed_a, msg.observed_b, msg.observed_theta]),
    )
    if np.any(forecast[:, 2:4] < 0) or np.any(observed[2:4] < 0):
        raise MalformedMessageError("ellipse semi-axes must not be negative")
    return EllipseSeries(int(msg.source_tick), check_stamp(stamp_ns(msg.header)), observed, forecast)
