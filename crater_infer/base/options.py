"""What a fit fits and how it draws: the two records every function that fits takes, their
fields and defaults, in one place for the library (:func:`crater_infer.fit`,
:func:`crater_infer.compare`) and the command line."""

import contextlib
import contextvars
import dataclasses
import json
from dataclasses import dataclass, field

METHOD_NAMES = ("nuts", "svi", "laplace")  # the methods of inference.samplers.METHODS
METHOD = "nuts"
WARMUP_MAX = 100_000  # NUTS warmup iterations a chain may run (as many as its draws)
LIKELIHOODS = ("lognormal", "student")  # the scatter's law, of every size and of E*
GROUPS = ("liquid", "grain", "run")  # the labels leave-one-group-out may leave out


@dataclass(frozen=True)
class Sampling:
    """How a fit draws: one record, built once by the command line or the caller and
    handed whole to :func:`crater_infer.fit`, :func:`crater_infer.compare`,
    :func:`crater_infer.calibrate`, ``fit_many``, ``design`` and
    :func:`crater_infer.write_report`; saved in a fit's file and restored from it
    (:meth:`from_attrs`), and read by the method (``Method.prepare``, ``Method.draw``).

    ``method``: ``nuts``, ``svi`` or ``laplace``. ``warmup``: NUTS warmup iterations;
    warmup adapts only the step size (the metric is the Laplace covariance): on
    zhao2015-design 100, 200, 300 and 500 iterations gave the same error against a long
    reference run (benchmarks/RESULTS.md). ``mcse``: NUTS stops drawing once every
    parameter's Monte Carlo standard error of the mean is below this fraction of its
    posterior sd (checked every 250 draws; ``draws`` is the most; None draws them all).
    ``seed`` seeds the draws (and the comparison's refits).

    Adding an option: a field here (with its attribute in :meth:`to_attrs` and
    :meth:`from_attrs`) and its flag in ``cli/options.py`` (``sampling_options`` and
    ``sampling``); every function and command that fits then takes it.
    """

    method: str = METHOD
    chains: int = 4
    draws: int = 1000
    warmup: int = 200
    mcse: float | None = 0.02
    target_accept: float = 0.85
    seed: int = 0
    svi_steps: int = 2000
    progress: bool = False

    def but(self, **options) -> "Sampling":
        """This record with ``options`` (fields of :class:`Sampling`) changed; an unknown
        one is refused, naming those there are."""
        unknown = sorted(set(options) - set(FIELDS))
        if unknown:
            raise TypeError(
                f"unknown sampling option {unknown[0]!r}; the options are {', '.join(FIELDS)}"
            )
        return dataclasses.replace(self, **options)

    def to_attrs(self, drawn: int, mcmc: bool) -> dict:
        """This record as a fit file's attributes (read back by :meth:`from_attrs`):
        ``draws`` the draws each chain kept (``drawn``); an MCMC method's also its budget
        (``max_draws``, where NUTS stopped early) and its MCSE target."""
        attrs = {
            "method": self.method,
            "seed": int(self.seed),
            "chains": int(self.chains),
            "draws": int(drawn),
            "warmup": int(self.warmup),
            "target_accept": float(self.target_accept),
            "svi_steps": int(self.svi_steps),
        }
        if mcmc:
            attrs.update(max_draws=int(self.draws), mcse_target=float(self.mcse or 0.0))
        return attrs

    @classmethod
    def from_attrs(cls, attrs) -> "Sampling":
        """The record a fit was made with, from its file's attributes (``max_draws`` the
        budget where NUTS stopped early; fields a file lacks keep their defaults)."""
        d = cls()
        mcse = attrs.get("mcse_target")
        return cls(
            method=str(attrs.get("method", d.method)),
            chains=int(attrs.get("chains", d.chains)),
            draws=int(attrs.get("max_draws", attrs.get("draws", d.draws))),
            warmup=int(attrs.get("warmup", d.warmup)),
            mcse=d.mcse if mcse is None else (float(mcse) or None),
            target_accept=float(attrs.get("target_accept", d.target_accept)),
            seed=int(attrs.get("seed", d.seed)),
            svi_steps=int(attrs.get("svi_steps", d.svi_steps)),
        )


FIELDS = tuple(f.name for f in dataclasses.fields(Sampling))


def sampling_of(sampling: Sampling | None = None, **options) -> Sampling:
    """The record a function that fits uses: ``sampling`` (or the defaults) with the
    keyword shortcuts ``options`` (fields of :class:`Sampling`) applied."""
    return (DEFAULTS if sampling is None else sampling).but(**options)


DEFAULTS = Sampling()


@dataclass(frozen=True)
class Model:
    """What a fit fits: one record, built once by the command line or the caller and handed
    whole to :func:`crater_infer.fit` (as its ``model``), :func:`crater_infer.compare` and
    :func:`crater_infer.write_report` (each of their ``models``, or a law's name and the
    keyword shortcuts), :func:`crater_infer.calibrate`, ``fit_many`` and ``design``; saved
    in a fit's file and restored from it (``FitResult.model``).

    ``law``: a law's name (``sh``, ``quarter``, ``spreading``, ... or one registered).
    ``likelihood``: the scatter of each measured size (``lognormal`` or ``student``).
    ``pool``: labels whose groups each get their own prefactor (``liquid``, ``grain``, a
    campaign column), or ``label:Obs`` for a measurement scale of one observable.
    ``eiv``: errors in variables (true heights and drop sizes latent). ``observables``:
    those fitted (None: every one the campaign measured). ``priors``: priors overriding
    the defaults, by parameter.

    Adding an option: a field here, its flag in ``cli/options.py`` and where
    ``build_problem`` reads it.
    """

    law: str = "sh"
    likelihood: str = "lognormal"
    pool: tuple[str, ...] = ()
    eiv: bool = False
    observables: tuple[str, ...] | None = None
    priors: dict | None = field(default=None, hash=False)

    def __post_init__(self):
        # sequences as tuples, so that two records of the same options are equal
        object.__setattr__(self, "pool", tuple(self.pool or ()))
        if self.observables is not None:
            object.__setattr__(self, "observables", tuple(self.observables))

    def but(self, **options) -> "Model":
        """This record with ``options`` (fields of :class:`Model`) changed; an unknown one
        is refused, naming those there are."""
        unknown = sorted(set(options) - set(MODEL_FIELDS))
        if unknown:
            raise TypeError(
                f"unknown model option {unknown[0]!r}; the options are {', '.join(MODEL_FIELDS)}"
            )
        return dataclasses.replace(self, **options)


MODEL_FIELDS = tuple(f.name for f in dataclasses.fields(Model))


def model_of(model: "Model | str | None" = None, **options) -> Model:
    """The record a function that fits uses: ``model`` (a record, a law's name, or None for
    the defaults) with the keyword shortcuts ``options`` (fields of :class:`Model`) that
    were given (None: the record's own) applied."""
    if isinstance(model, Model):
        record = model
    elif model is None:
        record = Model()
    elif isinstance(model, str):
        record = Model(law=model)
    else:
        raise TypeError(f"model must be a law's name or a Model record, not {model!r}")
    given = {k: v for k, v in options.items() if v is not None}
    return record.but(**given) if given else record


COMPARED = ("sh", "sh-derived", "quarter", "spreading", "power-e")  # compare's default laws
REPORTED = ("sh", "quarter", "spreading")  # the report's: the three the paper weighs
PLANNED = ("sh", "quarter")  # what design tells apart by default

CALIBRATION = Sampling(chains=2, draws=500)
"""How :func:`crater_infer.calibrate` fits each simulation by default (a smaller budget:
hundreds of fits)."""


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
