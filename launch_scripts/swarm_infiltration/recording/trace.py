"""``swarm-infiltration trace run.mcap``: what the model predicted before a capture against what happened.

For a recorded episode that ended in capture at tick T, by the defender j nearest the attacker then, and for
each lead k: the newest model output at tick T - k and the recorded state of that tick give

- DSS: the swarm simulated with the estimate for k ticks, once without the attacker (the shared forecast)
  and once with the attacker applying the accelerations it really applied (read back from consecutive
  recorded states: u = v' - limit(v, 1)) and the defenders seeing it (the interaction-aware forecast); for
  each, the predicted distance from the attacker's real position at T to the nearest predicted defender and
  the error of j's predicted position;
- HAS: the forecast ellipse for tick T, the attacker's normalised radius in it (< 1: inside) and how far
  the real defender j lay outside it.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from attacker_planner.sequence_models import interaction_forecast
from swarm_infiltration.recording.bag import read_recording
from swarm_models.outputs import estimate_of
from swarm_msgs_py.convert import unpack_ellipse_forecast
from swarm_sim.kernels import limit
from swarm_sim.world import simulate_swarm


def _accels(worlds: dict[int, Any], start: int, end: int) -> np.ndarray | None:
    """The attacker's applied accelerations over ticks start..end-1 (None if a state is missing)."""
    out = []
    for t in range(start, end):
        if t not in worlds or t + 1 not in worlds:
            return None
        v0, v1 = worlds[t].attacker_vel, worlds[t + 1].attacker_vel
        out.append(v1 - np.array(limit(float(v0[0]), float(v0[1]), 1.0)))
    return np.array(out)[:, None, :]


def _dss(worlds, estimates, capture_tick, lead, j) -> dict[str, Any] | None:
    made = capture_tick - lead
    model = next((e for e in reversed(estimates) if e["tick"] <= made), None)
    accels = _accels(worlds, made, capture_tick)
    if model is None or made not in worlds or accels is None:
        return None
    w, real = worlds[made], worlds[capture_tick]
    params = model["params"].as_array()
    args = (w.defender_pos, w.defender_vel, model["current"], model["waypoints"], params)
    blind = simulate_swarm(*args, lead, every=lead)[0, 0]
    aware = interaction_forecast(*args, w.attacker_pos, w.attacker_vel, accels)[-1, 0]
    out: dict[str, Any] = {"lead_ticks": lead, "model_tick": model["tick"]}
    for name, swarm in (("blind", blind), ("aware", aware)):
        out[f"{name}_clearance_px"] = float(np.linalg.norm(swarm - real.attacker_pos, axis=1).min())
        out[f"{name}_error_of_captor_px"] = float(np.linalg.norm(swarm[j] - real.defender_pos[j]))
    return out


def _has(worlds, forecasts, capture_tick, lead, j) -> dict[str, Any] | None:
    made = capture_tick - lead
    series = next((f for f in reversed(forecasts) if f.source_tick <= made), None)
    if series is None:
        return None
    ahead = min(capture_tick - series.source_tick, len(series.forecast)) - 1
    xc, yc, a, b, theta = series.forecast[ahead]
    real = worlds[capture_tick]

    def rho(p: np.ndarray) -> float:
        dx, dy = p[0] - xc, p[1] - yc
        c, s = math.cos(theta), math.sin(theta)
        return math.hypot((dx * c + dy * s) / a, (-dx * s + dy * c) / b)

    captor = rho(real.defender_pos[j])
    outside = np.linalg.norm(real.defender_pos[j] - (xc, yc)) * max(0.0, 1.0 - 1.0 / captor) if captor else 0.0
    return {
        "lead_ticks": lead,
        "model_tick": int(series.source_tick),
        "attacker_rho": rho(real.attacker_pos),
        "captor_rho": captor,
        "captor_outside_px": float(outside),
    }


def trace(path: str, leads: tuple[int, ...] = (15, 30, 60)) -> dict[str, Any]:
    """The trace of a recorded episode (module docstring); ``{"outcome": ...}`` alone unless captured."""
    rec = read_recording(path)
    worlds = {w.tick: w for _, w in rec.world_states}
    statuses = [m for _, m in rec.decoded("/episode/status") if m.outcome]
    out: dict[str, Any] = {
        "file": path,
        "outcome": statuses[-1].outcome if statuses else None,
        "planner": rec.config().get("planner"),
    }
    if out["outcome"] != "captured" or not worlds:
        return out
    estimates = [e for _, e in rec.read("/swarm_model/estimate", estimate_of)]
    forecasts = [f for _, f in rec.read("/swarm_model/ellipses", unpack_ellipse_forecast)]
    return {**out, **trace_capture(worlds, estimates, forecasts, leads)}


def trace_capture(
    worlds: dict[int, Any], estimates: list[dict[str, Any]], forecasts: list[Any], leads: tuple[int, ...]
) -> dict[str, Any]:
    """The capture at the last of ``worlds`` (WorldArrays by tick) against the model outputs before it: DSS
    estimates (as the planner reads them) or HAS forecasts (EllipseSeries), oldest first."""
    capture_tick = max(worlds)
    real = worlds[capture_tick]
    distances = np.linalg.norm(real.defender_pos - real.attacker_pos, axis=1)
    j = int(np.argmin(distances))
    out: dict[str, Any] = {"capture_tick": capture_tick, "captor": j, "captor_distance_px": float(distances[j])}
    rows = []
    for lead in leads:
        row = _dss(worlds, estimates, capture_tick, lead, j) if estimates else None
        if row is None and forecasts:
            row = _has(worlds, forecasts, capture_tick, lead, j)
        if row is not None:
            rows.append(row)
    out["leads"] = rows
    return out


def trace_command(args: argparse.Namespace) -> int:
    result = trace(args.file, tuple(args.leads))
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{result['file']}: {result['outcome']} ({result['planner']})")
    if "capture_tick" in result:
        print(f"captured at tick {result['capture_tick']} by defender {result['captor']}")
        for row in result["leads"]:
            print("  " + ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))
    return 0
