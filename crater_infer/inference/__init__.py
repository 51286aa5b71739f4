"""Inference layer: the problem, the mode and Laplace fit, samplers, DataTree, diagnostics."""

from .fit import MCSE, METHODS, WARMUP, fit
from .mode import Mode, find_mode, laplace_log_evidence, posterior_mode
from .problem import Problem, build_problem
from .refit import pointwise_log_likelihood, refit, unconstrained_draws
from .result import FitResult, load_fit
from .transforms import Transforms, model_transforms

__all__ = [
    "MCSE",
    "METHODS",
    "WARMUP",
    "FitResult",
    "Mode",
    "Problem",
    "Transforms",
    "build_problem",
    "find_mode",
    "fit",
    "laplace_log_evidence",
    "load_fit",
    "model_transforms",
    "pointwise_log_likelihood",
    "posterior_mode",
    "refit",
    "unconstrained_draws",
]
