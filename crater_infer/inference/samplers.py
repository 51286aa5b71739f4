"""The samplers: NUTS in the Laplace metric, SVI from the Laplace fit, Laplace draws."""

import functools
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
from numpyro.infer import SVI, Trace_ELBO, init_to_value
from numpyro.infer.autoguide import AutoMultivariateNormal

from ..base.jax_internals import guide_sites
from ..base.options import METHOD_NAMES, Sampling
from ..base.parallel import cores, side_by_side
from ..base.progress import progress_bar
from .coordinates import Shear
from .keys import generator, prng_key, split
from .mode import Derivatives


class NutsRecord(NamedTuple):
    """What NUTS records of each draw (as BlackJAX's ``NUTSInfo``): the position, whether
    the trajectory diverged, its leapfrog steps, the energy, the acceptance probability
    and the potential; buffers (chains, draws, ...) of each, filled as the chains run."""

    z: Any
    diverging: Any
    num_steps: Any
    energy: Any
    accept_prob: Any
    potential_energy: Any

    @classmethod
    def of(cls, state) -> "NutsRecord":
        """The recorded fields of a NUTS state (NumPyro's ``HMCState``)."""
        return cls(*(getattr(state, name) for name in cls._fields))


def gaussian_draws(mean, cov, key, shape):
    """Draws of N(mean, cov) (flat, unconstrained), of leading ``shape``, in NumPy (a
    generator seeded by the PRNG key's words): nothing to compile."""
    mean, cov = np.asarray(mean, dtype=np.float64), np.asarray(cov, dtype=np.float64)
    noise = generator(key).standard_normal((*shape, mean.shape[0]))
    return mean + noise @ np.linalg.cholesky(cov).T


def seed_keys(seed, n):
    """``n`` PRNG keys split from ``seed``'s: ``jax.random.split(PRNGKey(seed), n)``,
    computed in NumPy (nothing to compile)."""
    return split(prng_key(seed), n)


def laplace_draws(mode, key, shape, compiled_model=None):
    """Draws of the Laplace approximation (flat, unconstrained), of leading ``shape``: a
    Gaussian at the mode; for a pooled model (``compiled_model`` given) a Gaussian in the sheared
    coordinates NUTS samples (:mod:`.coordinates`), mapped back: the same mode and
    curvature, the ridge between the prefactor and the groups followed, not cut across."""
    shear = Shear.of(compiled_model) if compiled_model is not None else None
    if shear is None:
        return gaussian_draws(mode.flat, mode.cov, key, shape)
    v = gaussian_draws(shear.to_sampler(mode.flat), shear.metric(mode.flat, mode.cov), key, shape)
    return shear.to_model(v)


class NutsRunner:
    """NUTS in the Laplace metric (dense, fixed: no mass-matrix adaptation, no
    regularisation), compiled once per model structure and budget; a partially pooled
    model is sampled in coordinates without its funnel (:mod:`.coordinates`).

    Initialisation, warmup and draws run as compiled programs with the chains vectorised,
    and the data are arguments, so every campaign (or held-out subset) of the same
    shapes reuses them. Iterations run in chunks (for the progress bar); the draws do not
    depend on the chunk size, the random state being carried inside.

    On a machine of two cores or more an even number of chains runs as two halves side by
    side, each half's chunk called from a thread of its own (XLA's CPU device runs calls
    from two threads at once, and one after another when they are dispatched from one):
    one program, compiled for half the chains, run twice at a time. A chain's draws are
    the same to the bit as when all the chains run in one call.
    """

    CHUNK = 250  # iterations per call, between progress updates
    SEQUENTIAL = (
        True  # chains in sequence: a smaller program, 1.3-1.5x the warm speed (benchmarks.kernels)
    )

    def __init__(self, compiled_model, chains, draws, warmup, target_accept, parts=1):
        from numpyro.infer.hmc import hmc
        from numpyro.infer.util import ParamInfo

        self.compiled_model = compiled_model
        self.num_chains, self.draws, self.warmup = chains, draws, warmup
        if parts < 1 or chains % parts:
            raise ValueError(f"{chains} chains do not split into {parts} equal parts")
        self.parts, self.per_part = parts, chains // parts  # parts run side by side
        # pooled models: NUTS's own coordinates (coordinates.py)
        self.shear = Shear.of(compiled_model)
        self.name = f"nuts-{self.per_part}-{draws}-{warmup}-{target_accept!r}"
        self.name += "-sheared" if self.shear else ""
        self.name += "-sequential" if self.SEQUENTIAL else ""
        shear = self.shear

        def potential(v, data, obs):
            return compiled_model.flat_potential(shear.to_model(v) if shear else v, data, obs)

        init_kernel, sample_kernel = hmc(
            potential_fn_gen=lambda data, obs: functools.partial(potential, data=data, obs=obs),
            algo="NUTS",
        )

        def init(key, u0, pe, grad, inverse_mass, data, obs):
            # the potential and its gradient at the start are given (Derivatives.first_order):
            # this program holds no gradient of its own, and compiles in a moment
            return init_kernel(
                ParamInfo(u0, pe, grad),
                warmup,
                inverse_mass_matrix=inverse_mass,
                dense_mass=True,
                adapt_mass_matrix=False,
                target_accept_prob=target_accept,
                model_args=(data, obs),
                rng_key=key,
            )

        def steps(state, out, start, n, data, obs):
            # n iterations, recorded at start, start + 1, ...; warmup passes an index past
            # the end of the buffers, where the writes are dropped: one compiled kernel
            def step(i, carry):
                s, out = carry
                s = sample_kernel(s, model_args=(data, obs))
                fields = NutsRecord.of(s)
                out = NutsRecord(*(o.at[i].set(f, mode="drop") for o, f in zip(out, fields)))
                return s, out

            return jax.lax.fori_loop(start, start + n, step, (state, out))

        def init_chains(keys, u0, pe, grad, inverse_mass, data, obs):
            def one(chain):  # (key, start, its potential and gradient) of one chain
                key, start, start_pe, start_grad = chain
                return init(key, start, start_pe, start_grad, inverse_mass, data, obs)

            if self.SEQUENTIAL:  # chains one after another here too
                return jax.lax.map(one, (keys, u0, pe, grad))
            return jax.vmap(one)((keys, u0, pe, grad))

        self._init_fn = init_chains
        if self.SEQUENTIAL:  # chains one after another inside the program

            def chains(state, out, start, n, data, obs):
                def one(chain):  # (state, buffers) of one chain
                    state, out = chain
                    return steps(state, out, start, n, data, obs)

                return jax.lax.map(one, (state, out))

            self._steps_fn = chains
        else:
            self._steps_fn = jax.vmap(steps, in_axes=(0, 0, None, None, None, None))

    def programs(self, data, obs):
        """The compiled initialisation and steps for data of these shapes (made once)."""
        c, d = self.per_part, self.compiled_model.unravel_size
        keys = jax.ShapeDtypeStruct((c, 2), np.uint32)  # a PRNG key per chain
        u0 = grad = jax.ShapeDtypeStruct((c, d), np.float64)
        pe, cov = jax.ShapeDtypeStruct((c,), np.float64), jax.ShapeDtypeStruct((d, d), np.float64)
        example = (keys, u0, pe, grad, cov, data, obs)
        init = self.compiled_model.program(f"{self.name}-init", self._init_fn, example)

        def settings_ready():
            # NumPyro's sample_kernel reads settings (tree depth, the adaptation's update)
            # that its init_kernel keeps in closure variables: where the initialisation
            # came from the store, trace it (abstractly, nothing runs) before the steps,
            # so tracing them never depends on which programs a cache folder held
            if init.loaded:
                jax.eval_shape(self._init_fn, *example)

        state = init.out_shapes()
        out = _buffers(state, self.draws)
        steps = self.compiled_model.program(
            f"{self.name}-steps",
            self._steps_fn,
            (state, out, 0, self.CHUNK, data, obs),
            before_export=settings_ready,
        )
        return init, steps

    def run(
        self,
        data,
        obs,
        mean,
        cov,
        *,
        k_init,
        k_run,
        progress=False,
        mcse=None,
        limit=None,
        step_size=None,
    ):
        """Flat unconstrained draws (chains, draws, d) and the sampler's statistics, the
        chains started at draws (``k_init``) of the normal of ``mean`` and ``cov`` and run
        with the key ``k_run``.

        With ``mcse`` (a fraction), the draws stop after the first chunk at which every
        coordinate's Monte Carlo standard error of the mean is estimated below ``mcse``
        times its posterior sd (bulk ESS of at least 1 / mcse^2) and its R-hat below
        1.01: the draws returned are then the first ones of the full run, to the bit.
        ``limit`` draws at most that many per chain (refits, which need fewer).

        With ``step_size`` (one per chain, a previous run's adapted ones) there is no
        adaptation: ``BURN_IN`` iterations are run and dropped, then the draws. Refits
        with a few observations held out start so, their posterior being the fit's
        nearly: the step size the fit found serves them.
        """
        init, steps = self.programs(data, obs)
        keys = split(np.asarray(k_run), self.num_chains)
        # each chain starts at a draw of the Laplace approximation
        u0 = gaussian_draws(mean, cov, k_init, (self.num_chains,))
        pe, grad = Derivatives(self.compiled_model, data, obs).first_order(u0, cov)
        metric = cov
        if self.shear:  # the start, its gradient and the metric in NUTS's coordinates
            u0 = self.shear.to_sampler(u0)
            grad = self.shear.gradient(u0, grad)
            metric = self.shear.metric(mean, cov)
        parts = [slice(i * self.per_part, (i + 1) * self.per_part) for i in range(self.parts)]
        states = [init(keys[p], u0[p], pe[p], grad[p], metric, data, obs) for p in parts]
        blank = _buffers(states[0], self.draws)
        outs = [NutsRecord(*(np.zeros(b.shape, b.dtype) for b in blank)) for _ in parts]
        if step_size is None:
            unrecorded = [
                min(self.CHUNK, self.warmup - k) for k in range(0, self.warmup, self.CHUNK)
            ]
        else:  # past the warmup (the kernel no longer adapts), at the given step size
            given = np.broadcast_to(np.asarray(step_size, dtype=float), (self.num_chains,))
            states = [
                s._replace(
                    i=jnp.full_like(s.i, self.warmup),
                    adapt_state=s.adapt_state._replace(step_size=jnp.asarray(given[p])),
                )
                for s, p in zip(states, parts)
            ]
            unrecorded = [BURN_IN]

        def advance(start, n):  # every part n iterations on, recorded from start
            done = side_by_side(
                [functools.partial(steps, s, o, start, n, data, obs) for s, o in zip(states, outs)]
            )
            states[:], outs[:] = [d[0] for d in done], [d[1] for d in done]

        bar = progress_bar(
            progress, sum(unrecorded) + self.draws, "NUTS (warmup, then draws)", leave=False
        )
        for n in unrecorded:
            advance(self.draws, n)  # not recorded
            bar.update(n)
        adapted = np.concatenate([np.asarray(s.adapt_state.step_size) for s in states])
        total = min(self.draws, limit or self.draws)
        done = total
        for start in range(0, total, self.CHUNK):
            n = min(self.CHUNK, total - start)
            advance(start, n)
            bar.update(n)
            if mcse and start + n < self.draws:
                z = np.concatenate([np.asarray(o.z)[:, : start + n] for o in outs])
                if _accurate(z, mcse):
                    done = start + n
                    break
        out = NutsRecord(*(np.concatenate([np.asarray(f) for f in field]) for field in zip(*outs)))
        bar.close()
        z, stats = recorded(out, done, adapted)
        return (self.shear.to_model(z) if self.shear else z), stats


def recorded(out, done, step_size):
    """(flat draws, the sampler's statistics) of the first ``done`` draws of the buffers
    (position, divergence, leapfrog steps, energy, acceptance, potential per draw)."""
    r = NutsRecord(*(np.asarray(o)[:, :done] for o in out))
    z, diverging, n_steps, energy = r.z, r.diverging, r.num_steps, r.energy
    accept, potential = r.accept_prob, r.potential_energy
    stats = {
        "diverging": diverging,
        "n_steps": n_steps,
        "energy": energy,
        "acceptance_rate": accept,
        "lp": -potential,
        "step_size": np.repeat(np.asarray(step_size)[:, None], done, axis=1),
    }
    return z, stats


BURN_IN = 50  # iterations dropped before the draws of a run that starts adapted (refits)
REFIT_DRAWS = 250
"""Draws per chain of a NUTS refit (4 x 250 by default): a held-out observation's log
predictive density, a mean over the draws, needs far fewer than the fit's constants."""
R_HAT = 1.01  # early stopping also waits for every R-hat to fall below this


def _buffers(state, draws):
    """One buffer per recorded field: (chains, draws, ...) of the field's own dtype."""
    return NutsRecord(
        *(
            jax.ShapeDtypeStruct((f.shape[0], draws, *f.shape[1:]), f.dtype)
            for f in NutsRecord.of(state)
        )
    )


def _accurate(z, mcse) -> bool:
    """Whether draws (chains, draws, d) have every coordinate's MCSE / sd below ``mcse``
    (bulk ESS of at least 1 / mcse^2) and its R-hat below 1.01.

    Both are rank-based, so on the unconstrained draws they equal those of the constrained
    parameters that the diagnostics report.
    """
    from . import chain_stats

    z = np.moveaxis(np.asarray(z), (0, 1), (-2, -1))  # (d, chains, draws)
    if z.shape[-1] < 4:
        return False
    ess = chain_stats.ess(z, method="bulk")
    if not (np.all(np.isfinite(ess)) and np.min(ess) >= 1.0 / mcse**2):
        return False
    if z.shape[-2] < 2:
        return True
    rhat = chain_stats.rhat(z)
    return bool(np.all(rhat < R_HAT))


def nuts_sampler(compiled_model, chains, draws, warmup, target_accept):
    """The compiled NUTS runner of a model and budget (made once, kept on the compiled
    model): an even number of chains in two halves side by side where the process has two
    cores or more."""
    parts = 2 if chains % 2 == 0 and cores() >= 2 else 1
    key = ("nuts", chains, draws, warmup, float(target_accept), parts)
    if key not in compiled_model.compiled:
        compiled_model.compiled[key] = NutsRunner(
            compiled_model, chains, draws, warmup, target_accept, parts
        )
    return compiled_model.compiled[key]


def run_nuts(
    runner,
    compiled_model,
    data,
    obs,
    mode,
    *,
    k_init,
    k_run,
    progress=False,
    mcse=None,
    limit=None,
    step_size=None,
):
    """Run NUTS with chains started from the Laplace approximation: (posterior, stats)."""
    flat, stats = runner.run(
        data,
        obs,
        mode.flat,
        mode.cov,
        k_init=k_init,
        k_run=k_run,
        progress=progress,
        mcse=mcse,
        limit=limit,
        step_size=step_size,
    )
    posterior = compiled_model.constrain(flat, data, obs)
    return posterior, stats


def run_svi(problem, mode, compiled_model, k_run, k_draw, chains, draws, steps, progress):
    """SVI with a full-rank Gaussian guide started at the Laplace approximation."""
    constrained_mode = compiled_model.postprocess_fn(
        mode.unravel(mode.flat), problem.data, problem.obs
    )
    guide = AutoMultivariateNormal(
        problem.model,
        init_loc_fn=init_to_value(
            values={k: v for k, v in constrained_mode.items() if k in compiled_model.z}
        ),
    )
    svi = SVI(problem.model, guide, numpyro.optim.Adam(1e-4), Trace_ELBO(num_particles=4))
    state = svi.init(k_run, problem.data, obs=problem.obs)
    # the guide packs its latent vector in model order; permute the Laplace fit to it
    index = mode.unravel(jnp.arange(mode.flat.shape[0], dtype=jnp.float64))
    sites = guide_sites(guide)
    perm = np.concatenate([np.asarray(index[k]).ravel() for k in sites]).astype(int)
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


@dataclass
class Draws:
    """What a method returns: flat unconstrained draws (chains, draws, d) or constrained
    ones, the sampler's statistics (MCMC only) and anything else to record."""

    flat: object = None
    posterior: dict | None = None
    stats: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


class Method:
    """One way to draw from a campaign's posterior, once its mode and Laplace covariance
    are known: ``prepare`` (compile ahead, while the mode is found), then ``draw``."""

    name = ""
    mcmc = False  # draws from Markov chains: sample_stats, divergences, E-BFMI, its warnings
    bridge_evidence = False  # its draws give bridge-sampling evidence (else the Laplace one)
    reuses_sampler = False  # a loaded fit rebuilds its sampler for refits (prepare)

    def prepare(self, compiled_model, problem, sampling: Sampling):
        """Start compiling what ``draw`` will run; returns the sampler kept on the fit."""
        return None

    def draw(self, problem, compiled_model, mode, sampler, keys, sampling: Sampling) -> Draws:
        raise NotImplementedError

    def refit(self, result, data, keys, chains, draws) -> dict:
        """Flat posterior draws of ``result``'s model on ``data`` (observations held out
        by its masks): by default the Laplace approximation at the new mode."""
        from .mode import posterior_mode

        problem, compiled_model = result.problem, result.transforms
        mode = posterior_mode(problem, compiled_model, x0=result.mode.flat, data=data)
        flat = laplace_draws(mode, keys[1], (chains * draws,), compiled_model)
        return compiled_model.constrain(flat, data, problem.obs)


class Nuts(Method):
    """NUTS in the Laplace metric, chains started from the Laplace approximation."""

    name, mcmc, bridge_evidence, reuses_sampler = "nuts", True, True, True

    def prepare(self, compiled_model, problem, sampling):
        runner = nuts_sampler(
            compiled_model, sampling.chains, sampling.draws, sampling.warmup, sampling.target_accept
        )
        runner.programs(problem.data, problem.obs)
        return runner

    def draw(self, problem, compiled_model, mode, sampler, keys, sampling):
        k_init, k_run, _ = keys
        posterior, stats = run_nuts(
            sampler,
            compiled_model,
            problem.data,
            problem.obs,
            mode,
            k_init=k_init,
            k_run=k_run,
            progress=sampling.progress,
            mcse=sampling.mcse,
        )
        return Draws(posterior=posterior, stats=stats)

    def refit(self, result, data, keys, chains, draws):
        """The fit's own chains rerun on the new data for ``REFIT_DRAWS`` draws, at the
        fit's adapted step sizes after a short burn-in (a loaded fit, whose sampler is not
        at hand, refits by the Laplace approximation)."""
        if result.sampler is None:
            return super().refit(result, data, keys, chains, draws)
        stats = result.datatree.get("sample_stats")
        step_size = None  # fits saved before step sizes were recorded warm up again
        if stats is not None and "step_size" in stats:
            step_size = np.asarray(stats["step_size"].values)[:, -1]
        k_init, k_run = keys
        posterior, _ = run_nuts(
            result.sampler,
            result.transforms,
            data,
            result.problem.obs,
            result.mode,
            k_init=k_init,
            k_run=k_run,
            limit=REFIT_DRAWS,
            step_size=step_size,
        )
        return {k: v.reshape((-1,) + v.shape[2:]) for k, v in posterior.items()}


class Laplace(Method):
    """Draws of the Laplace approximation; its log evidence comes with it."""

    name = "laplace"

    def draw(self, problem, compiled_model, mode, sampler, keys, sampling):
        from .mode import laplace_log_evidence

        flat = laplace_draws(mode, keys[1], (sampling.chains, sampling.draws), compiled_model)
        return Draws(flat=flat, extra={"log_evidence_laplace": laplace_log_evidence(mode)})


class Svi(Method):
    """SVI with a full-rank Gaussian guide started at the Laplace approximation."""

    name = "svi"

    def draw(self, problem, compiled_model, mode, sampler, keys, sampling):
        _, k_run, k_draw = keys
        flat, elbo = run_svi(
            problem,
            mode,
            compiled_model,
            k_run,
            k_draw,
            sampling.chains,
            sampling.draws,
            sampling.svi_steps,
            sampling.progress,
        )
        return Draws(flat=flat, extra={"elbo": elbo})


_BY_NAME = {m.name: m for m in (Nuts(), Svi(), Laplace())}
METHODS = {name: _BY_NAME[name] for name in METHOD_NAMES}
"""Each method by its name; the names, and their order, are ``base/options.py``'s (which the
command line reads without importing NumPyro): a method is added there and here."""
