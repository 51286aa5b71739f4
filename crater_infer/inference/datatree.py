"""The fit as an ArviZ DataTree: draws, log likelihood, predictive checks, provenance."""

import json

import arviz as az
import jax
import numpy as np
from numpyro.infer import Predictive
from numpyro.infer.util import log_likelihood

from .._version import __version__


def _obs_dims(problem):
    return {b: [f"{b}_obs"] for b in problem.spec.blocks}


def build_datatree(problem, posterior, sample_stats, k_ppc, k_prior, prior_draws, chains, draws):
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
    for b in ("Dc", "dc", "Dg", "morphology"):
        if b in blocks:
            constant[f"{b}_impact"] = np.asarray(getattr(data, b).idx)
    if "Estar" in blocks:
        constant["Estar_transition"] = np.arange(len(problem.obs["Estar"]))
    for k in ("D", "E"):
        constant[k] = np.asarray(getattr(data.impacts, k))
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


def fit_attrs(problem, method, seed, chains, draws, warmup, mode, target_accept):
    ds = problem.ds
    return {
        "campaign_title": ds.attrs.get("title", ""),
        "campaign_source": ds.attrs.get("source", ""),
        "campaign_path": ds.attrs.get("path", ""),
        "campaign_laws_file": ds.attrs.get("laws_file", ""),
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
