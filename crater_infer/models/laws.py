"""Users' own crater laws: :func:`register_law` checks a law, then adds it to ``LAWS``."""

import keyword
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .. import physics as ph
from ..errors import InputError
from .priors import DEFAULT_PRIORS, check_prior

# names a law's parameter cannot take: the impact's fields, the shared model's own
# parameters and observables, and the command line's options of ``predict``
RESERVED = set(ph.impact.FIELDS) | {"U", "h", "marble_width", *ph.OBSERVABLES}
RESERVED |= {n for n in DEFAULT_PRIORS if n not in ph.SHARED_CONSTANTS}
RESERVED |= {"liquid", "grain", "model", "json", "width", "help", "h_z", "E_true", "D_z", "D_true"}

# three impacts spanning a campaign: a 1.4 mm water drop at 1 uJ on 45 um beads, a 3.1 mm
# one at 60 uJ on 90 um beads, a 4.6 mm glycerol drop at 2 mJ on 725 um beads
CHECK_IMPACTS = ph.Impact(
    E=(1e-6, 6e-5, 2e-3),
    D=(1.4e-3, 3.1e-3, 4.6e-3),
    rho=(998.2, 998.2, 1261.0),
    sigma=(0.0727, 0.0727, 0.0634),
    eta=(1.0e-3, 1.0e-3, 1.41),
    d_grain=(45e-6, 90e-6, 725e-6),
    rho_grain=(2520.0, 2520.0, 2520.0),
    phi=(0.60, 0.60, 0.62),
)


def prior_centre(spec: Mapping) -> float:
    """A central value of a prior (its median where that is simple)."""
    kind = spec["dist"]
    if kind == "lognormal":
        return math.exp(spec["loc"])
    if kind in ("normal", "truncnormal"):
        return min(max(spec["loc"], spec.get("low", -math.inf)), spec.get("high", math.inf))
    if kind == "uniform":
        return 0.5 * (spec["low"] + spec["high"])
    if kind == "fixed":
        return spec["value"]
    return 0.674 * spec["scale"]  # halfnormal


def check_law(law: ph.Law, impacts: ph.Impact = CHECK_IMPACTS, where: str = "") -> None:
    """Refuse a law that is not finite, of the wrong shape, or not differentiable.

    It is evaluated at the centre of its priors on ``impacts``: ln D_c must be finite with
    one value per impact, and its gradient with respect to every parameter finite.
    """
    impacts = ph.Impact.of(**impacts._asdict())
    n = impacts.D.shape[0]
    centre = {
        k: jnp.asarray(prior_centre(p.prior), dtype=jnp.float64) for k, p in law.params.items()
    }
    at = f" at the centre of its priors {where}".rstrip()
    try:
        value = jnp.asarray(law.log_diameter(centre, impacts))
        grads = jax.grad(lambda p: jnp.sum(law.log_diameter(p, impacts)))(centre)
    except Exception as err:  # noqa: BLE001  (the user's function, traced by JAX)
        raise InputError(
            f"law {law.name!r}: log_diameter(p, impact) cannot be evaluated and differentiated "
            f"by JAX ({type(err).__name__}: {err}); write it with jax.numpy, taking "
            "parameters from p and the impact's fields (E, D, rho, ...) as arrays"
        ) from None
    if value.shape != (n,):
        raise InputError(
            f"law {law.name!r}: log_diameter returned shape {value.shape} for {n} impacts; it "
            f"must return one ln D_c per impact, shape ({n},)"
        )
    bad = np.flatnonzero(~np.isfinite(np.asarray(value)))
    if bad.size:
        raise InputError(
            f"law {law.name!r}: log_diameter is {float(value[bad[0]])}{at} (impact "
            f"{bad[0] + 1} of {n}); it must return a finite ln D_c [ln m] there"
        )
    for name, g in grads.items():
        if not np.isfinite(float(g)):
            raise InputError(f"law {law.name!r}: the gradient in {name!r} is not finite{at}")
        if float(g) == 0.0:
            raise InputError(
                f"law {law.name!r}: ln D_c does not depend on {name!r}{at} (zero gradient); "
                "remove the parameter or fix the formula"
            )


def check_params(what: str, params: Mapping, owner: str | None = None) -> dict:
    """Each parameter of a user's law or observable as a :class:`crater_infer.physics.Param`
    (its prior checked, its default a finite number); ``what`` names the owner in errors."""
    if not isinstance(params, Mapping):
        raise InputError(
            f'{what}: params must map each parameter name to {{"prior": {{...}}, "default": value}}'
        )
    records = {}
    for pname, entry in params.items():
        if not isinstance(pname, str) or not pname.isidentifier() or keyword.iskeyword(pname):
            raise InputError(f"{what}: parameter name {pname!r} is not an identifier")
        if pname in RESERVED or pname.startswith(("sigma_", "tau_", "z_")):
            raise InputError(
                f"{what}: parameter name {pname!r} is taken by the package (impact "
                "fields, noise and pooling parameters, command-line options); rename it"
            )
        if not isinstance(entry, Mapping) or set(entry) - {"prior", "default"}:
            raise InputError(
                f"{what}, parameter {pname!r}: give {{'prior': {{...}}, 'default': value}}"
            )
        if "prior" not in entry or "default" not in entry:
            missing = " and ".join(k for k in ("prior", "default") if k not in entry)
            raise InputError(f"{what}, parameter {pname!r}: {missing} missing")
        prior = check_prior(pname, entry["prior"])
        if prior["reason"] == "set by the user":
            prior["reason"] = f"set by the author of {owner or what}"
        try:
            default = float(entry["default"])
        except (TypeError, ValueError):
            default = math.nan
        if not math.isfinite(default) or isinstance(entry["default"], bool):
            raise InputError(
                f"{what}, parameter {pname!r}: default must be a finite number "
                f"(got {entry['default']!r})"
            )
        records[pname] = ph.Param(prior, default, published=True)
    return records


def register_law(
    name: str,
    log_diameter,
    params: Mapping,
    *,
    prefactor: str | None = None,
    reference: str = "",
    replace: bool = False,
    formula: str = "",
) -> ph.Law:
    """Add a crater-diameter law; after this, ``name`` works like a shipped law.

    ``log_diameter(p, impact)`` returns ln D_c (D_c in metres) from ``p``, a mapping of the
    law's parameter names to values, and ``impact``, a :class:`crater_infer.Impact` whose
    fields ``E, D, rho, sigma, eta, d_grain, rho_grain, phi`` are SI arrays; write it with
    ``jax.numpy``. ``params`` maps each parameter name to ``{"prior": {...}, "default":
    value}``, the prior in the form of ``campaign.toml``'s ``[priors]`` (for example
    ``{"dist": "lognormal", "loc": 0.5, "scale": 0.5}``), the default used by ``simulate``
    and ``predict``. ``prefactor`` names the parameter that partial pooling (``--pool``)
    varies. A name that exists is refused unless ``replace=True``.

    The law is checked before it is added: finite, one value per impact, and a finite,
    non-zero gradient in every parameter at the centre of its priors.
    """
    if not isinstance(name, str) or not name or any(c in name for c in ", /\\\t\n"):
        raise InputError(
            f"law name {name!r}: give a non-empty name without spaces, commas or slashes "
            "(it is used in --models lists and file names)"
        )
    if not callable(log_diameter):
        raise InputError(f"law {name!r}: log_diameter must be a function log_diameter(p, impact)")
    if not isinstance(params, Mapping) or not params:
        raise InputError(
            f"law {name!r}: params must map each parameter name to "
            '{"prior": {...}, "default": value}'
        )
    records = check_params(f"law {name!r}", params, repr(name))
    if prefactor is not None and prefactor not in records:
        raise InputError(
            f"law {name!r}: prefactor {prefactor!r} is not one of its parameters "
            f"({', '.join(records)})"
        )
    law = ph.Law(
        name,
        log_diameter,
        records,
        prefactor=prefactor,
        reference=str(reference),
        formula=str(formula),
        origin=ph.laws.current_origin(),
    )
    check_law(law)
    return ph.laws.add_law(law, replace=replace)


def unregister_law(name: str) -> None:
    """Remove a law registered by the user (shipped laws stay)."""
    law = ph.get_law(name)
    if law.origin == ph.laws.SHIPPED:
        raise InputError(f"{name!r} is shipped with crater_infer and cannot be removed")
    del ph.LAWS[name]
