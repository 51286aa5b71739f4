"""What a fit's checks found, as records read by their kind, never by their words.

A :class:`Finding` is one thing a check found (its kind, the observable and the constant
it is about, the file row of a value, and the sentence a user reads); :class:`Diagnostics`
holds a fit's findings, split into failures and warnings, with the sampler's numbers. Both
are read by attribute; their JSON (``crater-infer fit --json``) gives a finding as its
sentence.
"""

from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import StrEnum


class Kind(StrEnum):
    """What a check found."""

    MODE = "mode"  # the posterior mode search did not converge
    DIVERGENCES = "divergences"
    ONE_CHAIN = "one chain"  # R-hat undefined
    R_HAT = "r_hat"
    ESS = "ess"
    BFMI = "e-bfmi"
    APPROXIMATION = "approximation"  # a fit by a method other than MCMC
    FAR_FROM_PRIOR = "far from its prior"  # a posterior mean prior sds from the prior's
    PRIOR_BOUND = "prior bound"  # a posterior piled against a prior's bound
    SENSITIVE_TO_BOTH = "sensitive to prior and likelihood"  # power-scaling, Diagnosis.CONFLICT
    PRIOR_DOMINATES = "prior dominates"
    WEAK_DATA = "weak data"
    UNIDENTIFIED = "unidentified"  # more constants than the observations identify
    TOO_FEW = "too few observations"  # fewer than an observable's constants: a failure
    NOT_FINITE = "not finite"  # a posterior whose draws or sd are not finite
    WILD_VALUE = "wild value"  # a value the law cannot explain (a typo?)
    TREND = "trend"  # residuals trending with an input: the law misses a dependence
    TREND_THROUGH_WILD = "trend through wild values"  # only through the wild values
    TREND_DRAGGED = "trend dragged"  # the wild values' pull can make the others trend
    ROBUST_ALTERNATIVE = "robust alternative"  # what the Student-t likelihood changes
    CAMPAIGN = "campaign"  # said of the campaign when it was read
    UNUSED_ERRORS = "unused errors"  # D_err, h_err given, no errors in variables


class Diagnosis(StrEnum):
    """The power-scaling diagnosis of a constant (its value the word ``fit --json`` and a
    fit's file write in ``sensitivity``, ArviZ's ``psense_summary``'s), and the kind of
    finding each one not ok is."""

    OK = "ok"
    CONFLICT = "prior-data conflict"  # moves with its prior and with its likelihood
    PRIOR_DOMINATES = "prior dominates"  # with its prior, not its likelihood
    WEAK_DATA = "weak data"  # with neither

    @property
    def kind(self) -> "Kind":
        return {
            Diagnosis.CONFLICT: Kind.SENSITIVE_TO_BOTH,
            Diagnosis.PRIOR_DOMINATES: Kind.PRIOR_DOMINATES,
            Diagnosis.WEAK_DATA: Kind.WEAK_DATA,
        }[self]


PRIOR_CHECKS = frozenset(
    {
        Kind.FAR_FROM_PRIOR,
        Kind.PRIOR_BOUND,
        Kind.SENSITIVE_TO_BOTH,
        Kind.PRIOR_DOMINATES,
        Kind.WEAK_DATA,
    }
)
"""The findings about a fit's priors: where the prior, not the data, decides a constant."""
DISAGREEMENTS = frozenset({Kind.FAR_FROM_PRIOR, Kind.PRIOR_BOUND, Kind.SENSITIVE_TO_BOTH})
"""The prior checks that say the prior and the data disagree."""
MISFITS = frozenset({Kind.WILD_VALUE, Kind.TREND, Kind.TREND_THROUGH_WILD, Kind.TREND_DRAGGED})
"""The findings of the residuals: values a law cannot explain, and trends."""


@dataclass(frozen=True)
class Finding:
    """One thing a check found; it reads (``str``, JSON) as its sentence."""

    kind: Kind
    text: str
    observable: str | None = None  # Dc, dc, Dg, morphology, Estar
    parameter: str | None = None  # the constant it is about
    row: int | None = None  # the file row of a value

    def __str__(self) -> str:
        return self.text

    def to_json(self) -> str:
        return self.text


def texts(findings: Iterable) -> list[str]:
    """The sentences of findings (a string is its own)."""
    return [str(f) for f in findings]


@dataclass
class Diagnostics:
    """What a fit's checks found: ``failures`` (the fit fails its checks, ``fit`` exits 3)
    and ``warnings``, every one of them in ``findings`` (the failures first), with the
    sampler's numbers. :meth:`to_dict` is ``fit --json``'s ``diagnostics``, whose
    ``warnings`` key holds the sentences of ``findings`` (its name kept for scripts)."""

    failures: list[Finding] = field(default_factory=list)
    warnings: list[Finding] = field(default_factory=list)
    divergences: int = 0
    max_r_hat: float = float("nan")
    min_ess_bulk: float = float("nan")
    max_mcse_over_sd: float = float("nan")
    sensitivity: dict = field(default_factory=dict)  # power-scaling, per constant
    bfmi_min: float | None = None  # MCMC only
    mean_leapfrog_steps: float | None = None

    @property
    def ok(self) -> bool:
        """Whether the fit passed its checks."""
        return not self.failures

    @property
    def findings(self) -> list[Finding]:
        """Every finding, the failures first."""
        return [*self.failures, *self.warnings]

    def sentences(self) -> list[str]:
        """What every finding says, the failures first (``fit --json``'s ``warnings``)."""
        return texts(self.findings)

    def of(self, kinds) -> list[Finding]:
        """The findings of these kinds (a kind, or a set of them)."""
        kinds = {kinds} if isinstance(kinds, Kind) else kinds
        return [f for f in self.findings if f.kind in kinds]

    def add(self, findings: Iterable[Finding]) -> None:
        """Add warnings."""
        self.warnings.extend(findings)

    def to_dict(self) -> dict:
        """The JSON object (findings as their sentences, the keys in their order)."""
        out = {
            "ok": self.ok,
            "failures": texts(self.failures),
            "divergences": self.divergences,
            "max_r_hat": self.max_r_hat,
            "min_ess_bulk": self.min_ess_bulk,
            "max_mcse_over_sd": self.max_mcse_over_sd,
            "warnings": self.sentences(),
            "sensitivity": self.sensitivity,
        }
        for key in ("bfmi_min", "mean_leapfrog_steps"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out
