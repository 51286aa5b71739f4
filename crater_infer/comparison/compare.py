"""Compare crater laws on one campaign: PSIS-LOO, leave-one-group-out, stacking, evidence.

Every model is fitted to the same observations, on the same response scale (each
positive observable on its own scale, D_c in metres, so a log-normal law's Jacobian is
inside its likelihood). Fits whose observations differ are refused.
"""

import json
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import arviz_stats
import numpy as np
import xarray as xr

from .. import physics as ph
from ..base.atomic import jsonable, write_result
from ..base.numbers import number
from ..base.options import DEFAULTS, METHOD, observables_option, option
from ..campaign import load_campaign
from ..errors import InputError
from ..inference import fit, laplace_log_evidence
from ..inference.diagnostics import misfit_checks
from ..inference.samplers import METHODS
from .evidence import log_evidence
from .logo import group_labels, logo
from .loo import NEGLIGIBLE, loo_with_refits
from .verdict import verdict

PRIOR_CHECKS = ("prior sensitivity of", "prior-data conflict for", "the posterior of")
"""How the fit's warnings about its priors begin (power-scaling sensitivity, a posterior
far from its prior, a posterior piled against a prior bound)."""
DEFAULT_MODELS = ph.laws.COMPARED
CRITERIA = ("loo", "logo", "evidence")
GROUPS = ("liquid", "grain", "run")


class ComparisonError(InputError):
    """Fits that cannot be compared (different observations, scales or campaigns)."""


@dataclass
class ModelRow(Mapping):
    """One model's row of a comparison. It reads as a mapping too (``row["elpd_loo"]``,
    ``row.get("log_evidence")``, ``dict(row)``: the object of ``compare --json``), holding
    the keys of what was computed: the criteria not asked for are absent."""

    model: str
    elpd_loo: float  # PSIS-LOO, refit-corrected (nats)
    se: float
    pareto_k_max: float
    n_high_k: int
    n_refit: int
    n_bounded: int
    per_observable: dict  # block: {"elpd_loo", "se"}
    fit_warnings: list
    fit_ok: bool  # the fit passed its diagnostics
    misfits: list  # where the law's residuals trend with an input
    prior_checks: list  # where the prior, not the data, decides a constant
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

    def _keys(self):
        return [k for k in self.__dataclass_fields__ if getattr(self, k) is not None]

    def __getitem__(self, key):
        if key not in self.__dataclass_fields__ or getattr(self, key) is None:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self._keys())

    def __len__(self):
        return len(self._keys())

    def set(self, values: dict) -> None:
        """Fill in what a criterion computed (its keys are fields)."""
        for key, value in values.items():
            if key not in self.__dataclass_fields__:
                raise KeyError(f"a comparison row has no {key!r}")
            setattr(self, key, value)


def _value(x) -> float:
    return math.nan if x is None else float(x)


@dataclass(frozen=True)
class BayesFactor(Mapping):
    """The Bayes factor of the best law against another, from their log evidences: it
    reads as the mapping of ``compare --json``'s ``bayes_factors["best/other"]``
    (``log_bf``, ``err``, ``reliable``, ``method``)."""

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

    def __getitem__(self, key):
        if key not in self.KEYS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return iter(self.KEYS)

    def __len__(self):
        return len(self.KEYS)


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

    def to_dict(self) -> dict:
        """The JSON object of ``crater-infer compare --json``."""
        return {
            "observables": self.observables,
            "models": [dict(m) for m in self.models],
            "bayes_factors": {k: dict(v) for k, v in self.bayes_factors.items()},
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

            def g(k, fmt):
                return number(m.get(k), fmt)

            lines.append(
                f"{m['model']:<18}{g('elpd_loo', '.1f'):>10}{g('se', '.1f'):>8}"
                f"{g('elpd_diff', '.1f'):>9}{g('dse', '.1f'):>8}{g('weight', '.2f'):>8}"
                f"{g('pareto_k_max', '.2f'):>7}{g('elpd_logo', '.1f'):>10}"
                f"{g('log_evidence', '.1f'):>11}{g('log_evidence_err', '.2f'):>6}"
            )
        missing = [
            name
            for name, key in (("logo", "elpd_logo"), ("log Z", "log_evidence"))
            if all(m.get(key) is None for m in self.models)
        ]
        if missing:  # a criterion not asked for: its column says "-", and why
            lines.append(
                f"({' and '.join(missing)}: not computed; ask for them with "
                f"{option('criteria', 'loo,logo,evidence')})"
            )
        lines += self.notes
        lines.append(self.verdict)
        if "every law compared misfits" in self.verdict:  # said first, too
            lines.insert(0, "WARNING: every law compared misfits these data (see the verdict)")
        return "\n".join(lines)


def check_comparable(fits: dict) -> None:
    """Refuse fits of different observations, campaigns or response scales."""
    prints = {n: f.datatree.attrs["observations_fingerprint"] for n, f in fits.items()}
    if len(set(prints.values())) > 1:
        raise ComparisonError(
            "these fits used different observations ("
            + ", ".join(f"{n}: {p}" for n, p in prints.items())
            + "); fit every model to the same "
            "campaign and observables before comparing"
        )
    blocks = {n: tuple(f.spec.blocks) for n, f in fits.items()}
    if len(set(blocks.values())) > 1:
        raise ComparisonError(
            f"these fits used different observables ({blocks}); compare "
            "models on the same observables"
        )


def named_fits(fits) -> dict:
    """Fits by name: a dict as given, a list by each fit's law."""
    if isinstance(fits, dict):
        return dict(fits)
    names = [f.spec.law for f in fits]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"two fits of {', '.join(twice)}; pass a dict name -> fit to compare them")
    return dict(zip(names, fits))


def compare(  # noqa: C901, PLR0915 (a listed exception)
    campaign=None,
    models=DEFAULT_MODELS,
    *,
    criteria=("loo", "evidence"),
    group=None,
    fits=None,
    seed=0,
    chains=DEFAULTS.chains,
    draws=DEFAULTS.draws,
    warmup=DEFAULTS.warmup,
    mcse=DEFAULTS.mcse,
    method=METHOD,
    observables=None,
    priors=None,
    progress=False,
    blocks=None,
    likelihood="lognormal",
) -> Comparison:
    """Compare crater laws on a campaign, or compare fits already made.

    ``campaign`` is a campaign (a path or a loaded Dataset), whose every model in
    ``models`` is fitted; or a list of fits (from :func:`fit`, or :func:`load_fit` of
    files written by ``crater-infer fit --out``), or a dict name -> fit, which are
    compared as they are (``fits=`` takes the same). It then computes PSIS-LOO (with
    exact refits of high Pareto-k observations), stacking and pseudo-BMA weights,
    optionally leave-one-``group``-out elpd (``logo``) and bridge-sampling evidence with
    Bayes factors against the best model (``evidence``). ``observables`` compares on those
    only (e.g. ``("Dc",)``; ``blocks``, the option's former name, is accepted too);
    ``likelihood`` (``lognormal`` or ``student``) is every fitted model's.
    """
    t0 = time.perf_counter()
    observables_given = observables_option(observables, blocks)
    bad = [c for c in criteria if c not in CRITERIA]
    if bad:
        raise InputError(f"unknown criterion {bad[0]!r}; use loo, logo, evidence")
    if group is not None and "logo" not in criteria:
        criteria = (*criteria, "logo")
    if "logo" in criteria and group is None:
        group = "liquid"
    if group is not None and group not in GROUPS:
        raise InputError(f"cannot leave out by {group!r}; use liquid, grain or run")
    if fits is None and isinstance(campaign, (list, tuple, dict)):
        campaign, fits = None, campaign
    if fits is not None:
        fits = named_fits(fits)
    else:
        if campaign is None:
            raise InputError("give a campaign to fit the models to, or the fits to compare")
        if len(set(models)) != len(models) or not models:
            raise InputError("name each model once, e.g. --models sh,quarter,spreading")
        ds = campaign if isinstance(campaign, xr.Dataset) else load_campaign(campaign)
        fits = {
            m: fit(
                ds,
                m,
                method=method,
                chains=chains,
                draws=draws,
                warmup=warmup,
                mcse=mcse,
                seed=seed,
                observables=observables_given,
                priors=(priors or {}).get(m),
                progress=progress,
                likelihood=likelihood,
            )
            for m in models
        }
    check_comparable(fits)
    first = next(iter(fits.values()))
    observables = list(first.spec.blocks)

    rows, loos, notes = {}, {}, []
    methods = {name: f.method for name, f in fits.items()}
    if len(set(methods.values())) > 1:
        notes.append(
            "the fits were made by different methods ("
            + ", ".join(f"{n}: {m}" for n, m in methods.items())
            + "): their elpd differ by the approximations too; fit every model by one method"
        )
    for name, f in fits.items():
        res = loo_with_refits(f, seed=seed)
        loos[name] = res
        row = ModelRow(
            model=name,
            elpd_loo=res.elpd_loo,
            se=res.se,
            pareto_k_max=res.pareto_k_max,
            n_high_k=res.n_high_k,
            n_refit=res.n_refit,
            n_bounded=res.n_bounded,
            per_observable=res.per_observable,
            fit_warnings=f.diagnostics["warnings"] if METHODS[f.method].mcmc else [],
            fit_ok=bool(f.diagnostics.get("ok", True)),
            misfits=misfit_checks(f.datatree, f.spec.blocks),
            prior_checks=[w for w in f.diagnostics["warnings"] if w.startswith(PRIOR_CHECKS)],
        )
        if not row.fit_ok:
            notes.append(
                f"{name}: FIT FAILED its diagnostics ({f.diagnostics['failures'][0]}); "
                "ranked last and left out of the verdict"
            )
        if res.refit_error:
            notes.append(f"{name}: no exact refits ({res.refit_error})")
        if res.n_high_k:
            rest = res.n_high_k - res.n_bounded - res.n_refit
            notes.append(
                f"{name}: {res.n_high_k} observation(s) with Pareto k > {res.good_k:.2f}; "
                + (
                    f"{res.n_bounded} need no refit (log likelihood within "
                    f"{NEGLIGIBLE} nats over the draws, which bounds their error), "
                    if res.n_bounded
                    else ""
                )
                + f"{res.n_refit} handled by exact refits"
                + (f", {rest} left as PSIS estimates (elpd_loo less reliable)" if rest else "")
            )
        if "logo" in criteria:
            row.set(logo(f, group, seed))
            row.logo_group = group
        if "evidence" in criteria:
            if not METHODS[f.method].bridge_evidence:
                # no bridge estimate without NUTS draws: the Laplace one, with no error
                row.set(
                    {
                        "log_evidence": laplace_log_evidence(f.ensure_problem().mode),
                        "log_evidence_err": float("nan"),
                        "evidence_reliable": False,
                        "evidence_method": "laplace",
                    }
                )
            else:
                row.set({**log_evidence(f, seed), "evidence_method": "bridge"})
        rows[name] = row

    # elpd differences with their standard errors, from the pointwise values; a model
    # whose fit failed is ranked after every sound one, so no verdict rests on it
    order = sorted(rows, key=lambda n: (not rows[n].fit_ok, -rows[n].elpd_loo))
    best = order[0]
    for name in order:
        d = loos[best].elpd_i - loos[name].elpd_i
        rows[name].elpd_diff = -float(d.sum())
        rows[name].dse = float(math.sqrt(d.size * np.var(d)))
    for key in ("liquid", "grain"):
        try:
            labels = observation_labels(fits[best], key)
        except InputError:  # an old file whose campaign is gone: no per-group differences
            continue
        for name in order:
            by_group = _differences(loos[name].elpd_i - loos[best].elpd_i, labels)
            setattr(rows[name], f"by_{key}", by_group)
    weights = model_weights({n: loos[n] for n in order})
    notes += weights.get("notes", [])
    for name in order:
        rows[name].weight = weights["stacking"][name]
        rows[name].weight_pseudo_bma = weights["pseudo_bma"][name]
    bayes_factors = {}
    if "evidence" in criteria:
        for name in order[1:]:
            factor = BayesFactor.of(rows[best], rows[name])
            bayes_factors[factor.key] = factor
    ranked = [rows[n] for n in order]
    text = verdict([r for r in ranked if r.fit_ok], bayes_factors, observables)
    failed = [r.model for r in ranked if not r.fit_ok]
    if failed:
        text += (
            f" Not judged: {', '.join(failed)}, whose fit failed its diagnostics; "
            f"refit (more warmup and draws, {option('target_accept', 0.95)}) before ranking it."
        )
    return Comparison(
        observables, ranked, bayes_factors, best, text, fits, time.perf_counter() - t0, notes
    )


def observation_labels(result, group: str) -> np.ndarray:
    """The ``group`` (liquid or grain) of every observation, blocks side by side as in LOO."""
    const = result.datatree["constant_data"]
    if "Estar" in result.spec.blocks and f"Estar_{group}" not in const:
        labels = group_labels(result, group)  # a file written before transitions were labelled
        return np.concatenate([labels[b] for b in result.spec.blocks])
    parts = []
    for b in result.spec.blocks:
        if b == "Estar":
            parts.append(const[f"Estar_{group}"].values.astype(str))
        else:
            idx = np.asarray(const[f"{b}_impact"].values, dtype=int)
            parts.append(const[f"impact_{group}"].values.astype(str)[idx])
    return np.concatenate(parts)


def _differences(d: np.ndarray, labels: np.ndarray) -> dict:
    """Sum of pointwise elpd differences per label, with its standard error."""
    out = {}
    for name in sorted(set(labels.tolist())):
        part = d[labels == name]
        out[name] = {
            "elpd_diff": float(part.sum()),
            "dse": float(math.sqrt(part.size * np.var(part))),
            "n": int(part.size),
        }
    return out


def model_weights(loos: dict) -> dict:
    """Stacking and pseudo-BMA weights (ArviZ) from each model's :class:`~.loo.Loo` (its
    refit-corrected pointwise elpd)."""
    out: dict = {}
    for method, key in (("stacking", "stacking"), ("BB-pseudo-BMA", "pseudo_bma")):
        data = {name: res.elpd_data() for name, res in loos.items()}
        if len(data) == 1:
            out[key] = {n: 1.0 for n in data}
            continue
        with warnings.catch_warnings(record=True) as caught:
            # the optimiser of the weights warns where one model takes all the weight
            # (a weight at its bound of 0 or 1); the weights are still right
            warnings.simplefilter("always", RuntimeWarning)
            table = arviz_stats.compare(data, method=method)
        if any(issubclass(w.category, RuntimeWarning) for w in caught):
            out.setdefault("notes", []).append(
                f"{method} weights: the optimiser met weights at their bounds (0 or 1), "
                "as when one model dominates; NumPy's warnings about it were silenced"
            )
        out[key] = {n: float(table.loc[n, "weight"]) for n in data}
    return out


def save_comparison(comparison: Comparison, folder, force=False, inputs=()) -> Path:
    """Write comparison.json and every fit's DataTree into ``folder``, atomically."""

    def write(tmp):
        (tmp / "comparison.json").write_text(json.dumps(jsonable(comparison.to_dict()), indent=2))
        for name, f in comparison.fits.items():
            f.datatree.to_netcdf(tmp / f"fit-{name}.nc")

    return write_result(folder, write, force=force, directory=True, inputs=inputs)
