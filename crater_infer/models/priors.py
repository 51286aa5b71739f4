"""Priors from physics, each with its reason; any of them can be overridden.

A law's own parameters take their priors from the law's record (``crater_infer.LAWS``);
the parameters every law shares (depth, residue, jamming, noise, pooling) from
:data:`DEFAULT_PRIORS`.

A prior is written as a mapping, in Python or in a campaign's ``campaign.toml``::

    [priors]
    beta = {dist = "normal", loc = 0.17, scale = 0.02}
    gamma = {dist = "fixed", value = 0.32}

Distributions: ``lognormal`` (``loc``, ``scale`` of the logarithm), ``normal`` (``loc``,
``scale``), ``uniform`` (``low``, ``high``), ``halfnormal`` (``scale``), ``truncnormal``
(``loc``, ``scale``, ``low``, ``high``), ``fixed`` (``value``: not sampled).
"""

from .. import physics as ph
from ..base.prior_spec import check_prior
from ..errors import InputError
from ..physics.laws import ALPHA_PRIOR, Law

DEFAULT_PRIORS = {
    "alpha": ALPHA_PRIOR,
    "C1": {
        "dist": "lognormal",
        "loc": 0.0,
        "scale": 0.5,
        "reason": "order-one constant of the small-marble limit",
    },
    "C2": {
        "dist": "lognormal",
        "loc": 0.0,
        "scale": 0.5,
        "reason": "order-one constant of the puddle limit",
    },
    "A": {
        "dist": "lognormal",
        "loc": 0.0,
        "scale": 0.5,
        "reason": "order-one constant of the Washburn-Lucas imbibition estimate",
    },
    "phi_c": {
        "dist": "uniform",
        "low": 0.50,
        "high": 0.64,
        "reason": "between random loose packing (0.50 to 0.55 for frictional grains) "
        "and random close packing (0.64)",
    },
    "sigma_Dc": {
        "dist": "halfnormal",
        "scale": 0.3,
        "reason": "relative scatter, tens of % at most",
    },
    "sigma_dc": {
        "dist": "halfnormal",
        "scale": 0.3,
        "reason": "relative scatter, tens of % at most",
    },
    "sigma_Dg": {
        "dist": "halfnormal",
        "scale": 0.3,
        "reason": "relative scatter, tens of % at most",
    },
    "sigma_Estar": {
        "dist": "lognormal",
        "loc": -2.3,
        "scale": 0.7,
        "reason": "relative scatter of the transition energy, a few to tens of % (median "
        "10%, 94% within 2.7% to 37%); never zero: no bed jams at one exact energy, and "
        "labels alone (no measured E*) that a step separates perfectly would otherwise "
        "drive it to zero, a funnel NUTS cannot sample",
    },
    "tau_liquid": {
        "dist": "halfnormal",
        "scale": 0.1,
        "reason": "prefactors of different liquids differ by about 10%",
    },
    "tau_grain": {
        "dist": "halfnormal",
        "scale": 0.1,
        "reason": "prefactors of different beds differ by about 10%",
    },
}


def default_prior(law: Law, name: str) -> dict:
    """The default prior of parameter ``name`` in a model of ``law``."""
    if name in law.params:
        return dict(law.params[name].prior)
    if name in DEFAULT_PRIORS:
        return dict(DEFAULT_PRIORS[name])
    if name.startswith("tau_scale_"):  # a measurement scale pooled by a label
        *names, label = name[len("tau_scale_") :].split("_", len(name))
        return {
            "dist": "halfnormal",
            "scale": 0.1,
            "reason": f"the scales of {label} groups' measurements of {', '.join(names)} differ "
            "by a few %",
        }
    if name.startswith("tau_"):  # the pooling of a label of the campaign's own
        return {
            "dist": "halfnormal",
            "scale": 0.1,
            "reason": f"prefactors of different {name[4:]} groups differ by about 10%",
        }
    for o in ph.OBSERVABLES.values():  # a user's observable's own parameters
        if name in o.priors:
            return dict(o.priors[name])
    raise InputError(f"no default prior for {name!r}")


def resolve_priors(law: Law, names, *overrides) -> dict:
    """The prior of every parameter in ``names``: defaults, then each override in turn."""
    out = {name: default_prior(law, name) for name in names}
    for table in overrides:
        for name, spec in (table or {}).items():
            if name not in out:
                raise InputError(
                    f"prior for {name!r}: the model has no such parameter "
                    f"(its parameters: {', '.join(out)})"
                )
            out[name] = check_prior(name, spec)
    return out


def distribution(spec: dict):
    """The NumPyro distribution of a prior specification (None for a fixed value)."""
    import numpyro.distributions as dist

    kind = spec["dist"]
    if kind == "lognormal":
        return dist.LogNormal(spec["loc"], spec["scale"])
    if kind == "normal":
        return dist.Normal(spec["loc"], spec["scale"])
    if kind == "uniform":
        return dist.Uniform(spec["low"], spec["high"])
    if kind == "halfnormal":
        return dist.HalfNormal(spec["scale"])
    if kind == "truncnormal":
        return dist.TruncatedNormal(spec["loc"], spec["scale"], low=spec["low"], high=spec["high"])
    return None
