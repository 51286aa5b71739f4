"""Comparison layer: PSIS-LOO, leave-one-group-out, evidence, the verdict."""

from .compare import (
    CRITERIA,
    DEFAULT_MODELS,
    ComparisonError,
    bayes_factors,
    check_comparable,
    compare,
    fit_models,
    rank,
    save_comparison,
    score,
)
from .evidence import Evidence, bridge_sampling, log_evidence
from .logo import logo
from .loo import Loo, loo_with_refits
from .records import BayesFactor, Comparison, ModelRow
from .verdict import verdict

__all__ = [
    "BayesFactor",
    "CRITERIA",
    "DEFAULT_MODELS",
    "Comparison",
    "ComparisonError",
    "Evidence",
    "Loo",
    "ModelRow",
    "bayes_factors",
    "bridge_sampling",
    "check_comparable",
    "compare",
    "fit_models",
    "log_evidence",
    "logo",
    "loo_with_refits",
    "rank",
    "save_comparison",
    "score",
    "verdict",
]
