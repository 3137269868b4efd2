"""HAS, the hierarchical abstraction of the swarm (paper section 3.1): the ellipse of the swarm's positions
(:mod:`.ellipse`) and the ARIMA forecast of its parameters with the order-switch rule (:mod:`.forecast`).

The forecast (statsmodels, a second to import) is loaded on first use, so that what only needs the ellipse
(a recording's report, the live view) starts quickly."""

from importlib import import_module
from typing import Any

from swarm_models.has.ellipse import Ellipse, chi2_scale, coverage, fit_ellipse, inside

__all__ = ["Ellipse", "EllipseForecaster", "SeriesForecaster", "chi2_scale", "coverage", "fit_ellipse", "inside"]


def __getattr__(name: str) -> Any:
    if name in ("EllipseForecaster", "SeriesForecaster"):
        return getattr(import_module("swarm_models.has.forecast"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
