"""PSIS-LOO (ArviZ) with exact refits of the observations whose Pareto k is high."""

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import arviz_base
import numpy as np
from arviz_stats.utils import ELPDDataLOO

from ..errors import InputError
from ..inference import FitResult, pointwise_log_likelihood, refit

CERTAIN = 1e-6  # nats: a log likelihood that varies less across draws is certain
MAX_REFITS = 10  # exact refits of high Pareto-k observations per model
NEGLIGIBLE = 0.01  # nats: a high-k observation whose log likelihood varies less is not refit


@dataclass(frozen=True)
class Loo:
    """The PSIS-LOO of a fit: its pointwise elpd (refit-corrected where refits ran) and
    ArviZ's result they came from, with what the refits did."""

    elpd_i: np.ndarray  # one value per observation, the blocks side by side
    loo: Any = field(repr=False)  # ArviZ's ELPDData (the PSIS values, before refits)
    pareto_k_max: float = math.nan
    n_high_k: int = 0  # observations with k above good_k
    n_bounded: int = 0  # of those, the ones whose error is bounded without a refit
    n_refit: int = 0  # of those, the ones refitted exactly
    per_observable: dict = field(default_factory=dict)  # block: {"elpd_loo", "se"}
    refit_error: str | None = None  # why refits could not run, if they could not

    @property
    def elpd_loo(self) -> float:
        return float(self.elpd_i.sum())

    @property
    def se(self) -> float:
        return float(math.sqrt(self.elpd_i.size * np.var(self.elpd_i)))

    @property
    def good_k(self) -> float:
        return float(self.loo.good_k)

    def elpd_data(self):
        """ArviZ's result with these pointwise values (a copy: ArviZ's is never edited)."""
        return dataclasses.replace(
            self.loo,
            elpd_i=self.loo.elpd_i.copy(data=self.elpd_i),
            elpd=self.elpd_loo,
            se=self.se,
        )


def joint_log_likelihood(ll: dict, observables) -> np.ndarray:
    """Pointwise log likelihood of all blocks side by side: (..., n_total)."""
    return np.concatenate([ll[b] for b in observables], axis=-1)


def psis_of(result):
    """:func:`psis_loo` of a fit's joint log likelihood, computed once and kept with the fit
    (the comparison and the Pareto-k figure read the same)."""
    hit = result.extra.get("psis")
    if hit is None:
        observables = result.spec.observables
        ll = {b: np.asarray(result.datatree.log_likelihood[b].values) for b in observables}
        hit = result.extra["psis"] = psis_loo(joint_log_likelihood(ll, observables))
    return hit


def psis_weights(result, observables) -> tuple[dict, dict]:
    """The kept PSIS (:func:`psis_of`) of each of ``blocks``: its log weights, shaped as
    its log likelihood (chain, draw, observation), and its Pareto k (observation), as
    DataArrays that ArviZ's ``loo_pit`` reads."""
    loo, _, k = psis_of(result)
    log_w = np.asarray(loo.log_weights.transpose("chain", "draw", ...).values)
    slices = _block_slices(result)
    weights, ks = {}, {}
    for b in observables:
        like = result.datatree.log_likelihood[b]
        weights[b] = like.copy(data=log_w[..., slices[b]])
        ks[b] = like.isel(chain=0, draw=0, drop=True).copy(data=k[slices[b]])
    return weights, ks


def psis_loo(joint: np.ndarray):
    """PSIS-LOO of a (chain, draw, n) pointwise log likelihood: ArviZ's ``loo`` on the
    Pareto-smoothed weights of :func:`~crater_infer.inference.chain_stats.psis` (ArviZ's,
    computed for every observation at once).

    Returns (loo, elpd_i, pareto_k). An observation whose log likelihood varies by less
    than ``CERTAIN`` across the draws (a morphology label far from E*, where the
    probability is 1 to within 1e-6) has importance weights uniform to within 1e-6: it is
    given uniform weights and k = 0, so its LOO density is the posterior mean density, to
    1e-12 nats. PSIS cannot fit a meaningful tail to such a column (its k is noise, or the
    fit fails outright).
    """
    from ..inference.chain_stats import psis

    flat = joint.reshape(-1, joint.shape[-1])
    certain = np.ptp(flat, axis=0) < CERTAIN
    log_w = np.full(flat.shape, -math.log(flat.shape[0]))
    k = np.zeros(flat.shape[1])
    if not certain.all():
        log_w[:, ~certain], k[~certain] = psis(flat[:, ~certain])
    loo = elpd_data(joint, log_w, k)
    elpd_i = np.asarray(loo.elpd_i.values, dtype=float).copy()
    elpd_i[certain] = np.logaddexp.reduce(flat[:, certain], axis=0) - math.log(flat.shape[0])
    return loo, elpd_i, k


def elpd_data(joint: np.ndarray, log_w: np.ndarray, k: np.ndarray):
    """ArviZ's PSIS-LOO result (``arviz_stats.loo``'s, field for field) of a (chain, draw,
    n) log likelihood and its PSIS log weights (draws, n) and k (n), computed for every
    observation at once where ArviZ's ``loo`` takes them one at a time."""
    flat = joint.reshape(-1, joint.shape[-1])
    s, n = flat.shape
    elpd_i = _logsumexp(log_w + flat)
    p_i = _logsumexp(flat) - math.log(s) - elpd_i  # lppd_i - elpd_i
    like = arviz_base.from_dict({"log_likelihood": {"y": joint}}).log_likelihood["y"]
    per = like.isel(chain=0, draw=0, drop=True)
    good_k = min(1 - 1 / np.log10(s), 0.7) if s > 1 else 0.7
    return ELPDDataLOO(
        elpd=float(np.sum(elpd_i)),
        se=float(np.sqrt(n * np.var(elpd_i, ddof=1))) if n > 1 else 0.0,
        p=float(np.sum(p_i)),
        n_samples=s,
        n_data_points=n,
        scale="log",
        warning=bool(np.any(k > good_k)),
        good_k=good_k,
        elpd_i=per.copy(data=elpd_i),
        pareto_k=per.copy(data=k),
        approx_posterior=False,
        log_weights=like.copy(data=log_w.reshape(joint.shape)).transpose(*per.dims, ...),
    )


def _logsumexp(x: np.ndarray) -> np.ndarray:
    """log sum exp down each column (draws, n)."""
    top = np.max(x, axis=0)
    top = np.where(np.isfinite(top), top, 0.0)
    return np.log(np.sum(np.exp(x - top), axis=0)) + top


def _block_slices(result: FitResult):
    out, start = {}, 0
    for b in result.spec.observables:
        n = result.datatree.log_likelihood[b].shape[-1]
        out[b] = slice(start, start + n)
        start += n
    return out


def heldout(result, masks, seed):
    """``log p(y_i | y_-S)`` of the held-out observations (mask False), summed per block."""
    samples = refit(result, masks, seed=seed)
    ll = pointwise_log_likelihood(result, samples)
    out = {}
    for b, keep in masks.items():
        held = ~np.asarray(keep)
        s = ll[b].shape[0]
        out[b] = np.logaddexp.reduce(ll[b][:, held], axis=0) - math.log(s)
    return out


def loo_with_refits(result: FitResult, max_refits=MAX_REFITS, seed=0) -> Loo:
    """PSIS-LOO of a fit, with exact refits of the observations whose Pareto k is high.

    A high-k observation whose log likelihood varies by less than ``NEGLIGIBLE`` across
    the draws is not refitted: its LOO log density, a harmonic mean of the densities at
    the draws, lies inside their range, so any estimate (PSIS's, an exact refit's) is
    within that range of it (a morphology label far from E*, k high, log density 1e-6).
    These are counted as ``n_bounded``. Where no Pareto k is high nothing is refitted, so
    a fit loaded from its file needs no campaign; where refits are needed and the
    campaign cannot be found, the PSIS estimates are kept and ``refit_error`` says why.
    """
    observables = result.spec.observables
    if "log_likelihood" not in result.datatree.children:
        raise InputError(
            "this fit keeps its draws alone (fit(..., pointwise=False)): it has no log "
            "likelihood to score; fit again without pointwise=False to compare it"
        )
    loo, elpd_i, k = psis_of(result)
    elpd_i = elpd_i.copy()  # refits replace some: the kept one stays PSIS's
    ll = {b: np.asarray(result.datatree.log_likelihood[b].values) for b in observables}
    joint = joint_log_likelihood(ll, observables)
    spread = np.ptp(joint.reshape(-1, joint.shape[-1]), axis=0)
    unreliable = ~(k <= float(loo.good_k))  # k NaN: PSIS could not fit the tail at all
    bounded = unreliable & (spread < NEGLIGIBLE)
    high = np.flatnonzero(unreliable & ~bounded)
    slices = _block_slices(result)
    refitted, refit_error = [], None
    if high.size and max_refits:
        try:
            result.ensure_problem()
        except InputError as err:
            refit_error, max_refits = str(err), 0
    for j in high[np.argsort(-np.nan_to_num(k[high], nan=np.inf))][:max_refits]:
        block = next(b for b, s in slices.items() if s.start <= j < s.stop)
        keep = np.ones(slices[block].stop - slices[block].start, dtype=bool)
        keep[j - slices[block].start] = False
        elpd_i[j] = heldout(result, {block: keep}, seed + int(j))[block][0]
        refitted.append(int(j))
    per_block = {}
    for b, s in slices.items():
        per_block[b] = {
            "elpd_loo": float(elpd_i[s].sum()),
            "se": float(math.sqrt((s.stop - s.start) * np.var(elpd_i[s]))),
        }
    return Loo(
        elpd_i,
        loo,
        # the largest k PSIS could fit (a k it could not is counted in n_high_k)
        pareto_k_max=float(np.max(k[np.isfinite(k)])) if np.isfinite(k).any() else math.inf,
        n_high_k=int(high.size + bounded.sum()),
        n_bounded=int(bounded.sum()),
        n_refit=len(refitted),
        per_observable=per_block,
        refit_error=refit_error,
    )
