"""Figures of a fit, in the seed paper's forms, for any campaign and law.

Each function takes a fit (:func:`crater_infer.fit` or :func:`crater_infer.load_fit`) and
returns a matplotlib figure. Points are the campaign's measurements, one colour per liquid
and one marker per bed, the same in every figure of a campaign (:class:`Style`); lines are
posterior medians, the darker bands the 94% equal-tailed posterior intervals of the law (the
constants' uncertainty) and the lighter ones where 94% of new measurements fall (with the
fitted scatter); lengths are in mm, energies in µJ, mJ or J by range; axes are logarithmic
where the paper's are. matplotlib is imported on first use.
"""

from .calibration import calibration
from .checks import (
    CONTINUOUS,
    INPUTS,
    loo_pit,
    morphology_check,
    pair,
    pareto_k,
    predictive,
    residuals,
    sensitivity,
)
from .elpd import comparison, elpd_by_group
from .new_impacts import prediction
from .paper import collapse, crater_diameter, depth, law_curve, phase_diagram, residue
from .planning import design_scores
from .style import (
    BAND,
    CURVE_DRAWS,
    MARKERS,
    Style,
    figure_axes,
    impacts,
    observed,
    own_settings,
    posterior_draws,
    quiet_arviz,
    tidy_log,
)

__all__ = [
    "BAND",
    "CONTINUOUS",
    "CURVE_DRAWS",
    "INPUTS",
    "MARKERS",
    "Style",
    "calibration",
    "collapse",
    "comparison",
    "crater_diameter",
    "depth",
    "design_scores",
    "elpd_by_group",
    "figure_axes",
    "impacts",
    "law_curve",
    "loo_pit",
    "morphology_check",
    "observed",
    "own_settings",
    "pair",
    "pareto_k",
    "phase_diagram",
    "posterior_draws",
    "prediction",
    "predictive",
    "quiet_arviz",
    "residuals",
    "residue",
    "sensitivity",
    "tidy_log",
]
