"""The NumPyro model of a campaign, assembled from what the campaign measured.

One observation block per observable the campaign holds (D_c; d_c; D_g below E*;
morphology labels; measured E*), all fed by one crater-diameter law. A block the campaign
does not measure is left out with its parameters and its computations: a D_c-only
campaign samples only the law and ``sigma_Dc``, and never solves for E*.
"""

import dataclasses
from dataclasses import dataclass

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist
from jax.scipy.special import log_ndtr

from .. import physics as ph
from ..campaign import observables
from ..errors import InputError
from .data import ModelData
from .priors import distribution

BLOCKS = ph.observables.SHIPPED  # one observation block per observable, in this order
LIKELIHOODS = ("lognormal", "student")
POOLS = ("liquid", "grain")
BLOCK_PARAMS = {name: ph.OBSERVABLES[name].params for name in BLOCKS}  # the shipped blocks'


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
        law = ph.get_law(self.law)
        if self.likelihood not in LIKELIHOODS:
            raise InputError(
                f"unknown likelihood {self.likelihood!r}; use one of {', '.join(LIKELIHOODS)}"
            )
        bad = [p for p in self.pool if p not in POOLS]
        if bad:
            raise InputError(f"cannot pool over {bad[0]!r}; use liquid and/or grain")
        if self.pool and law.prefactor is None:
            pooled = [n for n, other in ph.LAWS.items() if other.prefactor]
            raise InputError(
                f"law {self.law!r} has no free prefactor to pool; partial pooling "
                f"needs a law with one: {', '.join(pooled)}"
            )
        if not self.blocks:
            raise InputError(
                f"the campaign measures none of {', '.join(ph.OBSERVABLES)}; there is nothing "
                "to fit"
            )

    @classmethod
    def unchecked(cls, law, blocks, likelihood="lognormal", pool=(), eiv=False) -> "ModelSpec":
        """A spec read back from a saved fit, whose law need not be registered now."""
        given = dict(
            law=law, blocks=tuple(blocks), likelihood=likelihood, pool=tuple(pool), eiv=bool(eiv)
        )
        spec = object.__new__(cls)  # without __post_init__, which asks for the law
        for f in dataclasses.fields(cls):
            object.__setattr__(spec, f.name, given.get(f.name, f.default))
        return spec

    def parameter_names(self) -> list[str]:
        """Every global parameter of the model, in a fixed order."""
        names = list(ph.get_law(self.law).params)
        for block in self.blocks:
            names += [n for n in ph.OBSERVABLES[block].params if n not in names]
        names += [f"tau_{p}" for p in self.pool]
        return names


def blocks_of(ds) -> tuple[str, ...]:
    """The observation blocks a campaign supports, in the package's order."""
    found = observables(ds)
    return tuple(b for b in ph.OBSERVABLES if b in found)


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


def _true_inputs(lat, x):
    """Errors in variables: the impacts ``x`` at their latent true release heights and drop
    sizes (each a log-normal about the measured value with its error), the energy following
    them (``E_true``; ``D_true``)."""
    D, h_at = x.D, lat.h_at
    if lat.D_idx.shape[0]:
        with numpyro.plate("eiv_sizes", lat.D_idx.shape[0]):
            z = numpyro.sample("D_z", dist.Normal(0.0, 1.0))
        D_true = x.D[lat.D_idx] * jnp.exp(lat.D_rel * z)
        D = D.at[lat.D_idx].set(D_true)
        numpyro.deterministic("D_true", D_true)
    if lat.idx.shape[0]:
        with numpyro.plate("eiv_rows", lat.idx.shape[0]):
            z = numpyro.sample("h_z", dist.Normal(0.0, 1.0))
        h_at = h_at.at[lat.h_pos].set(lat.h * jnp.exp(lat.rel * z))
    rows = lat.rows
    D_r, rho_r, E_r = D[rows], x.rho[rows], x.E[rows]
    E_true = jnp.where(
        lat.from_h,
        ph.energy_from_height(h_at, D_r, rho_r),
        jnp.where(lat.from_U, E_r * (D_r / x.D[rows]) ** 3, E_r),  # U kept, the mass true
    )
    numpyro.deterministic("E_true", E_true)
    return x._replace(D=D, E=x.E.at[rows].set(E_true))


def crater_model(data: ModelData, obs=None, *, spec: ModelSpec, priors: dict):
    """NumPyro model of a campaign; ``obs=None`` draws predictive observations."""
    obs = obs or {}
    law = ph.get_law(spec.law)
    p = {}
    for name in spec.parameter_names():
        d = distribution(priors[name])
        p[name] = numpyro.sample(name, d) if d is not None else jnp.asarray(priors[name]["value"])

    x = data.impacts
    if spec.eiv and data.eiv.rows.shape[0]:
        x = _true_inputs(data.eiv, x)

    p_imp, p_cfg = dict(p), dict(p)
    if spec.pool:
        pre = law.prefactor
        log_imp = jnp.zeros(data.groups.liquid.idx.shape[0])
        log_cfg = jnp.zeros(data.configs.D.shape[0]) if data.configs is not None else None
        for name in spec.pool:
            group = getattr(data.groups, name)
            with numpyro.plate(f"{name}s", group.ids.shape[0]):
                z = numpyro.sample(f"z_{name}", dist.Normal(0.0, 1.0))
            offset = p[f"tau_{name}"] * z
            log_imp = log_imp + offset[group.idx]
            if log_cfg is not None:
                log_cfg = log_cfg + offset[group.cfg_idx]
        p_imp[pre] = p[pre] * jnp.exp(log_imp)
        if log_cfg is not None:
            p_cfg[pre] = p[pre] * jnp.exp(log_cfg)

    shape_blocks = [b for b in ph.sizes() if b in spec.blocks]
    if shape_blocks:
        index = {b: data.block(b).idx for b in shape_blocks}
        log_mu = ph.log_observables(law, p_imp, x, need=shape_blocks, width=spec.width, index=index)
        for b in shape_blocks:
            part = data.block(b)
            scale = jnp.sqrt(p[f"sigma_{b}"] ** 2 + part.err_rel**2)
            _observe(b, _positive(log_mu[b], scale, spec), part.mask, obs.get(b))

    if data.configs is not None:
        log_estar, ok = ph.log_transition_energy(law, p_cfg, data.configs)
        numpyro.factor("jamming_root", jnp.where(jnp.all(ok), 0.0, -jnp.inf))
        log_estar = jnp.where(ok, log_estar, 0.0)
        if "morphology" in spec.blocks:
            m = data.morphology
            z = (jnp.log(x.E[m.idx]) - log_estar[m.cfg]) / p["sigma_Estar"]
            _observe(
                "morphology",
                dist.Bernoulli(logits=log_ndtr(z) - log_ndtr(-z)),
                m.mask,
                obs.get("morphology"),
            )
        if "Estar" in spec.blocks:
            t = data.Estar
            scale = jnp.sqrt(p["sigma_Estar"] ** 2 + t.err_rel**2)
            _observe("Estar", _positive(log_estar[t.cfg], scale, spec), t.mask, obs.get("Estar"))
