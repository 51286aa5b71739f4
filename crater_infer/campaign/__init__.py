"""Campaigns: reading a user's impacts safely, materials, units, transitions, simulation.

Above the physics layer, below the models: nothing here imports NumPyro or ArviZ.
"""

from .laws_file import campaign_laws_file, load_laws
from .load import load_campaign, observables, open_dataset, save_dataset, summary
from .materials import Grain, Liquid, get_grain, get_liquid
from .predict import predict_impact
from .schema import BELOW_ESTAR, MORPHOLOGIES
from .simulate import simulate, simulate_campaign, write_campaign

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
    "save_dataset",
    "simulate",
    "simulate_campaign",
    "summary",
    "write_campaign",
]
