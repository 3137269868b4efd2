"""Model outputs as the planner reads them (ARCHITECTURE.md section 9): a HAS EllipseForecast
(paper section 3.1) and a DSS SwarmEstimate (section 3.2) as what rollouts need, inconsistent ones rejected
as malformed. Light to import: a recording's report and the live view read estimates too."""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_msgs_py.convert import MalformedMessageError, unpack_ellipse_forecast
from swarm_sim.admission import MAX_FORECAST_TICKS, MAX_WAYPOINTS, PARAMETER_LIMIT
from swarm_sim.params import PARAMETER_NAMES, BoidsParams


def forecast_of(msg: Any) -> dict[str, Any]:
    """An EllipseForecast as what HAS rollouts need; one without forecast, or longer than
    :data:`~swarm_sim.admission.MAX_FORECAST_TICKS`, is malformed."""
    series = unpack_ellipse_forecast(msg, MAX_FORECAST_TICKS)
    if len(series.forecast) == 0:
        raise MalformedMessageError("EllipseForecast without forecast")
    return {"tick": series.source_tick, "forecast": series.forecast}


def estimate_of(msg: Any) -> dict[str, Any]:
    """A SwarmEstimate as what DSS rollouts need; inconsistent, non-finite, oversized or out-of-range
    estimates are malformed."""
    names, values = list(msg.parameter_names), np.asarray(msg.parameter_values, dtype=np.float64)
    if len(names) != len(values) or len(msg.waypoint_x) != len(msg.waypoint_y):
        raise MalformedMessageError("SwarmEstimate arrays disagree in length", "lengths")
    if len(msg.waypoint_x) > MAX_WAYPOINTS or len(names) > len(PARAMETER_NAMES):
        raise MalformedMessageError(
            f"SwarmEstimate has {len(msg.waypoint_x)} waypoints and {len(names)} parameters; at most "
            f"{MAX_WAYPOINTS} and {len(PARAMETER_NAMES)} are accepted",
            "too_large",
        )
    wps = np.column_stack([msg.waypoint_x, msg.waypoint_y]).reshape(-1, 2)
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(wps))):
        raise MalformedMessageError("SwarmEstimate holds NaN or inf", "non_finite")
    if len(wps) == 0 or len(set(names)) != len(names) or not set(names) <= set(PARAMETER_NAMES):
        raise MalformedMessageError(f"SwarmEstimate without waypoints, or with unknown or repeated parameters {names}")
    if np.any(values < 0) or np.any(values > PARAMETER_LIMIT):
        raise MalformedMessageError(f"SwarmEstimate parameters {values.tolist()} outside [0, {PARAMETER_LIMIT:g}]")
    params = BoidsParams().with_values(**dict(zip(names, values.tolist(), strict=True)))
    current = msg.current_waypoint if 0 <= msg.current_waypoint < len(wps) else 0
    return {"tick": msg.source_tick, "params": params, "waypoints": wps, "current": current}
