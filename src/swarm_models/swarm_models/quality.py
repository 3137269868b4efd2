"""How well a swarm model learned, against the truth (paper figure 8): the share of defenders inside HAS's
observed and forecast ellipses, and DSS's normalised squared parameter errors. Pure; read by a recording's
report and by the offline episode loop alike."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_models.dss import normalised_squared_error
from swarm_models.has.ellipse import Ellipse, coverage
from swarm_sim.params import BoidsParams
from swarm_sim.scenario import TICKS_PER_SECOND

LEAD_TICKS = (60, 300, 780)
"""Lead times (ticks) at which a HAS forecast's coverage is measured: 1, 5 and 13 s ahead."""
LEAD_SECONDS = tuple(lead // TICKS_PER_SECOND for lead in LEAD_TICKS)


def has_coverage(states: dict[int, np.ndarray], forecasts: list[Any]) -> dict[str, Any]:
    """Share of defenders inside the observed ellipse, and inside the predicted ellipse at each lead time
    when that future arrives (paper figure 8b)."""
    observed, predicted = [], {lead: [] for lead in LEAD_TICKS}
    for series in forecasts:
        if series.source_tick in states:
            observed.append(coverage(states[series.source_tick], Ellipse(*series.observed)))
        for lead in LEAD_TICKS:
            tick = series.source_tick + lead
            if tick in states and lead <= len(series.forecast):
                predicted[lead].append(coverage(states[tick], Ellipse(*series.forecast[lead - 1])))
    return {
        "observed_min": min(observed) if observed else None,
        "observed_mean": float(np.mean(observed)) if observed else None,
        **{
            f"predicted_{lead // TICKS_PER_SECOND}s_mean": float(np.mean(v)) if v else None
            for lead, v in predicted.items()
        },
        **{
            f"predicted_{lead // TICKS_PER_SECOND}s_min": float(np.min(v)) if v else None
            for lead, v in predicted.items()
        },
        "forecasts": len(forecasts),
    }


def dss_errors(estimates: list[Any], truth: BoidsParams) -> dict[str, Any]:
    """Normalised squared error ((p~ - p) / p)^2 of each learned parameter: first, last, and the learning
    curve as [seconds since tick 0, error] at most once per second (paper figure 8a)."""
    if not estimates:
        return {}
    out: dict[str, Any] = {"iterations": estimates[-1].iteration}
    values = [dict(zip(e.parameter_names, e.parameter_values, strict=True)) for e in estimates]
    seconds = [e.source_tick / TICKS_PER_SECOND for e in estimates]
    sampled = [i for i in range(len(estimates)) if i == 0 or int(seconds[i]) > int(seconds[i - 1])]
    for name in estimates[-1].parameter_names:
        true = getattr(truth, name)
        curve = [normalised_squared_error(v[name], true) for v in values]
        out[name] = {
            "final": values[-1][name],
            "true": true,
            "nse_first": curve[0],
            "nse_final": curve[-1],
            "curve": [[round(seconds[i], 3), curve[i]] for i in sampled],
        }
    return out


def route_error(truth: np.ndarray, estimated: np.ndarray | None) -> float | None:
    """Mean distance (px) from each true waypoint to the nearest estimated one."""
    if estimated is None or len(estimated) == 0:
        return None
    return float(np.linalg.norm(truth[:, None] - np.asarray(estimated)[None], axis=2).min(axis=1).mean())
