"""Fit a campaign: NUTS (default), SVI or a Laplace approximation, into an ArviZ DataTree.

Every method starts from the posterior mode, found by a damped Newton iteration in the
unconstrained space, and its Laplace covariance. NUTS then runs in the metric of that
covariance (a dense mass matrix from the data, not adapted from a handful of warmup
draws, never regularised toward the identity), so the exponent's tiny posterior sd costs
no extra leapfrog steps and chains start inside the typical set even for large campaigns.
"""

import functools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import xarray as xr
from jax.flatten_util import ravel_pytree
from numpyro.infer import MCMC, NUTS, SVI, Predictive, Trace_ELBO, init_to_value
from numpyro.infer.autoguide import AutoMultivariateNormal
from numpyro.infer.util import log_likelihood

from .campaign import load_campaign
from .errors import InputError
from .io import atomic_path
from .models import ModelSpec, blocks_of, build_data, crater_model, resolve_priors

METHODS = ("nuts", "svi", "laplace")
HDI_PROB = 0.94
R_HAT_MAX = 1.01
ESS_MIN = 400
BFMI_MIN = 0.3

_COMPILE_SECONDS = [0.0]


def _on_duration(event, seconds, **kwargs):
    if event.startswith("/jax/core/compile") or "compile" in event and "cache" not in event:
        _COMPILE_SECONDS[0] += seconds


jax.monitoring.register_event_duration_secs_listener(_on_duration)


@dataclass
class Mode:
    """The posterior mode in unconstrained space and its Laplace covariance."""

    flat: jax.Array
    cov: jax.Array
    potential: float
    iterations: int
    converged: bool
    unravel: callable = field(repr=False)


def find_mode(potential, x0, args=(), max_iter=200, tol=1e-9) -> tuple:
    """Minimise ``potential`` (a function of a flat vector) by damped saddle-free Newton.

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. ``potential(x, *args)``; ``args`` are traced, so one compilation
    serves every data set of the same shapes. Returns (x, H, value, iterations, converged).
    """
    x = jnp.asarray(x0, dtype=jnp.float64)
    lam, converged, it = 1e-6, False, 0
    fx, g, H, step = _newton_terms(potential, x, lam, args)
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        decrement = float(-g @ step)
        if not math.isfinite(decrement):
            break
        if decrement < tol:
            converged = True
            break
        f_new, g_new, H_new, step_new = _newton_terms(potential, x + step, lam / 10, args)
        if bool(jnp.isfinite(f_new)) and float(f_new) <= float(fx) + 1e-12:
            x, fx, g, H, step = x + step, f_new, g_new, H_new, step_new
            lam = max(lam / 10, 1e-12)
        else:
            lam *= 10
            if lam > 1e8:
                break
            fx, g, H, step = _newton_terms(potential, x, lam, args)
    return x, H, float(fx), it, converged


@functools.partial(jax.jit, static_argnums=0)
def _newton_terms(potential, x, lam, args):
    grad = jax.grad(potential)
    H = jax.jacfwd(grad)(x, *args)
    g = grad(x, *args)
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    step = -V @ ((V.T @ g) / (jnp.abs(w) + lam * jnp.max(jnp.abs(w)) + 1e-300))
    return potential(x, *args), g, H, step


def _laplace_cov(H):
    """The inverse of a Hessian made positive definite (eigenvalues floored)."""
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    floor = jnp.max(jnp.abs(w)) * 1e-12
    w = jnp.where(w > floor, w, jnp.maximum(jnp.abs(w), floor))
    return (V / w) @ V.T, bool(jnp.all(jnp.linalg.eigvalsh(0.5 * (H + H.T)) > 0))


@dataclass
class Problem:
    """A campaign turned into a model: what every method needs."""

    ds: xr.Dataset
    spec: ModelSpec
    priors: dict
    data: dict
    obs: dict
    labels: dict
    model: callable


def build_problem(
    campaign, model="sh", *, priors=None, likelihood="lognormal", pool=(), eiv=False, blocks=None
) -> Problem:
    """Assemble the model of a campaign (a path or a loaded Dataset)."""
    ds = campaign if isinstance(campaign, xr.Dataset) else load_campaign(campaign)
    found = blocks_of(ds)
    if blocks is not None:
        missing = [b for b in blocks if b not in found]
        if missing:
            raise InputError(f"the campaign does not measure {', '.join(missing)}")
        found = tuple(b for b in found if b in blocks)
    spec = ModelSpec(law=model, blocks=found, likelihood=likelihood, pool=tuple(pool), eiv=eiv)
    data, obs, labels = build_data(ds, spec)
    campaign_priors = json.loads(ds.attrs.get("priors", "{}") or "{}")
    campaign_priors = {k: v for k, v in campaign_priors.items() if k in spec.parameter_names()}
    pri = resolve_priors(model, spec.parameter_names(), campaign_priors, priors)
    model = functools.partial(crater_model, spec=spec, priors=pri)
    return Problem(ds, spec, pri, data, obs, labels, model)


def _prior_median(spec: dict) -> float:
    kind = spec["dist"]
    if kind == "lognormal":
        return math.exp(spec["loc"])
    if kind in ("normal", "truncnormal"):
        return min(max(spec["loc"], spec.get("low", -math.inf)), spec.get("high", math.inf))
    if kind == "uniform":
        return 0.5 * (spec["low"] + spec["high"])
    return 0.674 * spec["scale"]  # halfnormal


@dataclass(eq=False)
class Transforms:
    """A model's potential and constraining maps, compiled once for all data of its shapes.

    Each takes ``(u, data, obs)``: unconstrained values, then the model's data arrays.
    """

    potential_fn: callable
    postprocess_fn: callable
    z: dict  # initial unconstrained values
    unravel: callable


def model_transforms(problem: Problem) -> Transforms:
    """Potential energy and transforms of a problem, jitted (no eager op-by-op tracing)."""
    from numpyro.infer.util import constrain_fn, potential_energy, unconstrain_fn

    model = problem.model
    init = {
        n: jnp.asarray(_prior_median(problem.priors[n]), dtype=jnp.float64)
        for n in problem.spec.parameter_names()
        if problem.priors[n]["dist"] != "fixed"
    }
    for group in problem.spec.pool:
        init[f"z_{group}"] = jnp.zeros(problem.data[f"{group}_ids"].shape[0])
    if problem.spec.eiv and problem.data["eiv_idx"].shape[0]:
        init["h_z"] = jnp.zeros(problem.data["eiv_idx"].shape[0])
    z = jax.jit(lambda v, d, o: unconstrain_fn(model, (d,), {"obs": o}, v))(
        init, problem.data, problem.obs
    )
    potential = jax.jit(lambda u, d, o: potential_energy(model, (d,), {"obs": o}, u))
    post = jax.jit(
        lambda u, d, o: constrain_fn(model, (d,), {"obs": o}, u, return_deterministic=True)
    )
    return Transforms(potential, post, z, ravel_pytree(z)[1])


def posterior_mode(problem: Problem, info: Transforms | None = None) -> tuple:
    """The posterior mode of a problem and its Laplace covariance (unconstrained space)."""
    info = info or model_transforms(problem)
    flat0, unravel = ravel_pytree(info.z)
    x, H, fx, it, converged = find_mode(_flat_potential(info), flat0, (problem.data, problem.obs))
    cov, pd = _laplace_cov(H)
    return Mode(x, cov, fx, it, converged and pd, unravel), info


@functools.lru_cache(maxsize=32)
def _flat_potential(info):
    def potential(v, data, obs):
        return info.potential_fn(info.unravel(v), data, obs)

    return potential


def _constrain(info, flat_draws, data, obs):
    """Constrained samples (dict of arrays, leading sample dims kept) from flat draws."""
    lead = flat_draws.shape[:-1]
    flat = flat_draws.reshape(-1, flat_draws.shape[-1])
    out = _batched_postprocess(info)(flat, data, obs)
    return {k: np.asarray(v).reshape(lead + v.shape[1:]) for k, v in out.items()}


@functools.lru_cache(maxsize=32)
def _batched_postprocess(info):
    return jax.jit(
        jax.vmap(
            lambda v, d, o: info.postprocess_fn(info.unravel(v), d, o), in_axes=(0, None, None)
        )
    )


@functools.lru_cache(maxsize=32)
def _batched_log_likelihood(model):
    return jax.jit(lambda s, d, o: log_likelihood(model, s, d, obs=o))


@dataclass
class FitResult:
    """A fit: the DataTree and everything the report needs."""

    datatree: xr.DataTree
    spec: ModelSpec
    method: str
    seed: int
    parameters: dict
    diagnostics: dict
    runtime: dict
    priors: dict
    extra: dict = field(default_factory=dict)
    problem: "Problem | None" = field(default=None, repr=False)
    mode: "Mode | None" = field(default=None, repr=False)
    transforms: "Transforms | None" = field(default=None, repr=False)
    sampler: object = field(default=None, repr=False)  # the MCMC object, reused by refits

    def to_dict(self) -> dict:
        """The JSON object of ``crater-infer fit --json``."""
        return {
            "model": self.spec.law,
            "method": self.method,
            "seed": self.seed,
            "observables": list(self.spec.blocks),
            "parameters": self.parameters,
            "diagnostics": self.diagnostics,
            "runtime_s": self.runtime,
            **self.extra,
        }

    def save(self, path, force=False) -> Path:
        """Write the DataTree to NetCDF atomically; never replace a file without ``force``."""
        with atomic_path(path, force=force) as tmp:
            self.datatree.to_netcdf(tmp)
        return Path(path)

    def table(self) -> str:
        """A readable summary table."""
        lines = [
            f"{self.spec.law} fit by {self.method} on {', '.join(self.spec.blocks)} "
            f"({self.runtime['total']:.1f} s)",
            f"{'parameter':<12}{'mean':>11}{'sd':>11}{'hdi 3%':>11}{'hdi 97%':>11}"
            f"{'r_hat':>7}{'ess':>7}{'mcse':>10}",
        ]
        for name, s in self.parameters.items():
            lines.append(
                f"{name:<12}{s['mean']:>11.4g}{s['sd']:>11.3g}{s['hdi_low']:>11.4g}"
                f"{s['hdi_high']:>11.4g}{_num(s['r_hat'], '.3f'):>7}"
                f"{_num(s['ess_bulk'], '.0f'):>7}{s['mcse_mean']:>10.2g}"
            )
        d = self.diagnostics
        lines.append(
            f"divergences {d['divergences']}, max r_hat {_num(d['max_r_hat'], '.3f')}, "
            f"min ess_bulk {_num(d['min_ess_bulk'], '.0f')}"
        )
        lines += [f"WARNING: {w}" for w in d["warnings"]] or ["diagnostics: all clear"]
        return "\n".join(lines)


def _num(x, fmt):
    return "nan" if x is None or not math.isfinite(x) else format(x, fmt)


def fit(
    campaign,
    model="sh",
    *,
    method="nuts",
    chains=4,
    draws=1000,
    warmup=500,
    seed=0,
    priors=None,
    likelihood="lognormal",
    pool=(),
    eiv=False,
    progress=False,
    target_accept=0.85,
    svi_steps=2000,
    prior_draws=500,
    blocks=None,
) -> FitResult:
    """Fit a crater law to a campaign and return a :class:`FitResult`.

    ``campaign`` is a path or a loaded Dataset; ``model`` a law name (``sh``,
    ``sh-free``, ``sh-derived``, ``quarter``, ``spreading``, ``spreading-clanet``,
    ``power-e``). The model holds one observation block per observable the campaign
    measured. ``priors`` overrides the defaults (and those of ``campaign.toml``);
    ``likelihood`` is ``lognormal`` or ``student``; ``pool`` any of ``liquid``,
    ``grain`` (partial pooling of the prefactor); ``eiv`` makes true release heights
    latent where the campaign gives ``h_err``.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    for name, v, low in (("chains", chains, 1), ("draws", draws, 10), ("warmup", warmup, 0)):
        if not isinstance(v, int) or v < low:
            raise InputError(f"{name} must be a whole number of at least {low} (got {v})")
    t_start, c_start = time.perf_counter(), _COMPILE_SECONDS[0]
    problem = build_problem(
        campaign, model, priors=priors, likelihood=likelihood, pool=pool, eiv=eiv, blocks=blocks
    )
    mode, info = posterior_mode(problem)
    t_mode = time.perf_counter()
    key = jax.random.PRNGKey(seed)
    k_init, k_run, k_ppc, k_prior = jax.random.split(key, 4)
    sample_stats, extra, posterior, sampler = {}, {}, None, None
    if method == "nuts":
        sampler = _nuts_sampler(problem, mode, chains, draws, warmup, target_accept, progress)
        posterior, sample_stats = _run_nuts(
            sampler, problem.data, problem.obs, mode, k_init, k_run, chains
        )
    elif method == "laplace":
        L = jnp.linalg.cholesky(mode.cov)
        flat = mode.flat + jax.random.normal(k_run, (chains, draws, mode.flat.shape[0])) @ L.T
        extra["log_evidence_laplace"] = laplace_log_evidence(mode)
    else:
        flat, elbo = _svi(problem, mode, info, k_run, k_ppc, chains, draws, svi_steps, progress)
        extra["elbo"] = elbo
    if posterior is None:
        posterior = _constrain(info, flat, problem.data, problem.obs)
    t_sample = time.perf_counter()

    dt = _datatree(problem, posterior, sample_stats, k_ppc, k_prior, prior_draws, chains, draws)
    t_end = time.perf_counter()
    dt.attrs.update(_attrs(problem, method, seed, chains, draws, warmup, mode))
    parameters, diagnostics = _diagnose(dt, problem, method, mode)
    runtime = {
        "total": t_end - t_start,
        "compile": _COMPILE_SECONDS[0] - c_start,
        "mode": t_mode - t_start,
        "sampling": t_sample - t_mode,  # warmup and draws, or the optimisation and draws
        "postprocess": t_end - t_sample,
    }
    ess = [p["ess_bulk"] for p in parameters.values() if math.isfinite(p["ess_bulk"])]
    if ess and runtime["sampling"] > 0:
        runtime["min_ess_bulk_per_s"] = min(ess) / runtime["sampling"]
    return FitResult(
        dt,
        problem.spec,
        method,
        seed,
        parameters,
        diagnostics,
        runtime,
        problem.priors,
        extra,
        problem,
        mode,
        info,
        sampler,
    )


def unconstrained_draws(result: FitResult):
    """The posterior draws as flat unconstrained vectors, shape (chains, draws, d)."""
    from numpyro.infer.util import unconstrain_fn

    problem, info = result.problem, result.transforms
    post = result.datatree.posterior
    latent = {k: jnp.asarray(post[k].values) for k in info.z}
    chains, draws = post.sizes["chain"], post.sizes["draw"]
    flat_latent = {k: v.reshape((chains * draws,) + v.shape[2:]) for k, v in latent.items()}
    u = jax.jit(
        jax.vmap(
            lambda v, d, o: unconstrain_fn(problem.model, (d,), {"obs": o}, v),
            in_axes=(0, None, None),
        )
    )(flat_latent, problem.data, problem.obs)
    flat = jax.vmap(lambda d: ravel_pytree(d)[0])(u)
    return flat.reshape(chains, draws, -1)


def refit(result: FitResult, masks: dict, seed: int = 0, chains=None, draws=None) -> dict:
    """Posterior draws (flat over chains and draws) with the observations in ``masks`` held out.

    ``masks`` maps a block name to a boolean array, False where an observation is left
    out. The refit reuses the fit's compiled model and sampler (same shapes, other mask):
    NUTS refits rerun the same MCMC; Laplace and SVI fits refit by the Laplace
    approximation at the new mode.
    """
    problem, info = result.problem, result.transforms
    data = dict(problem.data)
    for block, keep in masks.items():
        data[f"{block}_mask"] = jnp.asarray(keep, dtype=bool)
    key = jax.random.PRNGKey(seed)
    k_init, k_run = jax.random.split(key)
    if result.method == "nuts" and result.sampler is not None:
        posterior, _ = _run_nuts(
            result.sampler, data, problem.obs, result.mode, k_init, k_run, result.sampler.num_chains
        )
        return {k: v.reshape((-1,) + v.shape[2:]) for k, v in posterior.items()}
    x, H, fx, it, converged = find_mode(
        _flat_potential(info), result.mode.flat, (data, problem.obs)
    )
    cov, _ = _laplace_cov(H)
    n = (chains or 2) * (draws or 1000)
    flat = x + jax.random.normal(k_run, (n, x.shape[0])) @ jnp.linalg.cholesky(cov).T
    return _constrain(info, flat, data, problem.obs)


def pointwise_log_likelihood(result: FitResult, samples: dict) -> dict:
    """log p(y_i | theta_s) of every observation at the draws ``samples`` (flat), per block."""
    problem = result.problem
    ll = _batched_log_likelihood(problem.model)(
        {k: jnp.asarray(v) for k, v in samples.items()}, problem.data, problem.obs
    )
    return {k: np.asarray(v) for k, v in ll.items() if k in problem.spec.blocks}


def laplace_log_evidence(mode: Mode) -> float:
    """Laplace estimate of log p(data): -U(mode) + d/2 log(2 pi) + 1/2 log det(cov)."""
    d = mode.flat.shape[0]
    sign, logdet = jnp.linalg.slogdet(mode.cov)
    return float(-mode.potential + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet)


def _nuts_sampler(problem, mode, chains, draws, warmup, target_accept, progress):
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


def _run_nuts(mcmc, data, obs, mode, k_init, k_run, chains):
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


def _svi(problem, mode, info, k_run, k_draw, chains, draws, steps, progress):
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


def _obs_dims(problem):
    return {b: [f"{b}_obs"] for b in problem.spec.blocks}


def _datatree(problem, posterior, sample_stats, k_ppc, k_prior, prior_draws, chains, draws):
    """ArviZ DataTree with every group a model comparison or a check needs."""
    blocks = problem.spec.blocks
    flat = {k: v.reshape((chains * draws,) + v.shape[2:]) for k, v in posterior.items()}

    @jax.jit
    def predictive(key, key_prior, s, data, obs):
        ll = log_likelihood(problem.model, s, data, obs=obs)
        ppc = Predictive(problem.model, posterior_samples=s, return_sites=list(blocks))(key, data)
        prior = Predictive(problem.model, num_samples=prior_draws)(key_prior, data)
        return ll, ppc, prior

    ll, ppc, prior = predictive(k_ppc, k_prior, flat, problem.data, problem.obs)
    ll = {k: np.asarray(v).reshape(chains, draws, -1) for k, v in ll.items() if k in blocks}
    ppc = {k: np.asarray(v).reshape(chains, draws, -1) for k, v in ppc.items()}
    prior_params = {
        k: np.asarray(v)[None] for k, v in prior.items() if k not in blocks and k in posterior
    }
    prior_pred = {k: np.asarray(v)[None] for k, v in prior.items() if k in blocks}
    data = problem.data
    constant = {}
    for b in ("Dc", "dc", "Dg"):
        if b in blocks:
            constant[f"{b}_impact"] = np.asarray(data[f"{b}_idx"])
    if "morphology" in blocks:
        constant["morphology_impact"] = np.asarray(data["m_idx"])
    if "Estar" in blocks:
        constant["Estar_transition"] = np.arange(len(problem.obs["Estar"]))
    for k in ("D", "E"):
        constant[k] = np.asarray(data["x"][k])
    dims = {
        **_obs_dims(problem),
        "D": ["impact"],
        "E": ["impact"],
        **{f"{b}_impact": [f"{b}_obs"] for b in blocks if b != "Estar"},
        "Estar_transition": ["Estar_obs"],
        "z_liquid": ["liquid"],
        "z_grain": ["grain"],
        "h_z": ["eiv_row"],
        "E_true": ["eiv_row"],
    }
    coords = {"liquid": list(problem.labels["liquid"]), "grain": list(problem.labels["grain"])}
    groups = {
        "posterior": posterior,
        "log_likelihood": ll,
        "posterior_predictive": ppc,
        "prior": prior_params,
        "prior_predictive": prior_pred,
        "observed_data": {k: np.asarray(v) for k, v in problem.obs.items()},
        "constant_data": constant,
    }
    if sample_stats:
        groups["sample_stats"] = sample_stats
    return az.from_dict(groups, dims=dims, coords=coords)


def _attrs(problem, method, seed, chains, draws, warmup, mode):
    from . import __version__

    ds = problem.ds
    return {
        "campaign_title": ds.attrs.get("title", ""),
        "campaign_source": ds.attrs.get("source", ""),
        "campaign_synthetic": int(ds.attrs.get("synthetic", 0)),
        "campaign_n_impacts": int(ds.sizes["impact"]),
        "observations_fingerprint": observations_fingerprint(problem.obs),
        "model": problem.spec.law,
        "observables": ",".join(problem.spec.blocks),
        "likelihood": problem.spec.likelihood,
        "pool": ",".join(problem.spec.pool),
        "eiv": int(problem.spec.eiv),
        "priors": json.dumps(problem.priors),
        "method": method,
        "seed": int(seed),
        "chains": int(chains),
        "draws": int(draws),
        "warmup": int(warmup),
        "mode_converged": int(mode.converged),
        "crater_infer_version": __version__,
    }


def observations_fingerprint(obs: dict) -> str:
    """A hash of the observations a fit used; fits compare only if theirs agree."""
    import hashlib

    h = hashlib.sha256()
    for k in sorted(obs):
        h.update(k.encode())
        h.update(np.ascontiguousarray(np.asarray(obs[k], dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def _diagnose(dt, problem, method, mode):
    names = [n for n in problem.spec.parameter_names() if n in dt.posterior]
    summary = az.summary(dt, var_names=names, ci_prob=HDI_PROB, ci_kind="hdi", round_to="none")
    low_col = next(c for c in summary.columns if c.endswith("_lb"))
    high_col = next(c for c in summary.columns if c.endswith("_ub"))
    params = {}
    for name in names:
        row = summary.loc[name]
        params[name] = {
            "mean": float(row["mean"]),
            "sd": float(row["sd"]),
            "hdi_low": float(row[low_col]),
            "hdi_high": float(row[high_col]),
            "r_hat": float(row["r_hat"]),
            "ess_bulk": float(row["ess_bulk"]),
            "ess_tail": float(row["ess_tail"]),
            "mcse_mean": float(row["mcse_mean"]),
        }
    warnings = []
    divergences = 0
    r_hats = [p["r_hat"] for p in params.values() if math.isfinite(p["r_hat"])]
    ess = [p["ess_bulk"] for p in params.values() if math.isfinite(p["ess_bulk"])]
    if not mode.converged:
        warnings.append(
            "the posterior mode search did not converge; the Laplace metric may "
            "be poor: check the priors, or run more warmup"
        )
    if method == "nuts":
        divergences = int(dt.sample_stats["diverging"].sum())
        if divergences:
            warnings.append(
                f"{divergences} divergent transitions: raise target_accept "
                "(--target-accept 0.95) or reparametrise (e.g. drop pooling)"
            )
        if r_hats and max(r_hats) > R_HAT_MAX:
            worst = max(params, key=lambda n: params[n]["r_hat"])
            warnings.append(
                f"r_hat of {worst} is {params[worst]['r_hat']:.3f} > {R_HAT_MAX}: "
                "chains disagree; run more warmup and draws"
            )
        if ess and min(ess) < ESS_MIN:
            worst = min(params, key=lambda n: params[n]["ess_bulk"])
            warnings.append(
                f"bulk ESS of {worst} is {params[worst]['ess_bulk']:.0f} < "
                f"{ESS_MIN}: run more draws"
            )
        bfmi = np.asarray(az.bfmi(dt)["energy"].values).ravel()
        if bfmi.size and np.nanmin(bfmi) < BFMI_MIN:
            warnings.append(
                f"E-BFMI {np.nanmin(bfmi):.2f} < {BFMI_MIN}: the sampler explores "
                "the energy poorly; reparametrise or tighten priors"
            )
    else:
        warnings.append(
            f"{method} is an approximation: intervals are Gaussian in the "
            "unconstrained space; confirm with --method nuts"
        )
    diagnostics = {
        "divergences": divergences,
        "max_r_hat": max(r_hats) if r_hats else float("nan"),
        "min_ess_bulk": min(ess) if ess else float("nan"),
        "max_mcse_over_sd": max(p["mcse_mean"] / p["sd"] for p in params.values() if p["sd"] > 0),
        "warnings": warnings,
    }
    if method == "nuts":
        diagnostics["bfmi_min"] = float(np.nanmin(bfmi))
        diagnostics["mean_leapfrog_steps"] = float(dt.sample_stats["n_steps"].mean())
    return params, diagnostics


def load_fit(path) -> xr.DataTree:
    """Read a fit saved by :meth:`FitResult.save`."""
    return xr.open_datatree(path)


__all__ = [
    "FitResult",
    "METHODS",
    "build_problem",
    "fit",
    "find_mode",
    "load_fit",
    "observations_fingerprint",
    "posterior_mode",
]
