"""The samplers: NUTS in the Laplace metric, SVI from the Laplace fit, Laplace draws."""

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
from numpyro.infer import MCMC, NUTS, SVI, Trace_ELBO, init_to_value
from numpyro.infer.autoguide import AutoMultivariateNormal


def laplace_draws(mode, key, shape):
    """Draws of the Laplace approximation (flat, unconstrained), of leading ``shape``."""
    L = jnp.linalg.cholesky(mode.cov)
    return mode.flat + jax.random.normal(key, (*shape, mode.flat.shape[0])) @ L.T


def nuts_sampler(problem, mode, chains, draws, warmup, target_accept, progress):
    """NUTS in the Laplace metric (dense, fixed: no adaptation, no regularisation)."""
    kernel = NUTS(
        problem.model,
        inverse_mass_matrix=mode.cov,
        dense_mass=True,
        adapt_mass_matrix=False,
        target_accept_prob=target_accept,
    )
    return MCMC(
        kernel,
        num_warmup=warmup,
        num_samples=draws,
        num_chains=chains,
        chain_method="vectorized",
        progress_bar=progress,
        jit_model_args=True,
    )


def run_nuts(mcmc, data, obs, mode, k_init, k_run, chains):
    """Run NUTS with chains started from the Laplace approximation."""
    L = jnp.linalg.cholesky(mode.cov)
    z0 = jax.random.normal(k_init, (chains, mode.flat.shape[0]))
    init = jax.vmap(mode.unravel)(mode.flat + z0 @ L.T)
    fields = ("diverging", "num_steps", "energy", "accept_prob", "potential_energy")
    mcmc.run(k_run, data, obs=obs, init_params=init, extra_fields=fields)
    posterior = {k: np.asarray(v) for k, v in mcmc.get_samples(group_by_chain=True).items()}
    ex = mcmc.get_extra_fields(group_by_chain=True)
    stats = {
        "diverging": np.asarray(ex["diverging"]),
        "n_steps": np.asarray(ex["num_steps"]),
        "energy": np.asarray(ex["energy"]),
        "acceptance_rate": np.asarray(ex["accept_prob"]),
        "lp": -np.asarray(ex["potential_energy"]),
    }
    return posterior, stats


def run_svi(problem, mode, info, k_run, k_draw, chains, draws, steps, progress):
    """SVI with a full-rank Gaussian guide started at the Laplace approximation."""
    constrained_mode = info.postprocess_fn(mode.unravel(mode.flat), problem.data, problem.obs)
    guide = AutoMultivariateNormal(
        problem.model,
        init_loc_fn=init_to_value(
            values={k: v for k, v in constrained_mode.items() if k in info.z}
        ),
    )
    svi = SVI(problem.model, guide, numpyro.optim.Adam(1e-4), Trace_ELBO(num_particles=4))
    state = svi.init(k_run, problem.data, obs=problem.obs)
    # the guide packs its latent vector in model order; permute the Laplace fit to it
    index = mode.unravel(jnp.arange(mode.flat.shape[0], dtype=jnp.float64))
    perm = np.concatenate([np.asarray(index[k]).ravel() for k in guide._init_locs]).astype(int)
    L_guide = jnp.linalg.cholesky(mode.cov[perm][:, perm])
    state = svi.init(
        k_run,
        problem.data,
        obs=problem.obs,
        init_params={"auto_loc": mode.flat[perm], "auto_scale_tril": L_guide},
    )
    start = guide.median(svi.get_params(state))
    if not all(np.allclose(start[k], constrained_mode[k]) for k in start):
        raise RuntimeError("SVI guide does not start at the posterior mode")
    result = svi.run(
        k_run, steps, problem.data, obs=problem.obs, progress_bar=progress, init_state=state
    )
    loc, tril = result.params["auto_loc"], result.params["auto_scale_tril"]
    flat_guide = loc + jax.random.normal(k_draw, (chains, draws, loc.shape[0])) @ tril.T
    flat = jnp.empty_like(flat_guide).at[..., perm].set(flat_guide)
    return flat, float(-np.asarray(result.losses)[-100:].mean())
