"""HAS, the hierarchical abstraction of the swarm (paper section 3.1): the ellipse of the swarm's positions
(:mod:`.ellipse`) and the ARIMA forecast of its parameters with the order-switch rule (:mod:`.forecast`)."""

from swarm_models.has.ellipse import Ellipse, chi2_scale, coverage, fit_ellipse, inside
from swarm_models.has.forecast import EllipseForecaster, SeriesForecaster

__all__ = ["Ellipse", "EllipseForecaster", "SeriesForecaster", "chi2_scale", "coverage", "fit_ellipse", "inside"]
