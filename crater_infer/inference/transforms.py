"""A model's potential and constraining maps, compiled once for all data of its shapes."""

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from ..models import prior_centre
from .mode import newton_terms


@dataclass(eq=False)
class Transforms:
    """A model's potential and constraining maps, jitted, with the functions built on them.

    Each takes ``(u, data, obs)``: unconstrained values, then the model's data. The
    compiled functions live on this object (not in a module-level cache), so they go
    with the fit that holds them.
    """

    model: callable
    potential_fn: callable
    postprocess_fn: callable
    z: dict  # initial unconstrained values
    unravel: callable

    @functools.cached_property
    def flat_potential(self):
        """The potential of a flat unconstrained vector, ``(v, data, obs)``."""

        def potential(v, data, obs):
            return self.potential_fn(self.unravel(v), data, obs)

        return potential

    @functools.cached_property
    def newton_terms(self):
        """The compiled Newton step of the mode finder."""
        return newton_terms(self.flat_potential)

    @functools.cached_property
    def batched_potential(self):
        """The potential at a batch of flat vectors, ``(u[n, d], data, obs) -> [n]``."""
        return jax.jit(jax.vmap(self.flat_potential, in_axes=(0, None, None)))

    @functools.cached_property
    def batched_postprocess(self):
        """Constrained values (and deterministic sites) of a batch of flat vectors."""
        return jax.jit(
            jax.vmap(
                lambda v, d, o: self.postprocess_fn(self.unravel(v), d, o), in_axes=(0, None, None)
            )
        )

    @functools.cached_property
    def batched_unconstrain(self):
        """Flat unconstrained vectors of a batch of constrained samples."""
        from numpyro.infer.util import unconstrain_fn

        model = self.model
        return jax.jit(
            jax.vmap(
                lambda v, d, o: ravel_pytree(unconstrain_fn(model, (d,), {"obs": o}, v))[0],
                in_axes=(0, None, None),
            )
        )

    @functools.cached_property
    def batched_log_likelihood(self):
        """Pointwise log likelihood of every observation at a batch of samples."""
        from numpyro.infer.util import log_likelihood

        model = self.model
        return jax.jit(lambda s, d, o: log_likelihood(model, s, d, obs=o))


def model_transforms(problem) -> Transforms:
    """Potential energy and transforms of a problem, jitted (no eager op-by-op tracing)."""
    from numpyro.infer.util import constrain_fn, potential_energy, unconstrain_fn

    model = problem.model
    init = {
        n: jnp.asarray(prior_centre(problem.priors[n]), dtype=jnp.float64)
        for n in problem.spec.parameter_names()
        if problem.priors[n]["dist"] != "fixed"
    }
    for group in problem.spec.pool:
        init[f"z_{group}"] = jnp.zeros(getattr(problem.data.groups, group).ids.shape[0])
    if problem.spec.eiv and problem.data.eiv.idx.shape[0]:
        init["h_z"] = jnp.zeros(problem.data.eiv.idx.shape[0])
    z = jax.jit(lambda v, d, o: unconstrain_fn(model, (d,), {"obs": o}, v))(
        init, problem.data, problem.obs
    )
    potential = jax.jit(lambda u, d, o: potential_energy(model, (d,), {"obs": o}, u))
    post = jax.jit(
        lambda u, d, o: constrain_fn(model, (d,), {"obs": o}, u, return_deterministic=True)
    )
    return Transforms(model, potential, post, z, ravel_pytree(z)[1])
