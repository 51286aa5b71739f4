"""How a fit draws: the options every method reads and their defaults, in one place for the
library (:func:`crater_infer.fit`, :func:`crater_infer.compare`) and the command line."""

import contextlib
import contextvars
import json
from dataclasses import dataclass

METHOD_NAMES = ("nuts", "svi", "laplace")  # the methods of inference.samplers.METHODS
METHOD = "nuts"
WARMUP_MAX = 100_000  # NUTS warmup iterations a chain may run (as many as its draws)


@dataclass(frozen=True)
class Sampling:
    """How a fit draws.

    ``warmup``: NUTS warmup iterations; warmup adapts only the step size (the metric is
    the Laplace covariance): on zhao2015-design 100, 200, 300 and 500 iterations gave the
    same error against a long reference run (benchmarks/RESULTS.md). ``mcse``: NUTS stops
    drawing once every parameter's Monte Carlo standard error of the mean is below this
    fraction of its posterior sd (checked every 250 draws; ``draws`` is the most; None
    draws them all).
    """

    chains: int = 4
    draws: int = 1000
    warmup: int = 200
    mcse: float | None = 0.02
    target_accept: float = 0.85
    svi_steps: int = 2000
    progress: bool = False


DEFAULTS = Sampling()


COMPARED = ("sh", "sh-derived", "quarter", "spreading", "power-e")  # compare's default laws
REPORTED = ("sh", "quarter", "spreading")  # the report's: the three the paper weighs
PLANNED = ("sh", "quarter")  # what design tells apart by default

CALIBRATION = Sampling(chains=2, draws=500)
"""How :func:`crater_infer.calibrate` fits each simulation by default (a smaller budget:
hundreds of fits)."""


def observables_option(observables=None, blocks=None):
    """The observables a fit or comparison uses: ``observables``, or ``blocks`` (the
    option's former name); both given must agree."""
    from ..errors import InputError

    if observables is not None and blocks is not None and tuple(observables) != tuple(blocks):
        raise InputError(
            f"observables={tuple(observables)} and blocks={tuple(blocks)}: blocks is the "
            "former name of observables; give one"
        )
    return observables if observables is not None else blocks


_FLAGS = contextvars.ContextVar("flags", default=False)


def option(name: str, value) -> str:
    """An option as the user gives it, in messages: ``target_accept=0.95`` from Python,
    ``--target-accept 0.95`` inside :func:`command_line` (the ``crater-infer`` command)."""
    if _FLAGS.get():
        return f"--{name.replace('_', '-')} {value}"
    return f"{name}={json.dumps(value) if isinstance(value, str) else value}"


def flag(name: str) -> str:
    """A switch as the user gives it: ``eiv=True`` from Python, ``--eiv`` on the command line."""
    return f"--{name.replace('_', '-')}" if _FLAGS.get() else f"{name}=True"


@contextlib.contextmanager
def command_line():
    """Messages inside this block name options as command-line flags."""
    token = _FLAGS.set(True)
    try:
        yield
    finally:
        _FLAGS.reset(token)
