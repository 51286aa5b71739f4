"""Compare crater laws on one campaign: PSIS-LOO, leave-one-group-out, stacking, evidence.

Every model is fitted to the same observations, on the same response scale (each
positive observable on its own scale, D_c in metres, so a log-normal law's Jacobian is
inside its likelihood). Fits whose observations differ are refused.
"""

import json
import math
import time
import warnings
from pathlib import Path

import arviz_stats
import numpy as np
import xarray as xr

from ..base.atomic import jsonable, write_result
from ..base.netcdf import to_netcdf
from ..base.options import COMPARED, GROUPS, Model, Sampling, model_of, option, sampling_of
from ..campaign import load_campaign
from ..errors import InputError
from ..inference import fit, laplace_log_evidence
from ..inference.diagnostics import misfit_checks
from ..inference.findings import PRIOR_CHECKS
from ..inference.fit import compile_ahead
from ..inference.samplers import METHODS
from .evidence import log_evidence
from .logo import group_labels, logo
from .loo import NEGLIGIBLE, Loo, loo_with_refits
from .records import BayesFactor, Comparison, ModelRow
from .verdict import verdict

DEFAULT_MODELS = COMPARED
CRITERIA = ("loo", "logo", "evidence")


class ComparisonError(InputError):
    """Fits that cannot be compared (different observations, scales or campaigns)."""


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
    observables = {n: tuple(f.spec.observables) for n, f in fits.items()}
    if len(set(observables.values())) > 1:
        raise ComparisonError(
            f"these fits used different observables ({observables}); compare "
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


def compare(
    campaign=None,
    models=DEFAULT_MODELS,
    *,
    criteria=("loo", "evidence"),
    group=None,
    fits=None,
    sampling: Sampling | None = None,
    observables=None,
    priors=None,
    likelihood=None,
    pool=None,
    **options,
) -> Comparison:
    """Compare crater laws on a campaign, or compare fits already made.

    ``campaign`` is a campaign (a path or a loaded Dataset), whose every model in
    ``models`` (laws' names, or :class:`~crater_infer.base.options.Model` records) is
    fitted; or a list of fits (from :func:`fit`, or :func:`load_fit` of
    files written by ``crater-infer fit --out``), or a dict name -> fit, which are
    compared as they are (``fits=`` takes the same). It then computes PSIS-LOO (with
    exact refits of high Pareto-k observations), stacking and pseudo-BMA weights,
    optionally leave-one-``group``-out elpd (``logo``) and bridge-sampling evidence with
    Bayes factors against the best model (``evidence``). ``observables`` compares on those
    only (e.g. ``("Dc",)``);
    ``likelihood`` (``lognormal`` or ``student``), ``pool`` (as :func:`crater_infer.fit`
    takes it: a label pools the prefactor, ``label:Obs`` a measurement scale), given,
    replace each model's own (``priors`` maps a law's name to its priors), and
    ``sampling`` (a :class:`~crater_infer.base.options.Sampling` record, or its fields as
    keyword ``options``: ``method``, ``chains``, ``draws``, ``target_accept``, ``seed``...)
    are every fitted model's; ``seed`` also seeds the exact refits and the evidence.

    In four steps: the fits (:func:`fit_models`), each scored (:func:`score`: its
    :class:`ModelRow`), the rows ranked (:func:`rank`: differences, weights), and the Bayes
    factors of the best against the others (:func:`bayes_factors`); then the verdict.
    """
    t0 = time.perf_counter()
    sampling = sampling_of(sampling, **options)
    seed = sampling.seed
    criteria, group = _criteria(criteria, group)
    if fits is None and isinstance(campaign, (list, tuple, dict)):
        campaign, fits = None, campaign
    if fits is not None:
        fits = named_fits(fits)
    else:
        fits = fit_models(
            campaign,
            models,
            sampling=sampling,
            observables=observables,
            priors=priors,
            likelihood=likelihood,
            pool=pool,
        )
    check_comparable(fits)
    observables = list(next(iter(fits.values())).spec.observables)
    notes = _method_notes(fits)
    rows, loos = {}, {}
    for name, f in fits.items():
        rows[name], loos[name], said = score(name, f, criteria, group, seed)
        notes += said
    ranked, weight_notes = rank(rows, loos, fits)
    notes += weight_notes
    factors = bayes_factors(ranked) if "evidence" in criteria else {}
    sound = [r for r in ranked if r.fit_ok]
    robust = all(f.spec.likelihood == "student" for f in fits.values())
    text = verdict(sound, factors, observables, robust=robust)
    failed = [r.model for r in ranked if not r.fit_ok]
    if failed:
        text += (
            f" Not judged: {', '.join(failed)}, whose fit failed its diagnostics; "
            f"refit (more warmup and draws, {option('target_accept', 0.95)}) before ranking it."
        )
    return Comparison(
        observables,
        ranked,
        factors,
        ranked[0].model,
        text,
        fits,
        time.perf_counter() - t0,
        notes,
    )


def _criteria(criteria, group) -> tuple[tuple, str | None]:
    """The criteria and the group left out, checked (a group asks for ``logo``)."""
    bad = [c for c in criteria if c not in CRITERIA]
    if bad:
        raise InputError(f"unknown criterion {bad[0]!r}; use loo, logo, evidence")
    criteria = tuple(criteria)
    if group is not None and "logo" not in criteria:
        criteria = (*criteria, "logo")
    if "logo" in criteria and group is None:
        group = "liquid"
    if group is not None and group not in GROUPS:
        raise InputError(f"cannot leave out by {group!r}; use liquid, grain or run")
    return criteria, group


def fit_models(
    campaign, models, *, sampling=None, priors=None, likelihood=None, pool=None, observables=None
) -> dict:
    """Fit every model in ``models`` (laws' names or :class:`Model` records) to
    ``campaign`` (a path or a loaded Dataset), each by the ``sampling`` record; the
    shortcuts given replace each record's field (``priors`` maps a law to its own)."""
    if campaign is None:
        raise InputError("give a campaign to fit the models to, or the fits to compare")
    records = [
        model_of(
            m,
            likelihood=likelihood,
            pool=pool,
            observables=observables,
            priors=(priors or {}).get(m.law if isinstance(m, Model) else m),
        )
        for m in models
    ]
    names = [r.law for r in records]
    if len(set(names)) != len(names) or not names:
        raise InputError("name each model once, e.g. --models sh,quarter,spreading")
    ds = campaign if isinstance(campaign, xr.Dataset) else load_campaign(campaign)
    for r in records:  # every law's programs compiling while the first laws are fitted
        compile_ahead(ds, r, sampling=sampling)
    return {r.law: fit(ds, r, sampling=sampling) for r in records}


def _method_notes(fits: dict) -> list[str]:
    methods = {name: f.method for name, f in fits.items()}
    if len(set(methods.values())) <= 1:
        return []
    return [
        "the fits were made by different methods ("
        + ", ".join(f"{n}: {m}" for n, m in methods.items())
        + "): their elpd differ by the approximations too; fit every model by one method"
    ]


def score(name: str, f, criteria, group, seed) -> tuple[ModelRow, "Loo", list[str]]:
    """One fit's row: PSIS-LOO with exact refits, its findings, and the criteria asked for
    (leave-one-group-out, the evidence); with its LOO and the notes it gives."""
    res = loo_with_refits(f, seed=seed)
    d = f.diagnostics
    row = ModelRow(
        model=name,
        elpd_loo=res.elpd_loo,
        se=res.se,
        pareto_k_max=res.pareto_k_max,
        n_high_k=res.n_high_k,
        n_refit=res.n_refit,
        n_bounded=res.n_bounded,
        per_observable=res.per_observable,
        fit_warnings=d.findings if METHODS[f.method].mcmc else [],
        fit_ok=d.ok,
        misfits=misfit_checks(f.datatree, f.spec.observables),
        prior_checks=d.of(PRIOR_CHECKS),
    )
    if "logo" in criteria:
        row.set(logo(f, group, seed))
        row.logo_group = group
    if "evidence" in criteria:
        row.set(_evidence(f, seed))
    return row, res, _loo_notes(name, f, res)


def _evidence(f, seed) -> dict:
    """The log evidence of a fit: by bridge sampling of its draws, or without MCMC draws the
    Laplace one (with no error estimate)."""
    if METHODS[f.method].bridge_evidence:
        return {**log_evidence(f, seed), "evidence_method": "bridge"}
    return {
        "log_evidence": laplace_log_evidence(f.ensure_problem().mode),
        "log_evidence_err": float("nan"),
        "evidence_reliable": False,
        "evidence_method": "laplace",
    }


def _loo_notes(name, f, res) -> list[str]:
    """What a reader of the ranking should know of a fit's row: a failed fit, refits."""
    notes = []
    if not f.diagnostics.ok:
        notes.append(
            f"{name}: FIT FAILED its diagnostics ({f.diagnostics.failures[0]}); "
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
    return notes


def rank(rows: dict, loos: dict, fits: dict) -> tuple[list[ModelRow], list[str]]:
    """The rows ranked by elpd_loo, each with its difference from the best (and its
    standard error, from the pointwise values; per liquid and per bed too) and its stacking
    and pseudo-BMA weights; with the weights' notes. A model whose fit failed is ranked
    after every sound one and given no weight, so neither a verdict nor a stacked
    prediction rests on it."""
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
    sound = [n for n in order if rows[n].fit_ok] or order  # a failed fit is given no weight
    weights = model_weights({n: loos[n] for n in sound})
    notes = list(weights.get("notes", []))
    if len(sound) < len(order):
        left = [n for n in order if n not in sound]
        notes.append(
            f"{', '.join(left)}: no stacking or pseudo-BMA weight, the fit having failed its "
            "diagnostics; the weights are those of the sound fits"
        )
    for name in order:
        rows[name].weight = weights["stacking"].get(name, 0.0)
        rows[name].weight_pseudo_bma = weights["pseudo_bma"].get(name, 0.0)
    return [rows[n] for n in order], notes


def bayes_factors(ranked: list[ModelRow]) -> dict[str, BayesFactor]:
    """The Bayes factor of the best (first) model against each other one, by key ``a/b``."""
    factors = (BayesFactor.of(ranked[0], row) for row in ranked[1:])
    return {factor.key: factor for factor in factors}


def observation_labels(result, group: str) -> np.ndarray:
    """The ``group`` (liquid or grain) of every observation, blocks side by side as in LOO."""
    const = result.datatree["constant_data"]
    if "Estar" in result.spec.observables and f"Estar_{group}" not in const:
        labels = group_labels(result, group)  # a file written before transitions were labelled
        return np.concatenate([labels[b] for b in result.spec.observables])
    parts = []
    for b in result.spec.observables:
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
            to_netcdf(f.datatree, tmp / f"fit-{name}.nc")

    return write_result(folder, write, force=force, directory=True, inputs=inputs)
