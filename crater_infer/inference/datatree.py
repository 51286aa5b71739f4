"""The fit as an ArviZ DataTree: draws, log likelihood, predictive checks, provenance."""

import json

import arviz as az
import jax
import numpy as np
from numpyro.infer import Predictive
from numpyro.infer.util import log_likelihood

from .. import physics as ph
from .._version import __version__
from ..campaign.schema import IMPACT_COLUMNS
from ..campaign.units import SI_UNITS


def _obs_dims(problem):
    return {b: [f"{b}_obs"] for b in problem.spec.blocks}


def predictive_draws(info, blocks, prior_draws):
    """The compiled pass that draws the log likelihood, posterior and prior predictive."""
    key = ("predictive", tuple(blocks), prior_draws)
    if key not in info.compiled:
        model = info.model

        @jax.jit
        def predictive(key, key_prior, s, data, obs):
            ll = log_likelihood(model, s, data, obs=obs)
            ppc = Predictive(model, posterior_samples=s, return_sites=list(blocks))(key, data)
            prior = Predictive(model, num_samples=prior_draws)(key_prior, data)
            return ll, ppc, prior

        info.compiled[key] = predictive
    return info.compiled[key]


def build_datatree(
    problem, info, posterior, sample_stats, k_ppc, k_prior, prior_draws, chains, draws
):
    """ArviZ DataTree with every group a model comparison or a check needs."""
    blocks = problem.spec.blocks
    flat = {k: v.reshape((chains * draws,) + v.shape[2:]) for k, v in posterior.items()}
    predictive = predictive_draws(info, blocks, prior_draws)
    ll, ppc, prior = predictive(k_ppc, k_prior, flat, problem.data, problem.obs)
    n = problem.counts  # without the padding
    ll = {k: np.asarray(v)[..., : n[k]] for k, v in ll.items() if k in blocks}
    ppc = {k: np.asarray(v)[..., : n[k]] for k, v in ppc.items()}
    prior = {k: np.asarray(v)[..., : n[k]] if k in blocks else v for k, v in prior.items()}
    ll = {k: np.asarray(v).reshape(chains, draws, -1) for k, v in ll.items() if k in blocks}
    ppc = {k: np.asarray(v).reshape(chains, draws, -1) for k, v in ppc.items()}
    prior_params = {
        k: np.asarray(v)[None] for k, v in prior.items() if k not in blocks and k in posterior
    }
    prior_pred = {k: np.asarray(v)[None] for k, v in prior.items() if k in blocks}
    data = problem.data
    constant = {}
    for b in ("Dc", "dc", "Dg", "morphology"):
        if b in blocks:
            constant[f"{b}_impact"] = np.asarray(getattr(data, b).idx)[: n[b]]
    if "Estar" in blocks:
        constant["Estar_transition"] = np.arange(n["Estar"])
    for k in ph.impact.FIELDS:  # what plotting needs, without reloading the campaign
        constant[k] = np.asarray(getattr(data.impacts, k))[: n["impact"]]
    constant["Pi"] = ph.pi_group(constant["E"], constant["D"], constant["rho"])
    constant["Pi"] = np.asarray(constant["Pi"])
    constant["impact_liquid"] = problem.ds.liquid.values.astype(str)
    constant["impact_grain"] = problem.ds.grain.values.astype(str)
    dims = {
        **_obs_dims(problem),
        **{k: ["impact"] for k in (*ph.impact.FIELDS, "Pi", "impact_liquid", "impact_grain")},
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
        "observed_data": {k: np.asarray(v) for k, v in problem.real_obs.items()},
        "constant_data": constant,
    }
    if sample_stats:
        groups["sample_stats"] = sample_stats
    dt = az.from_dict(groups, dims=dims, coords=coords)
    const = dt["constant_data"].to_dataset()
    for name in const.data_vars:
        kind = IMPACT_COLUMNS.get(name)
        if kind is not None:
            const[name].attrs["units"] = SI_UNITS[kind] or "1"
    const["E"].attrs["units"] = "J"
    const["Pi"].attrs.update(units="1", long_name="E / (rho g D^4)")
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
