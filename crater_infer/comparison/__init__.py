"""Comparison layer: PSIS-LOO, leave-one-group-out, evidence, the verdict."""

from .compare import (
    CRITERIA,
    DEFAULT_MODELS,
    BayesFactor,
    Comparison,
    ComparisonError,
    ModelRow,
    check_comparable,
    compare,
    save_comparison,
)
from .evidence import Evidence, bridge_sampling, log_evidence
from .logo import logo
from .loo import Loo, loo_with_refits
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
    "bridge_sampling",
    "check_comparable",
    "compare",
    "log_evidence",
    "logo",
    "loo_with_refits",
    "save_comparison",
    "verdict",
]
