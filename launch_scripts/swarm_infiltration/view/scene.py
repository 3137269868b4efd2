"""The episode as a Foxglove 3D scene (``foxglove.SceneUpdate``), one update from the newest message of each
topic: defenders, the attacker with its capture circle and planned path (the chosen rollout), the target, the
true waypoints (from the simulator's markers), the HAS ellipse observed now and forecast 1, 5 and 13 s ahead
(paper 3.1), and the DSS estimate: its waypoints (the inferred ones once the model has them, W~ before; the
label says which, from the model's diagnostics), current waypoint and learned parameters (paper 3.2).

Pure: it takes decoded messages and returns the update; :mod:`swarm_infiltration.view.live` serves it. Pixels are
the scene's metres in frame "world" (y down, as the paper's canvas: the layout's camera looks from -z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from swarm_msgs_py.convert import FRAME_ID, WorldArrays

FORECAST_LEADS_S = (1.0, 5.0, 13.0)
"""Seconds ahead of its source tick at which the HAS forecast's ellipse is drawn (the paper's lookaheads)."""
TICKS_PER_S = 60

GREEN = (0.15, 0.7, 0.25, 1.0)
RED = (0.9, 0.1, 0.1, 1.0)
PINK = (1.0, 0.4, 0.7, 0.5)
DARK_RED = (0.6, 0.0, 0.0, 0.9)
ORANGE = (1.0, 0.6, 0.0, 1.0)
BLUE = (0.2, 0.4, 1.0, 1.0)
PURPLE = (0.6, 0.2, 0.8, 0.9)
WHITE = (1.0, 1.0, 1.0, 1.0)


@dataclass
class SceneInputs:
    """The newest decoded message of each topic the scene draws (None: not received yet)."""

    world: WorldArrays | None = None
    phase: str = ""
    true_waypoints: np.ndarray | None = None
    plan: np.ndarray | None = None
    ellipses: dict[str, Any] | None = None
    estimate: dict[str, Any] | None = None
    waypoints_kind: str = ""
    """Which waypoints the estimate holds: "inferred", "W~" (paper 3.2.2) or "" (not known)."""


def _color(rgba: tuple[float, float, float, float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _at(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(
        position=Vector3(x=float(x), y=float(y), z=z),
        orientation=Quaternion(z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)),
    )


def _spheres(points: np.ndarray, size: float, rgba: tuple[float, float, float, float]) -> list[SpherePrimitive]:
    color, scale = _color(rgba), Vector3(x=size, y=size, z=size)
    return [SpherePrimitive(pose=_at(x, y), size=scale, color=color) for x, y in np.asarray(points).tolist()]


def _line(points: np.ndarray, rgba: tuple[float, float, float, float], loop: bool = False) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitiveLineType.LineLoop if loop else LinePrimitiveLineType.LineStrip,
        thickness=2.0,
        scale_invariant=True,
        points=[Point3(x=x, y=y) for x, y in np.asarray(points).tolist()],
        color=_color(rgba),
    )


def ellipse_outline(xc: float, yc: float, a: float, b: float, theta: float, n: int = 48) -> np.ndarray:
    """(n, 2) points on the ellipse of centre (xc, yc), semi-axes a, b, major axis at ``theta`` from x."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    c, s = math.cos(theta), math.sin(theta)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack([xc + x * c - y * s, yc + x * s + y * c])


def _label(x: float, y: float, text: str, rgba: tuple[float, float, float, float] = WHITE) -> TextPrimitive:
    return TextPrimitive(
        pose=_at(x, y), billboard=True, font_size=14.0, scale_invariant=True, color=_color(rgba), text=text
    )


def _entity(stamp: Timestamp, name: str, **primitives: Any) -> SceneEntity:
    return SceneEntity(timestamp=stamp, frame_id=FRAME_ID, id=name, **primitives)


def scene_update(inputs: SceneInputs) -> SceneUpdate:
    """The scene of the newest inputs; an entity whose input has not arrived is left out."""
    world = inputs.world
    stamp = Timestamp.from_epoch_secs(world.stamp_ns / 1e9 if world is not None else 0.0)
    entities = []
    if world is not None:
        ax, ay = world.attacker_pos
        tx, ty = world.target
        entities += [
            _entity(stamp, "defenders", spheres=_spheres(world.defender_pos, 6.0, GREEN)),
            _entity(
                stamp,
                "attacker",
                spheres=_spheres(world.attacker_pos[None], 8.0, RED),
                lines=[_line(ellipse_outline(ax, ay, world.capture_radius, world.capture_radius, 0.0), RED, loop=True)],
            ),
            _entity(
                stamp,
                "target",
                cylinders=[
                    CylinderPrimitive(
                        pose=_at(tx, ty),
                        size=Vector3(x=2 * world.target_radius, y=2 * world.target_radius, z=1.0),
                        bottom_scale=1.0,
                        top_scale=1.0,
                        color=_color(PINK),
                    )
                ],
            ),
            _entity(
                stamp,
                "status",
                texts=[_label(tx, ty - world.target_radius - 25.0, f"{inputs.phase} tick {world.tick}".strip())],
            ),
        ]
    if inputs.true_waypoints is not None and len(inputs.true_waypoints):
        size = Vector3(x=8.0, y=8.0, z=1.0)
        cubes = [CubePrimitive(pose=_at(x, y), size=size, color=_color(DARK_RED)) for x, y in inputs.true_waypoints]
        entities.append(_entity(stamp, "waypoints_true", cubes=cubes))
    if inputs.plan is not None and len(inputs.plan) > 1:
        entities.append(_entity(stamp, "plan", lines=[_line(inputs.plan, ORANGE)]))
    if inputs.ellipses is not None:
        entities.append(_entity(stamp, "has_ellipses", lines=_ellipse_lines(inputs.ellipses)))
    if inputs.estimate is not None:
        entities.append(_estimate_entity(stamp, inputs.estimate, inputs.waypoints_kind))
    return SceneUpdate(entities=entities)


def _ellipse_lines(model: dict[str, Any]) -> list[LinePrimitive]:
    """The observed ellipse, solid, and the forecast at :data:`FORECAST_LEADS_S`, fading with the lead."""
    lines = [_line(ellipse_outline(*model["observed"]), BLUE, loop=True)]
    forecast = model["forecast"]
    for k, lead in enumerate(FORECAST_LEADS_S):
        index = int(lead * TICKS_PER_S) - 1
        if index < len(forecast):
            alpha = 0.7 - 0.2 * k
            lines.append(_line(ellipse_outline(*forecast[index]), (*BLUE[:3], alpha), loop=True))
    return lines


def _estimate_entity(stamp: Timestamp, estimate: dict[str, Any], kind: str) -> SceneEntity:
    """The DSS estimate: its cyclic waypoints (the current one larger; ``kind``: inferred or W~) and its
    learned parameters."""
    wps = np.asarray(estimate["waypoints"]).reshape(-1, 2)
    current = estimate["current"]
    cubes = [
        CubePrimitive(
            pose=_at(x, y, z=1.0),
            size=Vector3(x=s, y=s, z=1.0),
            color=_color(PURPLE),
        )
        for i, (x, y) in enumerate(wps.tolist())
        for s in [12.0 if i == current else 6.0]
    ]
    params = estimate["params"]
    text = " ".join(f"{name.replace('_radius', '')} {getattr(params, name):.1f}" for name in estimate["learned"])
    which = f" ({kind} waypoints)" if kind else ""
    texts = [_label(*wps[0], f"DSS it {estimate['iteration']}{which}: {text}", PURPLE)] if len(wps) else []
    lines = [_line(wps, PURPLE, loop=True)] if len(wps) > 1 else []
    return _entity(stamp, "dss_estimate", cubes=cubes, lines=lines, texts=texts)
