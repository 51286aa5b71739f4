"""Prediction stacked over laws: the mixture of several fits' predictives of one campaign."""

import math

import jax
import numpy as np

from .. import physics as ph
from ..errors import InputError
from ..inference.prediction import (
    DRAWS,
    Prediction,
    check_level,
    draws_dataset,
    new_impacts,
    prediction_notes,
    sample_sizes,
    summarise_draws,
)
from .compare import check_comparable, model_weights, named_fits
from .loo import Loo, joint_log_likelihood, psis_loo


def stacking_weights(fits: dict) -> dict:
    """The stacking weights (Yao et al. 2018, ArviZ) of fits of one campaign, from their
    PSIS-LOO pointwise elpd (no exact refits: ``crater-infer compare`` gives those)."""
    loos = {}
    for name, fit in fits.items():
        ll = {b: np.asarray(fit.datatree["log_likelihood"][b].values) for b in fit.spec.blocks}
        loo, elpd_i, _ = psis_loo(joint_log_likelihood(ll, fit.spec.blocks))
        loos[name] = Loo(elpd_i, loo)
    return model_weights(loos)["stacking"]


def _check_weights(weights, names) -> dict:
    unknown = sorted(set(weights) - set(names))
    if unknown:
        raise InputError(
            f"weights name {unknown[0]!r}, which is none of the fits ({', '.join(names)})"
        )
    w = {n: float(weights.get(n, 0.0)) for n in names}
    if any(not (math.isfinite(v) and v >= 0) for v in w.values()) or sum(w.values()) <= 0:
        raise InputError(f"weights must be non-negative numbers, not all zero (got {weights})")
    total = sum(w.values())
    return {n: v / total for n, v in w.items()}


def _shares(weights: dict, n: int) -> dict:
    """``n`` samples split by ``weights`` (largest remainders), every share an integer."""
    raw = {k: w * n for k, w in weights.items()}
    share = {k: int(math.floor(v)) for k, v in raw.items()}
    for k in sorted(raw, key=lambda k: raw[k] - share[k], reverse=True)[: n - sum(share.values())]:
        share[k] += 1
    return share


def predict(fits, impacts, weights=None, level=0.94, *, draws=DRAWS, seed=0) -> Prediction:
    """The posterior predictive at new ``impacts``, stacked over several fits of one campaign.

    ``fits``: fits (:class:`crater_infer.FitResult`, or paths of saved fits) as a list
    (named by their laws) or a dict name -> fit; one fit gives its own predictive.
    ``weights``: name -> weight (normalised here); by default the stacking weights of
    the fits' PSIS-LOO comparison. The mixture holds ``draws`` samples, each law's share
    in proportion to its weight; ``p_above_Estar`` is the weighted mean of the laws'.
    Fits of different campaigns (or of different observables) are refused.
    """
    from ..inference import load_fit

    level = check_level(level)
    if not (isinstance(draws, int) and draws >= 10):
        raise InputError(f"draws must be a whole number of at least 10 (got {draws!r})")
    if not isinstance(fits, dict):
        fits = [load_fit(f) if not hasattr(f, "datatree") else f for f in fits]
    if not fits:
        raise InputError("predict needs at least one fit")
    fits = named_fits(fits)
    fits = {n: load_fit(f) if not hasattr(f, "datatree") else f for n, f in fits.items()}
    try:
        check_comparable(fits)
    except InputError as err:
        raise InputError(f"these fits cannot be stacked: {err}") from None
    if weights is None:
        weights = stacking_weights(fits) if len(fits) > 1 else {n: 1.0 for n in fits}
    weights = _check_weights(weights, list(fits))
    ds = new_impacts(impacts)
    key = jax.random.PRNGKey(seed)
    parts, models, p_above, jammed = [], [], 0.0, True
    for name, n in _shares(weights, draws).items():
        key, k = jax.random.split(key)
        if n == 0:
            continue
        # every fit's samples at one shape (one compiled pass per law), then its share
        s = sample_sizes(fits[name], ds, draws, k)
        total = next(iter(s.values())).shape[0]  # fewer where the fit holds fewer draws
        pick = np.linspace(0, total - 1, min(n, total)).round().astype(int)
        s = {key: v[pick] for key, v in s.items()}
        n = pick.size
        jammed &= "Estar" in s
        if "p_above" in s:
            p_above = p_above + weights[name] * s.pop("p_above").mean(axis=0)
        parts.append(s)
        models += [name] * n
    common = set.intersection(*(set(s) for s in parts))
    samples = {k: np.concatenate([s[k] for s in parts]) for k in parts[0] if k in common}
    sizes = tuple(n for n in ph.sizes() if n in samples)
    if not jammed:
        samples.pop("Estar", None)
    summary = summarise_draws(ds, samples, sizes, level, jammed, p_above)
    notes = prediction_notes(next(iter(fits.values())), ds)
    return Prediction(draws_dataset(ds, samples, models), summary, level, weights, sizes, notes)
