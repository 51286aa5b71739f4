"""Models layer: NumPyro models that call the physics."""

from .crater import BLOCKS, LIKELIHOODS, PREFACTOR, ModelSpec, blocks_of, build_data, crater_model
from .priors import DEFAULT_PRIORS, LAW_PRIORS, check_prior, distribution, resolve_priors

__all__ = [
    "BLOCKS",
    "DEFAULT_PRIORS",
    "LAW_PRIORS",
    "LIKELIHOODS",
    "PREFACTOR",
    "ModelSpec",
    "blocks_of",
    "build_data",
    "check_prior",
    "crater_model",
    "distribution",
    "resolve_priors",
]
