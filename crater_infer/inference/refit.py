"""Refits with observations held out, reusing the fit's compiled model and sampler."""

import jax
import jax.numpy as jnp
import numpy as np

from .result import FitResult
from .samplers import run_nuts

REFIT_DRAWS = 250
"""Draws per chain of a NUTS refit (4 x 250 by default): a held-out observation's log
predictive density, a mean over the draws, needs far fewer than the fit's constants."""


def unconstrained_draws(result: FitResult):
    """The posterior draws as flat unconstrained vectors, shape (chains, draws, d)."""
    result.ensure_problem()
    problem, info = result.problem, result.transforms
    post = result.datatree.posterior
    chains, draws = post.sizes["chain"], post.sizes["draw"]
    latent = {
        k: jnp.asarray(post[k].values).reshape((chains * draws,) + post[k].shape[2:])
        for k in info.z
    }
    flat = info.batched_unconstrain(latent, problem.data, problem.obs)
    return flat.reshape(chains, draws, -1)


def refit(result: FitResult, masks: dict, seed: int = 0, chains=None, draws=None) -> dict:
    """Posterior draws (flat over chains and draws) with the observations in ``masks`` held out.

    ``masks`` maps a block name to a boolean array, False where an observation is left
    out. The refit reuses the fit's compiled model and sampler (same shapes, other mask):
    NUTS refits rerun the same MCMC for ``REFIT_DRAWS`` draws per chain, at the fit's
    adapted step sizes after a short burn-in (no warmup); Laplace and SVI
    fits refit by the Laplace approximation at the new mode.
    """
    result.ensure_problem()
    problem, info = result.problem, result.transforms
    data = problem.data.with_masks(masks)
    key = jax.random.PRNGKey(seed)
    k_init, k_run = jax.random.split(key)
    if result.method == "nuts" and result.sampler is not None:
        stats = result.datatree.get("sample_stats")
        step_size = None  # fits saved before step sizes were recorded warm up again
        if stats is not None and "step_size" in stats:
            step_size = np.asarray(stats["step_size"].values)[:, -1]
        posterior, _ = run_nuts(
            result.sampler,
            info,
            data,
            problem.obs,
            result.mode,
            k_init,
            k_run,
            limit=REFIT_DRAWS,
            step_size=step_size,
        )
        return {k: v.reshape((-1,) + v.shape[2:]) for k, v in posterior.items()}
    x, H, fx, it, converged, cov, _ = info.mode_program(data, problem.obs)(
        result.mode.flat, (data, problem.obs)
    )
    n = (chains or 2) * (draws or 1000)
    flat = x + jax.random.normal(k_run, (n, x.shape[0])) @ jnp.linalg.cholesky(cov).T
    return info.constrain(flat, data, problem.obs)


def pointwise_log_likelihood(result: FitResult, samples: dict) -> dict:
    """log p(y_i | theta_s) of every observation at the draws ``samples`` (flat), per block."""
    result.ensure_problem()
    problem = result.problem
    ll = result.transforms.log_likelihood(samples, problem.data, problem.obs)
    n = problem.counts
    return {k: v[..., : n[k]] for k, v in ll.items() if k in problem.spec.blocks}
