"""Models layer: NumPyro models that call the physics."""

from .crater import ModelSpec, crater_model, observables_of
from .data import ModelData, build_data
from .laws import check_law, prior_centre, register_law, unregister_law
from .observables import check_observable, register_observable, unregister_observable
from .priors import DEFAULT_PRIORS, check_prior, default_prior, distribution, resolve_priors

__all__ = [
    "DEFAULT_PRIORS",
    "ModelData",
    "ModelSpec",
    "observables_of",
    "build_data",
    "check_law",
    "check_observable",
    "check_prior",
    "crater_model",
    "default_prior",
    "distribution",
    "prior_centre",
    "register_law",
    "register_observable",
    "resolve_priors",
    "unregister_law",
    "unregister_observable",
]
