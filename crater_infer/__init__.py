"""crater_infer: Bayesian inference and model comparison for liquid-drop impact craters.

Importing the package switches JAX to float64 (the package's one entry point for that).
"""

from ._config import enable_x64

enable_x64()

from . import physics  # noqa: E402
from .campaign import load_campaign  # noqa: E402
from .errors import InputError  # noqa: E402
from .materials import Grain, Liquid, get_grain, get_liquid  # noqa: E402
from .predict import predict_impact  # noqa: E402
from .simulate import simulate, simulate_campaign  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "Grain",
    "InputError",
    "Liquid",
    "enable_x64",
    "get_grain",
    "get_liquid",
    "physics",
    "load_campaign",
    "predict_impact",
    "simulate",
    "simulate_campaign",
    "__version__",
]
