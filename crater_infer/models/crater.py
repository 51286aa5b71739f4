"""The NumPyro model of a campaign, assembled from what the campaign measured.

One observation block per observable the campaign holds (D_c; d_c; D_g below E*;
morphology labels; measured E*), all fed by one crater-diameter law. A block the campaign
does not measure is left out with its parameters and its computations: a D_c-only
campaign samples only the law and ``sigma_Dc``, and never solves for E*.
"""

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist
from jax.scipy.special import log_ndtr, ndtr

from .. import physics as ph
from ..base.options import LIKELIHOODS
from ..campaign import observables
from ..errors import InputError
from .data import ModelData
from .forward import forward
from .priors import distribution

POOLS = ("liquid", "grain")  # always there; any label of a campaign's pools as well


@dataclass(frozen=True)
class ModelSpec:
    """What a model is made of: law, observables (one observation block each) and
    likelihood options."""

    law: str
    observables: tuple[str, ...]
    likelihood: str = "lognormal"
    nu: float = 4.0  # degrees of freedom of the Student-t likelihood
    pool: tuple[str, ...] = ()  # partial pooling of the prefactor: "liquid", "grain"
    eiv: bool = False  # errors in variables: latent true release heights
    width: float = ph.MARBLE_WIDTH
    # partial pooling of a measurement scale: (label, observables), e.g. ("session", ("Dc",))
    scales: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def __post_init__(self):
        law = ph.get_law(self.law)
        if self.likelihood not in LIKELIHOODS:
            raise InputError(
                f"unknown likelihood {self.likelihood!r}; use one of {', '.join(LIKELIHOODS)}"
            )
        bad = [p for p in self.pool if not (isinstance(p, str) and p.strip() == p and p)]
        if bad:
            raise InputError(
                f"cannot pool over {bad[0]!r}; name a column of the campaign: liquid, grain, "
                "session, or a label of its own"
            )
        if self.pool and law.prefactor is None:
            pooled = [n for n, other in ph.LAWS.items() if other.prefactor]
            raise InputError(
                f"law {self.law!r} has no free prefactor to pool; partial pooling "
                f"needs a law with one: {', '.join(pooled)}"
            )
        for label, names in self.scales:
            if not (isinstance(label, str) and label.strip() == label and label):
                raise InputError(f"cannot pool a measurement scale over {label!r}; name a label")
            bad = [n for n in names if n not in ph.sizes() or n not in self.observables]
            if bad or not names:
                what = f"{bad[0]!r}" if bad else "nothing"
                measured = ", ".join(b for b in self.observables if b in ph.sizes())
                raise InputError(
                    f"pool={label}:{','.join(names)}: the scale of {what} cannot be pooled: "
                    f"name sizes the fit measures ({measured})"
                )
        if not self.observables:
            raise InputError(
                f"the campaign measures none of {', '.join(ph.OBSERVABLES)}; there is nothing "
                "to fit"
            )

    @classmethod
    def unchecked(
        cls, law, observables, likelihood="lognormal", pool=(), eiv=False, scales=()
    ) -> "ModelSpec":
        """A spec read back from a saved fit, whose law need not be registered now."""
        given = dict(
            law=law,
            observables=tuple(observables),
            likelihood=likelihood,
            pool=tuple(pool),
            eiv=bool(eiv),
            scales=tuple((label, tuple(names)) for label, names in scales),
        )
        spec = object.__new__(cls)  # without __post_init__, which asks for the law
        for f in dataclasses.fields(cls):
            object.__setattr__(spec, f.name, given.get(f.name, f.default))
        return spec

    def parameter_names(self) -> list[str]:
        """Every global parameter of the model, in a fixed order."""
        names = list(ph.get_law(self.law).params)
        for block in self.observables:
            names += [n for n in ph.OBSERVABLES[block].params if n not in names]
        names += [f"tau_{p}" for p in self.pool]
        names += [f"tau_scale_{key}" for key, _, _ in self.scale_pools()]
        return names

    def scale_pools(self) -> list[tuple[str, str, tuple[str, ...]]]:
        """(key, label, observables) of each pooled measurement scale: the key names its
        parameters (``tau_scale_Dc_session``, ``z_scale_Dc_session``, ``scale_Dc_session``)."""
        return scale_keys(self.scales)

    def pool_entries(self) -> tuple[str, ...]:
        """The pooling as ``pool=`` takes it: labels, and ``label:Obs,Obs`` for scales."""
        return (*self.pool, *(f"{label}:{','.join(names)}" for label, names in self.scales))

    def labels(self) -> tuple[str, ...]:
        """Every label the model pools over (its prefactor's and its scales')."""
        return tuple(dict.fromkeys((*self.pool, *(label for label, _ in self.scales))))


def scale_keys(scales) -> list[tuple[str, str, tuple[str, ...]]]:
    """(key, label, observables) of each (label, observables) scale of :func:`split_pool`."""
    return [(f"{'_'.join(names)}_{label}", label, tuple(names)) for label, names in scales]


def split_pool(entries) -> tuple[tuple[str, ...], tuple[tuple[str, tuple[str, ...]], ...]]:
    """``pool=`` entries as (the prefactor's labels, the scales): ``"session"`` pools the
    law's prefactor by session, ``"session:Dc"`` (or ``"session:Dc,Dg"``) a measurement
    scale of those observables by session."""
    labels, scales = [], []
    for entry in entries:
        label, colon, names = str(entry).partition(":")
        if colon:
            scales.append((label.strip(), tuple(n.strip() for n in names.split(",") if n.strip())))
        else:
            labels.append(label.strip())
    return tuple(labels), tuple(scales)


def observables_of(ds) -> tuple[str, ...]:
    """The observation blocks a campaign supports, in the package's order."""
    found = observables(ds)
    return tuple(b for b in ph.OBSERVABLES if b in found)


def _observe(name, d, mask, value):
    """Observation ``name`` of distribution ``d``, one value per measurement (in a plate)."""
    with numpyro.plate(f"{name}_obs", mask.shape[0]), numpyro.handlers.mask(mask=mask):
        return numpyro.sample(name, d, obs=value)


class Probit(dist.Distribution):
    """A label that is 1 with probability Phi(z): ``Bernoulli(logits=log Phi(z) -
    log Phi(-z))``, the same law, its log probability one ``log_ndtr`` a label
    (``log Phi(z)`` or ``log Phi(-z)``) where the logits' form takes two and a softplus."""

    arg_constraints = {"z": dist.constraints.real}
    support = dist.constraints.boolean

    def __init__(self, z, *, validate_args=None):
        self.z = z
        super().__init__(batch_shape=jnp.shape(z), validate_args=validate_args)

    def sample(self, key, sample_shape=()):
        u = jax.random.uniform(key, sample_shape + self.batch_shape)
        return (u < ndtr(self.z)).astype(jnp.int32)

    def log_prob(self, value):
        return log_ndtr(jnp.where(value > 0.5, self.z, -self.z))


def _positive(log_mu, scale, spec):
    """Log-normal (or log-Student-t) law of a positive quantity, on its own scale."""
    if spec.likelihood == "student":
        base = dist.StudentT(spec.nu, log_mu, scale)
        return dist.TransformedDistribution(base, dist.transforms.ExpTransform())
    return dist.LogNormal(log_mu, scale)


def crater_model(data: ModelData, obs=None, *, spec: ModelSpec, priors: dict):
    """NumPyro model of a campaign; ``obs=None`` draws predictive observations."""
    obs = obs or {}
    p = {}
    for name in spec.parameter_names():
        d = distribution(priors[name])
        p[name] = numpyro.sample(name, d) if d is not None else jnp.asarray(priors[name]["value"])

    latent = {}  # errors in variables' true sizes and heights, the pooled offsets
    lat = data.eiv
    if spec.eiv and lat is not None and lat.rows.shape[0]:
        if lat.D_idx.shape[0]:
            with numpyro.plate("eiv_sizes", lat.D_idx.shape[0]):
                latent["D_z"] = numpyro.sample("D_z", dist.Normal(0.0, 1.0))
        if lat.idx.shape[0]:
            with numpyro.plate("eiv_rows", lat.idx.shape[0]):
                latent["h_z"] = numpyro.sample("h_z", dist.Normal(0.0, 1.0))
    for name in spec.pool:
        with numpyro.plate(f"{name}s", data.groups[name].ids.shape[0]):
            latent[f"z_{name}"] = numpyro.sample(f"z_{name}", dist.Normal(0.0, 1.0))
    for key, label, _ in spec.scale_pools():
        with numpyro.plate(f"scale_{key}s", data.groups[label].ids.shape[0]):
            latent[f"z_scale_{key}"] = numpyro.sample(f"z_scale_{key}", dist.Normal(0.0, 1.0))

    f = forward(p, latent, data, spec)
    for name, value in f.deterministic.items():
        numpyro.deterministic(name, value)
    for b in (b for b in ph.sizes() if b in spec.observables):
        part = data.block(b)
        _observe(b, _positive(f.loc[b], f.scale[b], spec), part.mask, obs.get(b))
    if data.configs is not None:
        numpyro.factor("jamming_root", jnp.where(f.jam_ok, 0.0, -jnp.inf))
        if "morphology" in spec.observables and (m := data.morphology) is not None:
            _observe("morphology", Probit(f.probit), m.mask, obs.get("morphology"))
        if "Estar" in spec.observables and (t := data.Estar) is not None:
            d = _positive(f.loc["Estar"], f.scale["Estar"], spec)
            _observe("Estar", d, t.mask, obs.get("Estar"))
