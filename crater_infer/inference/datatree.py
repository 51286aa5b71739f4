"""The fit as an ArviZ DataTree: draws, log likelihood, predictive checks, provenance."""

import json
import math

import arviz as az
import jax
import numpy as np
from numpyro.infer.util import log_likelihood

from .. import physics as ph
from .._version import __version__
from ..campaign.schema import IMPACT_COLUMNS
from ..campaign.units import SI_UNITS
from .transforms import ROWS, over_rows


def _obs_dims(problem):
    return {b: [f"{b}_obs"] for b in problem.spec.blocks}


POINTWISE_VALUES = 10**8
"""At most this many values (800 MB in float64) in each of the pointwise groups (the log
likelihood and the posterior predictive draws); beyond, they keep every k-th draw of each
chain, so a fit of 100,000 impacts stays within a few GiB. PSIS-LOO needs no more."""

CHUNK_VALUES = 2**22  # pointwise values computed per compiled call (bounds the work memory)


def pointwise_thinning(chains, draws, n_pointwise) -> int:
    """Keep every k-th draw in the pointwise groups: the smallest k within the budget."""
    return max(1, math.ceil(chains * draws * max(n_pointwise, 1) / POINTWISE_VALUES))


def padded_width(problem) -> int:
    """Observations of all blocks together, padding included: one draw's pointwise values."""
    return sum(np.shape(problem.obs[b])[0] for b in problem.spec.blocks)


def chunk_sizes(problem, prior_draws) -> tuple[int, int]:
    """Draws per call of the posterior and prior passes (the same for any budget)."""
    per_call = max(1, CHUNK_VALUES // max(padded_width(problem), 1))
    return min(ROWS, per_call), min(prior_draws, per_call)


def predictive_draws(info, problem, prior_draws):
    """Compiled passes for the log likelihood and predictive draws, a chunk of draws a call.

    Each draw has its own random key, so the draws do not depend on the chunking.
    """
    from numpyro import handlers

    blocks, model = problem.spec.blocks, info.model
    data, obs = problem.data, problem.obs
    chunk, prior_chunk = chunk_sizes(problem, prior_draws)

    def one(key, sample, data):
        seeded = handlers.seed(handlers.substitute(model, data=sample), key)
        trace = handlers.trace(seeded).get_trace(data)
        return {b: trace[b]["value"] for b in blocks}

    def one_prior(key, data):
        trace = handlers.trace(handlers.seed(model, key)).get_trace(data)
        kinds = ("sample", "deterministic")
        return {k: site["value"] for k, site in trace.items() if site["type"] in kinds}

    def draw_keys(key, idx):  # draw i's key, whatever the chunk it falls in
        return jax.vmap(lambda i: jax.random.fold_in(key, i))(idx)

    def posterior_pass(key, idx, s, data, obs):
        keys = draw_keys(key, idx)
        ll = log_likelihood(model, s, data, obs=obs)
        ppc = jax.vmap(one, in_axes=(0, 0, None))(keys, s, data)
        return {**{("ll", b): ll[b] for b in blocks}, **{("ppc", b): ppc[b] for b in blocks}}

    def prior_pass(key, idx, data):
        return jax.vmap(one_prior, in_axes=(0, None))(draw_keys(key, idx), data)

    samples = {
        k: jax.ShapeDtypeStruct((chunk, *v.shape[1:]), v.dtype)
        for k, v in info.postprocess_program(data, obs).out_shapes().items()
    }
    key = jax.ShapeDtypeStruct((2,), np.uint32)  # a PRNG key

    def idx(n):
        return jax.ShapeDtypeStruct((n,), np.int64)

    name = f"predictive-{'-'.join(blocks)}"
    post = info.program(f"{name}-posterior", posterior_pass, (key, idx(chunk), samples, data, obs))
    prior = info.program(f"{name}-prior", prior_pass, (key, idx(prior_chunk), data))
    return post, prior, chunk, prior_chunk


def build_datatree(
    problem, info, posterior, sample_stats, k_ppc, k_prior, prior_draws, chains, draws
):
    """ArviZ DataTree with every group a model comparison or a check needs.

    The pointwise groups keep every draw up to :data:`POINTWISE_VALUES` values and every
    k-th draw beyond (``pointwise_thinning``, recorded in the attributes).
    """
    blocks = problem.spec.blocks
    n = problem.counts  # without the padding
    thin = pointwise_thinning(chains, draws, padded_width(problem))
    kept = len(range(0, draws, thin))
    flat = {k: v[:, ::thin].reshape((chains * kept,) + v.shape[2:]) for k, v in posterior.items()}
    posterior_pass, prior_pass, chunk, prior_chunk = predictive_draws(info, problem, prior_draws)

    def unpadded(name, v):  # a block's values without its padding rows
        block = name[-1] if isinstance(name, tuple) else name
        return v[..., : n[block]] if block in blocks else v

    both = over_rows(
        posterior_pass,
        chains * kept,
        chunk,
        lambda idx: (k_ppc, idx, {k: v[idx] for k, v in flat.items()}, problem.data, problem.obs),
        unpadded,
    )
    prior = over_rows(
        prior_pass, prior_draws, prior_chunk, lambda idx: (k_prior, idx, problem.data), unpadded
    )
    ll = {b: both["ll", b].reshape(chains, kept, -1) for b in blocks}
    ppc = {b: both["ppc", b].reshape(chains, kept, -1) for b in blocks}
    prior_params = {k: v[None] for k, v in prior.items() if k not in blocks and k in posterior}
    prior_pred = {k: prior[k][None] for k in blocks}
    data = problem.data
    constant = {}
    for b in ph.measured_columns():
        if b in blocks:
            constant[f"{b}_impact"] = np.asarray(data.block(b).idx)[: n[b]]
    if "Estar" in blocks:
        constant["Estar_transition"] = np.arange(n["Estar"])
        constant["Estar_liquid"] = problem.ds.transition_liquid.values.astype(str)[: n["Estar"]]
        constant["Estar_grain"] = problem.ds.transition_grain.values.astype(str)[: n["Estar"]]
    for k in ph.impact.FIELDS:  # what plotting needs, without reloading the campaign
        constant[k] = np.asarray(getattr(data.impacts, k))[: n["impact"]]
    constant["Pi"] = np.asarray(ph.pi_group(constant["E"], constant["D"], constant["rho"]))
    for k in ("U", "h", "file_row"):  # how each impact was given (h: nan where E or U was)
        if k in problem.ds:
            constant[k] = np.asarray(problem.ds[k].values)[: n["impact"]]
    constant["impact_liquid"] = problem.ds.liquid.values.astype(str)
    constant["impact_grain"] = problem.ds.grain.values.astype(str)
    dims = {
        **_obs_dims(problem),
        **{
            k: ["impact"]
            for k in (*ph.impact.FIELDS, "Pi", "impact_liquid", "impact_grain")
            + ("U", "h", "file_row")
            if k in constant
        },
        **{f"{b}_impact": [f"{b}_obs"] for b in blocks if b != "Estar"},
        "Estar_transition": ["Estar_obs"],
        "Estar_liquid": ["Estar_obs"],
        "Estar_grain": ["Estar_obs"],
        "z_liquid": ["liquid"],
        "z_grain": ["grain"],
        "h_z": ["eiv_row"],
        "D_z": ["eiv_size"],
        "D_true": ["eiv_size"],
        "E_true": ["eiv_impact"],
    }
    coords = {"liquid": list(problem.labels["liquid"]), "grain": list(problem.labels["grain"])}
    groups = {
        "posterior": posterior,
        "log_likelihood": ll,
        "posterior_predictive": ppc,
        "prior": prior_params,
        "prior_predictive": prior_pred,
        "observed_data": {k: np.asarray(v) for k, v in problem.real_obs.items()},
        "constant_data": constant,
    }
    if sample_stats:
        groups["sample_stats"] = sample_stats
    dt = az.from_dict(groups, dims=dims, coords=coords)
    dt.attrs["pointwise_thinning"] = thin
    if thin > 1:  # the pointwise groups' draws are the posterior's draws 0, k, 2k, ...
        for g in ("log_likelihood", "posterior_predictive"):
            dt[g] = dt[g].to_dataset().assign_coords(draw=np.arange(0, draws, thin))
    const = dt["constant_data"].to_dataset()
    for name in const.data_vars:
        kind = IMPACT_COLUMNS.get(name)
        if kind is not None:
            const[name].attrs["units"] = SI_UNITS[kind] or "1"
    const["E"].attrs["units"] = "J"
    const["Pi"].attrs.update(units="1", long_name="E / (rho g D^4)")
    for k, unit in (("U", "m/s"), ("h", "m")):
        if k in const:
            const[k].attrs["units"] = unit
    for b in problem.spec.blocks:
        if b != "morphology":
            dt["observed_data"][b].attrs["units"] = "J" if b == "Estar" else "m"
    dt["constant_data"] = const
    return dt


def fit_attrs(problem, method, seed, chains, draws, warmup, mode, target_accept):
    ds = problem.ds
    return {
        "campaign_title": ds.attrs.get("title", ""),
        "campaign_source": ds.attrs.get("source", ""),
        "campaign_path": ds.attrs.get("path", ""),
        "campaign_laws_file": ds.attrs.get("laws_file", ""),
        "campaign_synthetic": int(ds.attrs.get("synthetic", 0)),
        **{f"campaign_{k}": ds.attrs.get(k, "") for k in ("who", "when", "notes")},
        "campaign_n_impacts": int(ds.sizes["impact"]),
        "observations_fingerprint": observations_fingerprint(problem.real_obs),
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
        "target_accept": float(target_accept),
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
