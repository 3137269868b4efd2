"""``report --png``: one picture of a run (target, true and estimated waypoints, defender trails, attacker path,
a few predicted ellipses, the capture point)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse as EllipsePatch

from swarm_models.outputs import estimate_of
from swarm_msgs_py.convert import unpack_ellipse_forecast
from swarm_sim.scenario import scenario_from_dict


def render(rec: Any, result: dict[str, Any], out: Path) -> None:
    cfg = rec.config()
    worlds = [w for _, w in rec.world_states]
    fig, ax = plt.subplots(figsize=(9, 7), dpi=110)
    if worlds:
        trail = np.array([w.defender_pos for w in worlds[-600:]])
        if trail.size:
            ax.plot(trail[:, :, 0], trail[:, :, 1], color="tab:green", alpha=0.08, lw=0.6)
            ax.scatter(trail[-1, :, 0], trail[-1, :, 1], s=6, color="tab:green", label="defenders (last tick)")
        path = np.array([w.attacker_pos for w in worlds])
        ax.plot(path[:, 0], path[:, 1], color="tab:red", lw=1.5, label="attacker path")
        target = worlds[-1].target
        ax.scatter(*target, marker="s", s=80, color="hotpink", label="target", zorder=5)
        if result.get("outcome") == "captured":
            ax.scatter(*path[-1], marker="x", s=120, color="black", label="capture", zorder=6)
    if "scenario_definition" in cfg:
        wps = np.array(scenario_from_dict(cfg["scenario_definition"], "metadata").waypoints)
        ax.scatter(wps[:, 0], wps[:, 1], marker="s", s=50, color="darkred", label="true waypoints", zorder=4)
    estimates = rec.read("/swarm_model/estimate", estimate_of)
    if estimates:
        wps = estimates[-1][1]["waypoints"]
        ax.scatter(
            wps[:, 0],
            wps[:, 1],
            facecolors="none",
            edgecolors="tab:blue",
            s=30,
            label="estimated waypoints",
            zorder=4,
        )
    forecasts = [f for _, f in rec.read("/swarm_model/ellipses", unpack_ellipse_forecast) if len(f.forecast)]
    for series in forecasts[:: max(1, len(forecasts) // 4)][:4]:
        for lead, alpha in ((0, 0.9), (299, 0.4)):
            xc, yc, a, b, theta = series.observed if lead == 0 else series.forecast[min(lead, len(series.forecast) - 1)]
            ax.add_patch(
                EllipsePatch(
                    (xc, yc), 2 * a, 2 * b, angle=np.degrees(theta), fill=False, color="tab:purple", alpha=alpha, lw=1
                )
            )
    if worlds:
        centre = worlds[-1].target
        near = np.array([w.attacker_pos for w in worlds])
        span = max(300.0, float(np.abs(near[-200:] - centre).max()) + 100.0) if len(near) else 300.0
        ax.set_xlim(centre[0] - span, centre[0] + span)
        ax.set_ylim(centre[1] + span, centre[1] - span)  # y points down, as on the paper's canvas
    ax.set_aspect("equal")
    ax.set_title(
        f"{cfg.get('planner')} on {cfg.get('scenario')}, {cfg.get('defenders')} defenders, seed "
        f"{cfg.get('seed')}: {result.get('outcome')}"
    )
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
