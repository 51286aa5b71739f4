"""Campaigns: reading a user's impacts safely, materials, units, transitions, simulation.

Above the physics layer, below the models: nothing here imports NumPyro or ArviZ. The
parts that need JAX, pandas and xarray load on first use, so ``crater-infer predict``
does without pandas and xarray, and ``crater-infer validate`` without JAX.
"""

import importlib

from .materials import Grain, Liquid, get_grain, get_liquid
from .schema import BELOW_ESTAR, MORPHOLOGIES

_LAZY = {
    "campaign_laws_file": "laws_file",
    "load_laws": "laws_file",
    "load_campaign": "load",
    "observables": "load",
    "predict_impact": "predict",
    "open_dataset": "load",
    "read_campaign": "load",
    "save_dataset": "load",
    "summary": "load",
    "simulate": "simulate",
    "simulate_campaign": "simulate",
    "write_campaign": "simulate",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY))


__all__ = [
    "BELOW_ESTAR",
    "MORPHOLOGIES",
    "Grain",
    "Liquid",
    "campaign_laws_file",
    "get_grain",
    "get_liquid",
    "load_campaign",
    "load_laws",
    "observables",
    "open_dataset",
    "predict_impact",
    "read_campaign",
    "save_dataset",
    "simulate",
    "simulate_campaign",
    "summary",
    "write_campaign",
]
