"""Refits with observations held out, reusing the fit's compiled model and sampler."""

import numpy as np

from .keys import prng_key, split
from .pointwise import unconstrain
from .result import FitResult
from .samplers import METHODS


def unconstrained_draws(result: FitResult):
    """The posterior draws as flat unconstrained vectors, shape (chains, draws, d)."""
    problem, compiled_model, _ = result.built()
    post = result.datatree.posterior
    chains, draws = post.sizes["chain"], post.sizes["draw"]
    latent = {
        k: np.asarray(post[k].values).reshape((chains * draws,) + post[k].shape[2:])
        for k in compiled_model.z
    }
    flat = unconstrain(latent, problem.priors, compiled_model.z)  # in NumPy: nothing to compile
    return flat.reshape(chains, draws, -1)


def refit(result: FitResult, masks: dict, seed: int = 0, chains=None, draws=None) -> dict:
    """Posterior draws (flat over chains and draws) with the observations in ``masks`` held out.

    ``masks`` maps a block name to a boolean array, False where an observation is left
    out. The refit reuses the fit's compiled model and sampler (same shapes, other mask):
    NUTS refits rerun the same MCMC for ``REFIT_DRAWS`` draws per chain, at the fit's
    adapted step sizes after a short burn-in (no warmup); Laplace and SVI
    fits refit by the Laplace approximation at the new mode.
    """
    data = result.built()[0].data.with_masks(masks)
    keys = split(prng_key(seed), 2)
    return METHODS[result.method].refit(result, data, keys, chains or 2, draws or 1000)


def pointwise_log_likelihood(result: FitResult, samples: dict) -> dict:
    """log p(y_i | theta_s) of every observation at the draws ``samples`` (flat), per block."""
    problem, compiled_model, _ = result.built()
    ll = compiled_model.log_likelihood(samples, problem.data, problem.obs)
    n = problem.counts
    return {k: v[..., : n[k]] for k, v in ll.items() if k in problem.spec.observables}
