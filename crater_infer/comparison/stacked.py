"""Prediction stacked over laws: the mixture of several fits' predictives of one campaign."""

import math

import jax
import numpy as np
import pandas as pd

from .. import physics as ph
from ..base.parallel import cores, in_order
from ..errors import InputError
from ..inference.keys import prng_key, split
from ..inference.prediction import (
    PILOT,
    PILOT_IMPACTS,
    Prediction,
    check_level,
    draws_dataset,
    held_draws,
    new_impacts,
    precision_note,
    prediction_notes,
    sample_sizes,
    sized_draws,
    summarise_draws,
)
from .compare import check_comparable, model_weights, named_fits
from .loo import Loo, joint_log_likelihood, psis_loo


def stacking_weights(fits: dict) -> dict:
    """The stacking weights (Yao et al. 2018, ArviZ) of fits of one campaign, from their
    PSIS-LOO pointwise elpd (no exact refits: ``crater-infer compare`` gives those)."""
    loos = {}
    for name, fit in fits.items():
        ll = {b: np.asarray(fit.datatree["log_likelihood"][b].values) for b in fit.spec.observables}
        loo, elpd_i, _ = psis_loo(joint_log_likelihood(ll, fit.spec.observables))
        loos[name] = Loo(elpd_i, loo)
    return model_weights(loos)["stacking"]


def _check_weights(weights, names) -> tuple[dict, list]:
    """The weights, one for every fit, summing to 1; and a note where they were scaled."""
    unknown = sorted(set(weights) - set(names))
    if unknown:
        raise InputError(
            f"weights name {unknown[0]!r}, which is none of the fits ({', '.join(names)})"
        )
    missing = [n for n in names if n not in weights]
    if missing:
        raise InputError(
            f"weights give none for {', '.join(missing)}; name every fit once "
            f"(e.g. {','.join(f'{n}={1 / len(names):.2g}' for n in names)}; 0 leaves one out)"
        )
    w = {n: weights[n] for n in names}
    bad = [n for n, v in w.items() if not _number(v) or not (math.isfinite(v) and v >= 0)]
    if bad or sum(w.values()) <= 0:
        raise InputError(f"weights must be non-negative numbers, not all zero (got {weights})")
    total = sum(w.values())
    notes = []
    if abs(total - 1) > 1e-6:
        notes.append(f"the weights given summed to {total:.4g}; each was divided by that sum")
    return {n: float(v) / total for n, v in w.items()}, notes


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _shares(weights: dict, n: int) -> dict:
    """``n`` samples split by ``weights`` (largest remainders), every share an integer."""
    raw = {k: w * n for k, w in weights.items()}
    share = {k: int(math.floor(v)) for k, v in raw.items()}
    for k in sorted(raw, key=lambda k: raw[k] - share[k], reverse=True)[: n - sum(share.values())]:
        share[k] += 1
    return share


def predict(
    fits, impacts, weights=None, level=0.94, *, draws=None, seed=0, progress=None
) -> Prediction:
    """The posterior predictive at new ``impacts``, stacked over several fits of one campaign.

    ``fits``: fits (:class:`crater_infer.FitResult`, or paths of saved fits) as a list
    (named by their laws) or a dict name -> fit; one fit gives its own predictive.
    ``weights``: name -> weight (normalised here); by default the stacking weights of
    the fits' PSIS-LOO comparison. The mixture holds ``draws`` samples, each law's share
    in proportion to its weight; ``p_above_Estar`` is the weighted mean of the laws'.
    ``draws=None`` takes as many as the intervals' precision needs
    (:func:`crater_infer.inference.prediction.sized_draws`), said in the notes.
    Fits of different campaigns (or of different observables) are refused.

    A plan longer than ``CHUNK_VALUES / draws`` impacts is predicted a chunk at a time,
    so that memory stays bounded whatever its length; its summary is whole but its draws
    are not kept (``Prediction.draws`` is None). ``progress(done, total)`` is called after
    each chunk.
    """
    from ..inference import load_fit

    level = check_level(level)
    if draws is not None and not (isinstance(draws, int) and draws >= 10):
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
    weights, weight_notes = _check_weights(weights, list(fits))
    ds = new_impacts(impacts, list(fits.values()))
    notes = weight_notes + prediction_notes(next(iter(fits.values())), ds)
    key = prng_key(seed)
    n_impacts = ds.sizes["impact"]
    if draws is None:  # a pilot on the first impacts gives the draws the precision needs
        pilot = ds.isel(impact=slice(0, PILOT_IMPACTS))
        samples, _, sizes, jammed, p_above = _mixture(fits, weights, pilot, PILOT, key)
        error = summarise_draws(pilot, samples, sizes, level, jammed, p_above).attrs
        draws = sized_draws(error["interval_error"], max(map(held_draws, fits.values())))
    chunk = max(1, CHUNK_VALUES // draws)
    if n_impacts <= chunk:
        samples, models, sizes, jammed, p_above = _mixture(fits, weights, ds, draws, key)
        summary = summarise_draws(ds, samples, sizes, level, jammed, p_above)
        draw_ds = draws_dataset(ds, samples, models)
        notes.append(precision_note(summary.attrs["interval_error"], len(models), level))
        return Prediction(draw_ds, summary, level, weights, sizes, notes)
    # a long plan, a chunk of impacts at a time: memory bounded, its draws not kept; on two
    # cores two chunks at once, each of half as many impacts (the same memory)
    at_once = 2 if cores() >= 2 else 1
    chunk = max(1, chunk // at_once)
    summary, used, sizes = _in_chunks(fits, weights, ds, draws, key, level, chunk, progress)
    notes.append(precision_note(summary.attrs["interval_error"], used, level))
    notes.append(
        f"{n_impacts:,} impacts predicted {chunk:,} at a time"
        + (", two chunks at once" if at_once > 1 else "")
        + f" (memory bounded, about {CHUNK_VALUES * 8 * 12 / 2**30:.1f} GiB); the draws of "
        "each impact are not kept"
    )
    return Prediction(None, summary, level, weights, sizes, notes)


def _in_chunks(fits, weights, ds, draws, key, level, chunk, progress):
    """The summary of a long plan predicted ``chunk`` impacts at a time, two chunks at once
    (its ``interval_error`` the worst chunk's), the draws a chunk used and the sizes."""
    n_impacts = ds.sizes["impact"]
    say = progress or (lambda done, total: None)

    def one(start):  # the summary of the chunk of impacts from start
        part = ds.isel(impact=slice(start, start + chunk))
        real = part.sizes["impact"]
        if real < chunk:  # the last chunk padded to the others' shape: no new compile
            part = part.isel(impact=np.minimum(np.arange(chunk), real - 1))
        samples, models, sizes, jammed, p_above = _mixture(
            fits, weights, part, draws, jax.random.fold_in(key, start // chunk)
        )
        summary = summarise_draws(part, samples, sizes, level, jammed, p_above)[:real]
        return summary, len(models), sizes

    done = []
    starts = range(0, n_impacts, chunk)
    for start, result in zip(starts, in_order(one, starts)):
        done.append(result)
        say(min(start + chunk, n_impacts), n_impacts)
    summary = pd.concat([s for s, _, _ in done], ignore_index=True)
    summary.attrs["interval_error"] = max(s.attrs["interval_error"] for s, _, _ in done)
    return summary, done[-1][1], done[-1][2]


CHUNK_VALUES = 2_000_000
"""Draws x impacts a prediction holds at once (a few arrays of each): one chunk, or two
chunks of half as many impacts where two run at once."""


def _mixture(fits, weights, ds, draws, key):
    """The stacked samples of each size at the impacts of ``ds``: (samples, the law of
    each sample, the sizes, whether E* is modelled, P(above E*) per impact)."""
    parts, models, p_above, jammed = [], [], 0.0, True
    for name, n in _shares(weights, draws).items():
        key, k = split(key, 2)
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
        samples.pop("Estar_curve", None)
    return samples, models, sizes, jammed, p_above
