"""The fit as an ArviZ DataTree: draws, log likelihood, predictive checks, provenance."""

import json
import math

import numpy as np

from .. import physics as ph
from .._version import __version__
from ..campaign.schema import IMPACT_COLUMNS
from ..campaign.units import SI_UNITS
from .keys import generator
from .pointwise import prior_samples


def _obs_dims(problem):
    return {b: [f"{b}_obs"] for b in problem.spec.observables}


POINTWISE_VALUES = 10**8
"""At most this many values (800 MB in float64) in each of the pointwise groups (the log
likelihood and the posterior predictive draws); beyond, they keep every k-th draw of each
chain, so a fit of 100,000 impacts stays within a few GiB. PSIS-LOO needs no more."""


def pointwise_thinning(chains, draws, n_pointwise) -> int:
    """Keep every k-th draw in the pointwise groups: the smallest k within the budget."""
    return max(1, math.ceil(chains * draws * max(n_pointwise, 1) / POINTWISE_VALUES))


def padded_width(problem) -> int:
    """Observations of all blocks together, padding included: one draw's pointwise values."""
    return sum(np.shape(problem.obs[b])[0] for b in problem.spec.observables)


def chunk_size(problem, compiled_model) -> int:
    """Draws per call of the forward program (the same for any budget)."""
    return compiled_model.rows(problem.data)


def predictive_draws(compiled_model, problem, prior_draws=None):
    """The forward program of the problem's shapes (compiled ahead; ``prior_draws`` is
    not needed: the prior's draws are run in the posterior's chunks)."""
    return compiled_model.forward_program(problem.data, chunk_size(problem, compiled_model))


def _latent_prior(compiled_model, n, rng) -> dict:
    """Draws of the standard normal latent sites (pooled offsets, errors in variables)."""
    return {
        k: rng.standard_normal((n, *np.shape(v)))
        for k, v in compiled_model.z.items()
        if k.startswith(("z_", "h_z", "D_z"))
    }


def predictive(compiled_model, problem, samples, rng, rows) -> tuple[dict, dict, dict]:
    """(pointwise log likelihood, new observations, deterministic sites) of every block
    at constrained ``samples`` (flat over draws), each block without its padding."""
    from .pointwise import new_observations
    from .transforms import observable_log_likelihood

    spec, n = problem.spec, problem.counts
    f = compiled_model.forecast(samples, problem.data, rows)
    ll, new = {}, {}
    for b in spec.observables:
        ll[b] = observable_log_likelihood(b, f, problem.obs[b], spec)[..., : n[b]]
        if b == "morphology":
            new[b] = new_observations(b, rng, logits=f["logits", b][..., : n[b]])
        else:
            loc, scale = f["loc", b][..., : n[b]], f["scale", b][..., : n[b]]
            new[b] = new_observations(b, rng, loc, scale, spec=spec)
    det = {k[1]: v for k, v in f.items() if k[0] == "det"}
    return ll, new, det


def _pointwise(problem, compiled_model, posterior, k_ppc, k_prior, prior_draws, thin) -> dict:
    """The log likelihood, posterior predictive, prior and prior predictive groups."""
    chains, draws = next(iter(posterior.values())).shape[:2]
    kept = len(range(0, draws, thin))
    flat = {k: v[:, ::thin].reshape((chains * kept,) + v.shape[2:]) for k, v in posterior.items()}
    rows = chunk_size(problem, compiled_model)
    ll, ppc, _ = predictive(compiled_model, problem, flat, generator(k_ppc), rows)
    # the prior's draws: the parameters from their priors (in NumPy), then the same program
    rng = generator(k_prior)
    drawn = prior_samples(
        [k for k in problem.spec.parameter_names() if k in compiled_model.z],
        problem.priors,
        prior_draws,
        rng,
    )
    drawn |= _latent_prior(compiled_model, prior_draws, rng)
    _, prior_new, prior_det = predictive(compiled_model, problem, drawn, rng, rows)
    return {
        "log_likelihood": {b: v.reshape(chains, kept, -1) for b, v in ll.items()},
        "posterior_predictive": {b: v.reshape(chains, kept, -1) for b, v in ppc.items()},
        "prior": {k: v[None] for k, v in {**drawn, **prior_det}.items() if k in posterior},
        "prior_predictive": {k: v[None] for k, v in prior_new.items()},
    }


def build_datatree(
    problem, compiled_model, posterior, sample_stats, k_ppc, k_prior, prior_draws, pointwise=True
):
    """ArviZ DataTree with every group a model comparison or a check needs (without
    ``pointwise``: the draws, observations and constants alone, without the log
    likelihood and the prior and posterior predictive groups).

    The pointwise groups keep every draw up to :data:`POINTWISE_VALUES` values and every
    k-th draw beyond (``pointwise_thinning``, recorded in the attributes).
    """
    observables = problem.spec.observables
    n = problem.counts  # without the padding
    chains, draws = next(iter(posterior.values())).shape[:2]
    thin = pointwise_thinning(chains, draws, padded_width(problem))
    groups = {"posterior": posterior}
    if pointwise:
        groups |= _pointwise(problem, compiled_model, posterior, k_ppc, k_prior, prior_draws, thin)
    data = problem.data
    constant = {}
    for b in ph.measured_columns():
        if b in observables:
            constant[f"{b}_impact"] = np.asarray(data.block(b).idx)[: n[b]]
    if "Estar" in observables:
        constant["Estar_transition"] = np.arange(n["Estar"])
        constant["Estar_liquid"] = problem.ds.transition_liquid.values.astype(str)[: n["Estar"]]
        constant["Estar_grain"] = problem.ds.transition_grain.values.astype(str)[: n["Estar"]]
        constant["Estar_D"] = np.asarray(problem.ds.transition_D.values)[: n["Estar"]]
    for k in ph.impact.FIELDS:  # what plotting needs, without reloading the campaign
        constant[k] = np.asarray(getattr(data.impacts, k))[: n["impact"]]
    constant["Pi"] = np.asarray(ph.pi_group(constant["E"], constant["D"], constant["rho"]))
    for k in ("U", "h", "file_row"):  # how each impact was given (h: nan where E or U was)
        if k in problem.ds:
            constant[k] = np.asarray(problem.ds[k].values)[: n["impact"]]
    constant["impact_liquid"] = problem.ds.liquid.values.astype(str)
    constant["impact_grain"] = problem.ds.grain.values.astype(str)
    if "campaign" in problem.ds.coords:  # several campaigns fitted together
        constant["impact_campaign"] = problem.ds.campaign.values.astype(str)
    dims = {
        **_obs_dims(problem),
        **{
            k: ["impact"]
            for k in (*ph.impact.FIELDS, "Pi", "impact_liquid", "impact_grain", "impact_campaign")
            + ("U", "h", "file_row")
            if k in constant
        },
        **{f"{b}_impact": [f"{b}_obs"] for b in observables if b != "Estar"},
        "Estar_transition": ["Estar_obs"],
        "Estar_liquid": ["Estar_obs"],
        "Estar_grain": ["Estar_obs"],
        "Estar_D": ["Estar_obs"],
        **{f"z_{g}": [g] for g in ("liquid", "grain", *problem.spec.pool)},
        **{f"z_scale_{key}": [label] for key, label, _ in problem.spec.scale_pools()},
        "h_z": ["eiv_row"],
        "D_z": ["eiv_size"],
        "D_true": ["eiv_size"],
        "E_true": ["eiv_impact"],
    }
    coords = {k: list(v) for k, v in problem.labels.items()}
    groups |= {
        "observed_data": {k: np.asarray(v) for k, v in problem.real_obs.items()},
        "constant_data": constant,
    }
    if sample_stats:
        groups["sample_stats"] = sample_stats
    import arviz_base  # imported while the fit's programs compile (fit.py)

    dt = arviz_base.from_dict(groups, dims=dims, coords=coords)
    dt.attrs["pointwise_thinning"] = thin
    if thin > 1 and pointwise:  # the pointwise groups' draws: the posterior's 0, k, 2k, ...
        for g in ("log_likelihood", "posterior_predictive"):
            dt[g] = dt[g].to_dataset().assign_coords(draw=np.arange(0, draws, thin))
    const = dt["constant_data"].to_dataset()
    for name in const.data_vars:
        kind = IMPACT_COLUMNS.get(str(name))
        if kind is not None:
            const[name].attrs["units"] = SI_UNITS[kind] or "1"
    const["E"].attrs["units"] = "J"
    const["Pi"].attrs.update(units="1", long_name="E / (rho g D^4)")
    for k, unit in (("U", "m/s"), ("h", "m")):
        if k in const:
            const[k].attrs["units"] = unit
    for b in problem.spec.observables:
        if b != "morphology":
            dt["observed_data"][b].attrs["units"] = "J" if b == "Estar" else "m"
    dt["constant_data"] = const
    return dt


def fit_attrs(problem, sampling_attrs: dict, mode):
    ds = problem.ds
    return {
        "campaign_title": ds.attrs.get("title", ""),
        "campaign_source": ds.attrs.get("source", ""),
        "campaign_campaigns": ds.attrs.get("campaigns", ""),
        "campaign_path": ds.attrs.get("path", ""),
        "campaign_laws_file": ds.attrs.get("laws_file", ""),
        "campaign_materials": ds.attrs.get("materials", ""),
        "campaign_synthetic": int(ds.attrs.get("synthetic", 0)),
        **{f"campaign_{k}": ds.attrs.get(k, "") for k in ("who", "when", "notes")},
        "campaign_n_impacts": int(ds.sizes["impact"]),
        "observations_fingerprint": observations_fingerprint(problem.real_obs),
        "model": problem.spec.law,
        "observables": ",".join(problem.spec.observables),
        "likelihood": problem.spec.likelihood,
        "pool": ",".join(problem.spec.pool),
        "pool_scales": json.dumps([[label, list(n)] for label, n in problem.spec.scales]),
        "eiv": int(problem.spec.eiv),
        "priors": json.dumps(problem.priors),
        **sampling_attrs,
        "mode_converged": int(mode.converged),
        "mode_outcome": str(getattr(mode, "outcome", "converged")),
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
