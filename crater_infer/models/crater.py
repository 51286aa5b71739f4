"""The NumPyro model of a campaign, assembled from what the campaign measured.

One observation block per observable the campaign holds (D_c; d_c; D_g below E*;
morphology labels; measured E*), all fed by one crater-diameter law. A block the campaign
does not measure is left out with its parameters and its computations: a D_c-only
campaign samples only the law and ``sigma_Dc``, and never solves for E*.
"""

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
from jax.scipy.special import log_ndtr

from .. import physics as ph
from ..campaign import BELOW_ESTAR, observables
from ..errors import InputError
from .priors import distribution

BLOCKS = ("Dc", "dc", "Dg", "morphology", "Estar")
PREFACTOR = {
    "sh": "C",
    "sh-free": "C",
    "quarter": "K",
    "spreading": "k",
    "spreading-clanet": "k",
    "power-e": "K",
}
LIKELIHOODS = ("lognormal", "student")
POOLS = ("liquid", "grain")
_X = ("D", "E", "rho", "sigma", "eta", "d_grain", "rho_grain", "phi")
_CFG = ("D", "rho", "sigma", "eta", "d_grain", "rho_grain", "phi")


@dataclass(frozen=True)
class ModelSpec:
    """What a model is made of: law, observation blocks and likelihood options."""

    law: str
    blocks: tuple[str, ...]
    likelihood: str = "lognormal"
    nu: float = 4.0  # degrees of freedom of the Student-t likelihood
    pool: tuple[str, ...] = ()  # partial pooling of the prefactor: "liquid", "grain"
    eiv: bool = False  # errors in variables: latent true release heights
    width: float = ph.MARBLE_WIDTH

    def __post_init__(self):
        ph.get_law(self.law)
        if self.likelihood not in LIKELIHOODS:
            raise InputError(
                f"unknown likelihood {self.likelihood!r}; use one of {', '.join(LIKELIHOODS)}"
            )
        bad = [p for p in self.pool if p not in POOLS]
        if bad:
            raise InputError(f"cannot pool over {bad[0]!r}; use liquid and/or grain")
        if self.pool and self.law not in PREFACTOR:
            raise InputError(
                f"law {self.law!r} has a derived prefactor; partial pooling "
                f"needs one of {', '.join(PREFACTOR)}"
            )
        if not self.blocks:
            raise InputError(
                "the campaign measures none of Dc, dc, Dg, morphology, Estar; "
                "there is nothing to fit"
            )

    def parameter_names(self) -> list[str]:
        """Every global parameter of the model, in a fixed order."""
        names = list(ph.get_law(self.law).params)
        extra = {
            "Dc": ["sigma_Dc"],
            "dc": ["alpha", "sigma_dc"],
            "Dg": ["C1", "C2", "sigma_Dg"],
            "morphology": ["A", "phi_c", "sigma_Estar"],
            "Estar": ["A", "phi_c", "sigma_Estar"],
        }
        for block in self.blocks:
            names += [n for n in extra[block] if n not in names]
        names += [f"tau_{p}" for p in self.pool]
        return names


def blocks_of(ds) -> tuple[str, ...]:
    """The observation blocks a campaign supports, in the package's order."""
    found = observables(ds)
    return tuple(b for b in BLOCKS if b in found)


def _rel(err, value):
    """Relative measurement error, 0 where the row states none."""
    out = np.where(np.isfinite(err), err / value, 0.0)
    return np.where(np.isfinite(out), out, 0.0)


def build_data(ds, spec: ModelSpec):
    """(data, obs, labels): the model's arrays, observations and material names.

    ``data`` holds arrays only, so one compiled model serves every campaign (or held-out
    subset, through the ``*_mask`` arrays) of the same shapes.
    """
    n = ds.sizes["impact"]
    x = {k: jnp.asarray(ds[k].values, dtype=jnp.float64) for k in _X}
    data = {"x": x}
    obs = {}
    for name in ("Dc", "dc", "Dg"):
        if name not in spec.blocks:
            continue
        value = ds[name].values
        use = np.isfinite(value)
        if name == "Dg" and "morphology" in ds:
            # the liquid-marble model describes residues below E* only
            use &= np.isin(ds.morphology.values, ("",) + BELOW_ESTAR)
        idx = np.flatnonzero(use)
        err = ds[f"{name}_err"].values[idx] if f"{name}_err" in ds else np.full(idx.size, np.nan)
        data[f"{name}_idx"] = jnp.asarray(idx)
        data[f"{name}_err_rel"] = jnp.asarray(_rel(err, value[idx]))
        data[f"{name}_mask"] = jnp.ones(idx.size, dtype=bool)
        obs[name] = jnp.asarray(value[idx])

    liquids, liquid_idx = np.unique(ds.liquid.values.astype(str), return_inverse=True)
    grains, grain_idx = np.unique(ds.grain.values.astype(str), return_inverse=True)
    data["liquid_idx"], data["grain_idx"] = jnp.asarray(liquid_idx), jnp.asarray(grain_idx)
    data["liquid_ids"], data["grain_ids"] = jnp.arange(len(liquids)), jnp.arange(len(grains))
    labels = {"liquid": tuple(liquids), "grain": tuple(grains)}

    if "morphology" in spec.blocks or "Estar" in spec.blocks:
        # E* is solved once per configuration (liquid, grain, D), not per impact
        keys, cfg_rows = {}, []

        def cfg_of(liquid, grain, D):
            key = (liquid, grain, round(float(D) * 1e9))
            if key not in keys:
                keys[key] = len(keys)
                cfg_rows.append(key)
            return keys[key]

        if "morphology" in spec.blocks:
            label = ds.morphology.values.astype(str)
            m_idx = np.flatnonzero(label != "")
            data["m_idx"] = jnp.asarray(m_idx)
            data["m_cfg"] = jnp.asarray(
                [cfg_of(ds.liquid.values[i], ds.grain.values[i], ds.D.values[i]) for i in m_idx]
            )
            obs["morphology"] = jnp.asarray(~np.isin(label[m_idx], BELOW_ESTAR), dtype=jnp.int32)
            data["morphology_mask"] = jnp.ones(m_idx.size, dtype=bool)
        if "Estar" in spec.blocks:
            t_cfg = []
            for tl, tg, tD in zip(
                ds.transition_liquid.values, ds.transition_grain.values, ds.transition_D.values
            ):
                same = np.flatnonzero((ds.liquid.values == tl) & (ds.grain.values == tg))
                nearest = same[np.argmin(np.abs(ds.D.values[same] - tD))]
                t_cfg.append(cfg_of(tl, tg, ds.D.values[nearest]))
            data["t_cfg"] = jnp.asarray(t_cfg)
            err = ds.Estar_err.values if "Estar_err" in ds else np.full(len(t_cfg), np.nan)
            data["Estar_err_rel"] = jnp.asarray(_rel(err, ds.Estar.values))
            data["Estar_mask"] = jnp.ones(len(t_cfg), dtype=bool)
            obs["Estar"] = jnp.asarray(ds.Estar.values)
        first = {}
        for i in range(n):
            key = (ds.liquid.values[i], ds.grain.values[i], round(float(ds.D.values[i]) * 1e9))
            first.setdefault(key, i)
        rows = np.asarray([first[k] for k in cfg_rows])
        data["cfg"] = {k: jnp.asarray(ds[k].values[rows], dtype=jnp.float64) for k in _CFG}
        data["cfg_liquid_idx"] = jnp.asarray(liquid_idx[rows])
        data["cfg_grain_idx"] = jnp.asarray(grain_idx[rows])

    if spec.eiv:
        if "h_err" not in ds:
            raise InputError(
                "errors in variables needs release-height errors: add an h_err "
                "column (with h) to the campaign"
            )
        eiv_idx = np.flatnonzero(np.isfinite(ds.h_err.values) & (ds.energy_from.values == "h"))
        data["eiv_idx"] = jnp.asarray(eiv_idx)
        data["eiv_h"] = jnp.asarray(ds.h.values[eiv_idx])
        data["eiv_rel"] = jnp.asarray(ds.h_err.values[eiv_idx] / ds.h.values[eiv_idx])
    return data, obs, labels


def _observe(name, d, mask, value):
    """Observation ``name`` of distribution ``d``, one value per measurement (in a plate)."""
    with numpyro.plate(f"{name}_obs", mask.shape[0]), numpyro.handlers.mask(mask=mask):
        return numpyro.sample(name, d, obs=value)


def _positive(log_mu, scale, spec):
    """Log-normal (or log-Student-t) law of a positive quantity, on its own scale."""
    if spec.likelihood == "student":
        base = dist.StudentT(spec.nu, log_mu, scale)
        return dist.TransformedDistribution(base, dist.transforms.ExpTransform())
    return dist.LogNormal(log_mu, scale)


def crater_model(data, obs=None, *, spec: ModelSpec, priors: dict):
    """NumPyro model of a campaign; ``obs=None`` draws predictive observations."""
    obs = obs or {}
    law = ph.get_law(spec.law)
    p = {}
    for name in spec.parameter_names():
        d = distribution(priors[name])
        p[name] = numpyro.sample(name, d) if d is not None else jnp.asarray(priors[name]["value"])

    x = dict(data["x"])
    if spec.eiv and data["eiv_idx"].shape[0]:
        with numpyro.plate("eiv_rows", data["eiv_idx"].shape[0]):
            z = numpyro.sample("h_z", dist.Normal(0.0, 1.0))
        idx = data["eiv_idx"]
        h_true = data["eiv_h"] * jnp.exp(data["eiv_rel"] * z)
        D, rho = x["D"][idx], x["rho"][idx]
        E_true = ph.impact_energy(ph.velocity_from_height(h_true, D, rho), D, rho)
        x["E"] = x["E"].at[idx].set(E_true)
        numpyro.deterministic("E_true", E_true)

    p_imp, p_cfg = dict(p), dict(p)
    if spec.pool:
        pre = PREFACTOR[spec.law]
        log_imp = jnp.zeros(data["liquid_idx"].shape[0])
        log_cfg = jnp.zeros(data["cfg_liquid_idx"].shape[0]) if "cfg" in data else None
        for group in spec.pool:
            with numpyro.plate(f"{group}s", data[f"{group}_ids"].shape[0]):
                z = numpyro.sample(f"z_{group}", dist.Normal(0.0, 1.0))
            offset = p[f"tau_{group}"] * z
            log_imp = log_imp + offset[data[f"{group}_idx"]]
            if log_cfg is not None:
                log_cfg = log_cfg + offset[data[f"cfg_{group}_idx"]]
        p_imp[pre] = p[pre] * jnp.exp(log_imp)
        if log_cfg is not None:
            p_cfg[pre] = p[pre] * jnp.exp(log_cfg)

    shape_blocks = [b for b in ("Dc", "dc", "Dg") if b in spec.blocks]
    if shape_blocks:
        index = {b: data[f"{b}_idx"] for b in shape_blocks}
        log_mu = ph.log_observables(law, p_imp, x, need=shape_blocks, width=spec.width, index=index)
        for b in shape_blocks:
            scale = jnp.sqrt(p[f"sigma_{b}"] ** 2 + data[f"{b}_err_rel"] ** 2)
            _observe(b, _positive(log_mu[b], scale, spec), data[f"{b}_mask"], obs.get(b))

    if "cfg" in data:
        log_estar, ok = ph.log_transition_energy(law, p_cfg, data["cfg"])
        numpyro.factor("jamming_root", jnp.where(jnp.all(ok), 0.0, -jnp.inf))
        log_estar = jnp.where(ok, log_estar, 0.0)
        if "morphology" in spec.blocks:
            idx = data["m_idx"]
            z = (jnp.log(x["E"][idx]) - log_estar[data["m_cfg"]]) / p["sigma_Estar"]
            _observe(
                "morphology",
                dist.Bernoulli(logits=log_ndtr(z) - log_ndtr(-z)),
                data["morphology_mask"],
                obs.get("morphology"),
            )
        if "Estar" in spec.blocks:
            scale = jnp.sqrt(p["sigma_Estar"] ** 2 + data["Estar_err_rel"] ** 2)
            _observe(
                "Estar",
                _positive(log_estar[data["t_cfg"]], scale, spec),
                data["Estar_mask"],
                obs.get("Estar"),
            )
