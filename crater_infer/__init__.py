"""crater_infer: Bayesian inference and model comparison for liquid-drop impact craters.

Importing the package switches JAX to float64 (the package's one entry point for that).
The inference and comparison layers (NumPyro, ArviZ) and the campaign readers (pandas,
xarray) are imported on first use, so ``import crater_infer`` and ``crater-infer predict``
stay quick.
"""

import importlib

from ._version import __version__
from .base.config import (
    disable_compilation_cache,
    enable_compilation_cache,
    enable_x64,
    quiet_progress_import,
)
from .base.deferred import defer_imports

enable_x64()
defer_imports()
quiet_progress_import()

from .errors import InputError  # noqa: E402

_LAZY = {
    "LAWS": "crater_infer.physics",
    "Impact": "crater_infer.physics",
    "Grain": "crater_infer.campaign",
    "Liquid": "crater_infer.campaign",
    "get_grain": "crater_infer.campaign",
    "get_liquid": "crater_infer.campaign",
    "predict_impact": "crater_infer.campaign",
    "load_campaign": "crater_infer.campaign.load",
    "load_laws": "crater_infer.campaign.laws_file",
    "simulate": "crater_infer.campaign.simulate",
    "simulate_campaign": "crater_infer.campaign.simulate",
    "register_law": "crater_infer.models.laws",
    "unregister_law": "crater_infer.models.laws",
    "register_observable": "crater_infer.models.observables",
    "unregister_observable": "crater_infer.models.observables",
    "fit": "crater_infer.inference.fit",
    "load_fit": "crater_infer.inference.result",
    "FitResult": "crater_infer.inference.result",
    "compare": "crater_infer.comparison.compare",
    "Comparison": "crater_infer.comparison.records",
    "predict": "crater_infer.comparison.stacked",
    "Prediction": "crater_infer.inference.prediction",
    "write_report": "crater_infer.workflows.report",
    "calibrate": "crater_infer.workflows.calibrate",
    "fit_many": "crater_infer.workflows.batch",
}


def __getattr__(name):
    if name == "physics":
        return importlib.import_module("crater_infer.physics")
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'crater_infer' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY) + ["physics"])


__all__ = [
    "LAWS",
    "Comparison",
    "Prediction",
    "FitResult",
    "Grain",
    "Impact",
    "InputError",
    "Liquid",
    "calibrate",
    "compare",
    "disable_compilation_cache",
    "enable_compilation_cache",
    "enable_x64",
    "fit",
    "fit_many",
    "get_grain",
    "get_liquid",
    "load_campaign",
    "load_fit",
    "load_laws",
    "physics",
    "predict",
    "predict_impact",
    "register_law",
    "register_observable",
    "simulate",
    "simulate_campaign",
    "unregister_law",
    "unregister_observable",
    "write_report",
    "__version__",
]
