"""The candidate NUTS kernels that benchmarks/kernels.py measures beside the package's.

- ``PureRunner``: NUTS assembled from NumPyro's pure pieces (``build_tree``, the velocity
  Verlet integrator, dual averaging) with every setting an argument or state;
- ``BlackjaxRunner``: the same runner on BlackJAX's NUTS kernel (``blackjax.mcmc.nuts``),
  pure by design, its step size adapted by BlackJAX's dual averaging.

Both sample in the package's fixed dense metric (the Laplace covariance), from the same
starting points, on the same potential, with the package's budgets and early stopping.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpyro.infer.hmc_util import (
    IntegratorState,
    build_tree,
    dual_averaging,
    euclidean_kinetic_energy,
    velocity_verlet,
)

from crater_infer.inference import samplers

MAX_TREE_DEPTH = 10  # at most 2^10 leapfrog steps a draw
MAX_DELTA_ENERGY = 1000.0  # a trajectory whose energy error passes this diverged
INITIAL_STEP = 1.0  # in the Laplace metric the posterior is near a standard normal


class NutsState(NamedTuple):
    """One chain: position, potential and gradient; step size; dual averaging; key."""

    z: jax.Array
    potential_energy: jax.Array
    z_grad: jax.Array
    step_size: jax.Array
    adapt: tuple  # dual averaging's state: log step size, its average, mean error, t, centre
    key: jax.Array


class NutsInfo(NamedTuple):
    """What one NUTS step records."""

    position: jax.Array
    diverging: jax.Array
    num_steps: jax.Array
    energy: jax.Array
    accept_prob: jax.Array
    potential_energy: jax.Array


def init(key, position, potential) -> NutsState:
    """A chain's state at ``position``, its step size about to be adapted."""
    da_init, _ = dual_averaging()
    pe, grad = jax.value_and_grad(potential)(position)
    step = jnp.asarray(INITIAL_STEP, jnp.float64)
    return NutsState(position, pe, grad, step, da_init(jnp.log(10 * step)), key)


def step(state, potential, inverse_mass, mass_sqrt, adapt, target_accept):
    """One NUTS transition in the dense metric ``inverse_mass`` (``mass_sqrt`` the Cholesky
    factor of its inverse, for the momenta); with ``adapt`` (a boolean array) the step size
    is adapted by dual averaging (Hoffman & Gelman 2014) toward ``target_accept``."""
    _, da_update = dual_averaging()
    key, k_momentum, k_tree = jax.random.split(state.key, 3)
    r = mass_sqrt @ jax.random.normal(k_momentum, state.z.shape)
    _, update = velocity_verlet(potential, euclidean_kinetic_energy)
    tree = build_tree(
        update,
        euclidean_kinetic_energy,
        IntegratorState(state.z, r, state.potential_energy, state.z_grad),
        inverse_mass,
        state.step_size,
        k_tree,
        max_delta_energy=MAX_DELTA_ENERGY,
        max_tree_depth=MAX_TREE_DEPTH,
    )
    accept = tree.sum_accept_probs / tree.num_proposals
    updated = da_update(target_accept - accept, state.adapt)
    da = jax.tree_util.tree_map(lambda a, b: jnp.where(adapt, a, b), updated, state.adapt)
    step_size = jnp.where(adapt, jnp.exp(da[0]), state.step_size)
    new = NutsState(
        tree.z_proposal,
        tree.z_proposal_pe,
        tree.z_proposal_grad,
        step_size,
        da,
        key,
    )
    info = NutsInfo(
        tree.z_proposal,
        tree.diverging,
        tree.num_proposals,
        tree.z_proposal_energy,
        accept,
        tree.z_proposal_pe,
    )
    return new, info


def mass_sqrt(inverse_mass) -> np.ndarray:
    """The Cholesky factor of the mass matrix (the inverse of ``inverse_mass``): momenta
    are drawn as ``mass_sqrt @ N(0, I)``."""
    return np.linalg.cholesky(np.linalg.inv(np.asarray(inverse_mass, dtype=np.float64)))


def with_step_size(state: NutsState, step_size) -> NutsState:
    """The state at a fixed step size per chain (after warmup: dual averaging's averaged
    value; for a refit: the fit's), given as host values: no program runs."""
    size = np.broadcast_to(np.asarray(step_size, dtype=np.float64), np.shape(state.step_size))
    return state._replace(step_size=size)


def averaged_step_size(state: NutsState) -> np.ndarray:
    """Dual averaging's final step size of each chain (its averaged log step size)."""
    return np.exp(np.asarray(state.adapt[1]))


def buffers(chains, d, draws):
    """One buffer per recorded field (:class:`NutsInfo`): (chains, draws, ...)."""
    f64, shape = np.float64, (chains, draws)
    return (
        jax.ShapeDtypeStruct((*shape, d), f64),
        jax.ShapeDtypeStruct(shape, np.bool_),
        jax.ShapeDtypeStruct(shape, np.int64),
        jax.ShapeDtypeStruct(shape, f64),
        jax.ShapeDtypeStruct(shape, f64),
        jax.ShapeDtypeStruct(shape, f64),
    )


class PureRunner:
    """NUTS in the Laplace metric (dense, fixed: no mass-matrix adaptation, no
    regularisation), compiled once per model structure and budget.

    The kernel is a pure function of explicit state (:mod:`.kernels`, NumPyro's NUTS tree):
    the step size and its adaptation are state, the metric an argument, so its two
    programs (initialisation and steps, the chains vectorised) can be exported, loaded and
    compiled in any order and any process. The data are arguments, so every campaign (or
    held-out subset) of the same shapes reuses them. Iterations run in chunks (for the
    progress bar); the draws do not depend on the chunk size, each chain's key being
    carried in its state.
    """

    CHUNK = 250  # iterations per call, between progress updates
    prefix = "pure"
    kernel_init = staticmethod(init)
    kernel_step = staticmethod(step)

    def __init__(self, info, chains, draws, warmup, target_accept):
        self.info = info
        self.num_chains, self.draws, self.warmup = chains, draws, warmup
        self.target_accept = float(target_accept)
        self.name = f"nuts-{self.prefix}-{chains}-{draws}-{target_accept!r}"
        potential = info.flat_potential

        def init(key, u0, data, obs):
            return self.kernel_init(key, u0, lambda u: potential(u, data, obs))

        def steps(state, out, start, n, inverse_mass, mass_sqrt, adapt, data, obs):
            # n iterations, recorded at start, start + 1, ...; warmup passes an index past
            # the end of the buffers, where the writes are dropped: one compiled kernel
            def pe(u):
                return potential(u, data, obs)

            def one(i, carry):
                s, out = carry
                s, rec = self.kernel_step(s, pe, inverse_mass, mass_sqrt, adapt, self.target_accept)
                out = tuple(o.at[i].set(f, mode="drop") for o, f in zip(out, rec))
                return s, out

            return jax.lax.fori_loop(start, start + n, one, (state, out))

        self._init_fn = jax.vmap(init, in_axes=(0, 0, None, None))
        self._steps_fn = jax.vmap(steps, in_axes=(0, 0, None, None, None, None, None, None, None))

    def programs(self, data, obs):
        """The compiled initialisation and steps for data of these shapes (made once)."""
        c, d = self.num_chains, self.info.unravel_size
        keys = jax.ShapeDtypeStruct((c, 2), np.uint32)  # a PRNG key per chain
        u0, mass = (jax.ShapeDtypeStruct(shape, np.float64) for shape in ((c, d), (d, d)))
        init = self.info.program(f"{self.name}-init", self._init_fn, (keys, u0, data, obs))
        state = init.out_shapes()
        out = buffers(c, d, self.draws)
        adapt = jax.ShapeDtypeStruct((), np.bool_)
        steps = self.info.program(
            f"{self.name}-steps",
            self._steps_fn,
            (state, out, 0, self.CHUNK, mass, mass, adapt, data, obs),
        )
        return init, steps

    def run(
        self, key, u0, inverse_mass, data, obs, progress=False, mcse=None, limit=None,
        step_size=None,
    ):  # fmt: skip
        """As :meth:`crater_infer.inference.samplers.NutsRunner.run`, on this kernel."""
        init, steps = self.programs(data, obs)
        keys = jax.random.split(key, self.num_chains)
        state = init(keys, u0, data, obs)
        out = tuple(jnp.zeros(b.shape, b.dtype) for b in buffers(*u0.shape, self.draws))
        if step_size is None:  # warmup: the step size adapts
            unrecorded = [
                min(self.CHUNK, self.warmup - k) for k in range(0, self.warmup, self.CHUNK)
            ]
        else:  # at the given step size, a short burn-in
            unrecorded = [samplers.BURN_IN]
            state = with_step_size(state, step_size)
        bar = samplers._bar(progress, sum(unrecorded) + self.draws)
        adapting = np.asarray(step_size is None)
        metric = (inverse_mass, mass_sqrt(inverse_mass))
        for n in unrecorded:
            state, out = steps(state, out, self.draws, n, *metric, adapting, data, obs)
            bar.update(n)
        if step_size is None:  # fixed from here on
            state = with_step_size(state, averaged_step_size(state))
        no = np.asarray(False)
        adapted = np.asarray(state.step_size)
        total = min(self.draws, limit or self.draws)
        done = total
        for start in range(0, total, self.CHUNK):
            n = min(self.CHUNK, total - start)
            state, out = steps(state, out, start, n, *metric, no, data, obs)
            bar.update(n)
            if (
                mcse
                and start + n < self.draws
                and samplers._accurate(np.asarray(out[0])[:, : start + n], mcse)
            ):
                done = start + n
                break
        bar.close()
        return samplers.recorded(out, done, adapted)


def blackjax_init(key, position, potential):
    from blackjax.adaptation.step_size import dual_averaging_adaptation
    from blackjax.mcmc import nuts

    da_init, _, _ = dual_averaging_adaptation(0.85)
    step = jnp.asarray(INITIAL_STEP, jnp.float64)
    hmc = nuts.init(position, lambda u: -potential(u))
    return NutsState(
        hmc.position, -hmc.logdensity, hmc.logdensity_grad, step, tuple(da_init(step)), key
    )


def blackjax_step(state, potential, inverse_mass, mass_sqrt, adapt, target_accept):
    from blackjax.adaptation.step_size import (
        DualAveragingAdaptationState,
        dual_averaging_adaptation,
    )
    from blackjax.mcmc import nuts
    from blackjax.mcmc.hmc import HMCState

    _, da_update, _ = dual_averaging_adaptation(target_accept)
    key, sub = jax.random.split(state.key)
    hmc = HMCState(state.z, -state.potential_energy, state.z_grad)
    hmc, info = nuts.build_kernel()(
        sub,
        hmc,
        lambda u: -potential(u),
        state.step_size,
        inverse_mass,
        max_num_doublings=MAX_TREE_DEPTH,
    )
    updated = tuple(da_update(DualAveragingAdaptationState(*state.adapt), info.acceptance_rate))
    da = jax.tree_util.tree_map(lambda a, b: jnp.where(adapt, a, b), updated, state.adapt)
    step_size = jnp.where(adapt, jnp.exp(da[0]), state.step_size)
    new = NutsState(hmc.position, -hmc.logdensity, hmc.logdensity_grad, step_size, da, key)
    rec = NutsInfo(
        hmc.position,
        info.is_divergent,
        info.num_integration_steps,
        info.energy,
        info.acceptance_rate,
        -hmc.logdensity,
    )
    return new, rec


class BlackjaxRunner(PureRunner):
    prefix = "blackjax"
    kernel_init = staticmethod(blackjax_init)
    kernel_step = staticmethod(blackjax_step)
