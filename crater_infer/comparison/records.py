"""The records of a comparison: one row per model, the Bayes factors, the whole result.

Each is read by attribute (``row.elpd_loo``, ``bf.log_bf``); its ``to_dict()`` is the JSON
object ``crater-infer compare --json`` writes (the fits' findings as their sentences).
"""

import math
from dataclasses import dataclass, field

from ..base.numbers import number
from ..base.options import option
from ..inference.findings import Finding, texts
from .verdict import law_misfits


@dataclass
class ModelRow:
    """One model's row of a comparison; the criteria not asked for are None (and absent
    from :meth:`to_dict`, the object of ``compare --json``)."""

    model: str
    elpd_loo: float  # PSIS-LOO, refit-corrected (nats)
    se: float
    pareto_k_max: float
    n_high_k: int
    n_refit: int
    n_bounded: int
    per_observable: dict  # block: {"elpd_loo", "se"}
    fit_warnings: list[Finding]  # an MCMC fit's findings (an approximation's are its own)
    fit_ok: bool  # the fit passed its diagnostics
    misfits: list[Finding]  # values the law cannot explain, its residuals' trends
    prior_checks: list[Finding]  # where the prior, not the data, decides a constant
    elpd_diff: float | None = None  # against the best model, with its standard error
    dse: float | None = None
    by_liquid: dict | None = None  # the differences per liquid and per bed
    by_grain: dict | None = None
    weight: float | None = None  # stacking
    weight_pseudo_bma: float | None = None
    elpd_logo: float | None = None  # leave one group out
    logo_se: float | None = None
    per_group: dict | None = None
    logo_group: str | None = None
    log_evidence: float | None = None  # bridge sampling (or Laplace)
    log_evidence_err: float | None = None
    log_evidence_laplace: float | None = None
    evidence_reliable: bool | None = None
    evidence_method: str | None = None

    FINDINGS = ("fit_warnings", "misfits", "prior_checks")

    def to_dict(self) -> dict:
        """The JSON object: what was computed, the findings as their sentences."""
        out = {}
        for key in self.__dataclass_fields__:
            value = getattr(self, key)
            if value is not None:
                out[key] = texts(value) if key in self.FINDINGS else value
        return out

    def set(self, values: dict) -> None:
        """Fill in what a criterion computed (its keys are fields)."""
        for key, value in values.items():
            if key not in self.__dataclass_fields__:
                raise KeyError(f"a comparison row has no {key!r}")
            setattr(self, key, value)


def _k_missing(m) -> str:
    """What the k_max column says where it has no number: "inf" where PSIS could fit no
    observation's tail, "-" where the law was not scored."""
    k = m.pareto_k_max
    return "inf" if isinstance(k, float) and math.isinf(k) else "-"


def _value(x) -> float:
    return math.nan if x is None else float(x)


@dataclass(frozen=True)
class BayesFactor:
    """The Bayes factor of the best law against another, from their log evidences; its
    :meth:`to_dict` is ``compare --json``'s ``bayes_factors["best/other"]`` (``log_bf``,
    ``err``, ``reliable``, ``method``)."""

    best: str
    other: str
    log_bf: float
    err: float  # nan where an evidence has no error estimate (the Laplace one)
    reliable: bool
    method: str  # "bridge", or "laplace" where either evidence is the Laplace one

    KEYS = ("log_bf", "err", "reliable", "method")

    @classmethod
    def of(cls, a: "ModelRow", b: "ModelRow") -> "BayesFactor":
        laplace = "laplace" in (a.evidence_method, b.evidence_method)
        return cls(
            a.model,
            b.model,
            _value(a.log_evidence) - _value(b.log_evidence),
            math.hypot(_value(a.log_evidence_err), _value(b.log_evidence_err)),
            bool(a.evidence_reliable and b.evidence_reliable),
            "laplace" if laplace else "bridge",
        )

    @property
    def key(self) -> str:
        return f"{self.best}/{self.other}"

    def to_dict(self) -> dict:
        """The JSON object."""
        return {key: getattr(self, key) for key in self.KEYS}


@dataclass
class Comparison:
    """The result of :func:`compare`."""

    observables: list
    models: list  # one ModelRow per model, ranked
    bayes_factors: dict
    best: str
    verdict: str
    fits: dict = field(repr=False, default_factory=dict)
    runtime_s: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def every_law_misfits(self) -> bool:
        """Whether every soundly fitted law misfits (said first, in the verdict and table)."""
        sound = [m for m in self.models if m.fit_ok]
        return bool(sound) and all(law_misfits(m) for m in sound)

    def to_dict(self) -> dict:
        """The JSON object of ``crater-infer compare --json``."""
        return {
            "observables": self.observables,
            "models": [m.to_dict() for m in self.models],
            "bayes_factors": {k: v.to_dict() for k, v in self.bayes_factors.items()},
            "best": self.best,
            "verdict": self.verdict,
            "notes": self.notes,
            "runtime_s": self.runtime_s,
        }

    def table(self) -> str:
        """A readable ranking."""
        lines = [
            f"{'model':<18}{'elpd_loo':>10}{'se':>8}{'diff':>9}{'dse':>8}{'weight':>8}"
            f"{'k_max':>7}{'logo':>10}{'log Z':>11}{'err':>6}"
        ]
        for m in self.models:
            lines.append(
                f"{m.model:<18}{number(m.elpd_loo, '.1f'):>10}{number(m.se, '.1f'):>8}"
                f"{number(m.elpd_diff, '.1f'):>9}{number(m.dse, '.1f'):>8}"
                f"{number(m.weight, '.2f'):>8}"
                f"{number(m.pareto_k_max, '.2f', missing=_k_missing(m)):>7}"
                f"{number(m.elpd_logo, '.1f'):>10}"
                f"{number(m.log_evidence, '.1f'):>11}{number(m.log_evidence_err, '.2f'):>6}"
            )
        missing = [
            name
            for name, key in (("logo", "elpd_logo"), ("log Z", "log_evidence"))
            if all(getattr(m, key) is None for m in self.models)
        ]
        if missing:  # a criterion not asked for: its column says "-", and why
            lines.append(
                f"({' and '.join(missing)}: not computed; ask for them with "
                f"{option('criteria', 'loo,logo,evidence')})"
            )
        lines += self.notes
        lines.append(self.verdict)
        if self.every_law_misfits:  # said first, too
            lines.insert(0, "WARNING: every law compared misfits these data (see the verdict)")
        return "\n".join(lines)
