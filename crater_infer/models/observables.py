"""Users' own observables: :func:`register_observable` checks one, then adds it to
:data:`crater_infer.physics.OBSERVABLES`, where the reader, the model, simulation,
prediction, the checks and the report find it as they find the shipped ones."""

import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .. import physics as ph
from ..campaign import schema
from ..campaign.units import add_kind
from ..errors import InputError
from .laws import CHECK_IMPACTS, RESERVED, check_params, prior_centre
from .priors import DEFAULT_PRIORS

SCATTER_PRIOR = DEFAULT_PRIORS["sigma_Dc"]  # a relative scatter, as the shipped sizes'
SCATTER_DEFAULT = 0.05  # the scatter ``simulate`` draws with


def check_observable(o: ph.Observable, impacts: ph.Impact = CHECK_IMPACTS) -> None:
    """Refuse an observable whose log value is not finite, of the wrong shape, or not
    differentiable in its parameters, at the centre of their priors on ``impacts`` (the
    craters of the Schmidt-Holsapple law at the paper's constants)."""
    impacts = ph.Impact.of(**impacts._asdict())
    n = impacts.D.shape[0]
    sh = ph.get_law("sh")
    log_Dc = sh.log_diameter({"C": 1.74, "beta": 0.17}, impacts)
    own = [p for p in o.params if p != o.scatter]
    centre = {k: jnp.asarray(prior_centre(o.priors[k]), dtype=jnp.float64) for k in own}
    what = f"observable {o.name!r}"
    log_value = o.log_value
    assert log_value is not None, f"{what} is a label: it has no log value to check"
    try:
        value = jnp.asarray(log_value(centre, impacts, log_Dc))
        grads = jax.grad(lambda p: jnp.sum(log_value(p, impacts, log_Dc)))(centre)
    except Exception as err:  # noqa: BLE001  (a user's function may raise anything)
        raise InputError(
            f"{what}: log_value(p, impact, log_Dc) cannot be evaluated and differentiated at "
            f"the centre of its priors ({type(err).__name__}: {err}); write it with "
            "jax.numpy"
        ) from None
    if value.shape != (n,):
        raise InputError(
            f"{what}: log_value returned shape {value.shape} for {n} impacts; it must give "
            "one value per impact (the natural log of the observable in SI units)"
        )
    bad = np.flatnonzero(~np.isfinite(np.asarray(value)))
    if bad.size:
        raise InputError(
            f"{what}: log_value is {float(value[bad[0]])} at the centre of its priors (impact "
            f"{bad[0]} of the check: D = {float(impacts.D[bad[0]]) * 1e3:.3g} mm, "
            f"E = {float(impacts.E[bad[0]]):.3g} J); it must be finite"
        )
    for name, g in grads.items():
        if not np.isfinite(float(g)):
            raise InputError(
                f"{what}: the gradient in {name!r} is not finite at the centre of its priors"
            )
        if float(g) == 0.0:
            raise InputError(
                f"{what}: its log value does not depend on {name!r} (zero gradient); remove "
                "the parameter or fix the formula"
            )


def check_shadowing(name: str, params, laws=None) -> None:
    """Refuse an observable's own parameter that has the name of a law's parameter or of a
    shared constant: it would replace the law's in the fit (a C of the observable's prior
    fitting the crater diameter). ``log_value`` already reads the law's parameters in
    ``p``: an observable that uses the law's C leaves it out of its ``params``."""
    laws = ph.LAWS.values() if laws is None else laws
    for law in laws:
        for p in params:
            if p in law.params or p in ph.SHARED_CONSTANTS:
                owner = f"of the law {law.name!r}" if p in law.params else "shared by the laws"
                raise InputError(
                    f"observable {name!r}: its parameter {p!r} is also a parameter {owner}; "
                    f"log_value reads the law's p[{p!r}] already: leave {p!r} out of params "
                    "to use the law's, or rename it to give the observable its own"
                )


def register_observable(
    name: str,
    log_value,
    params: Mapping,
    *,
    unit: str,
    reference: str = "",
    meaning: str | None = None,
    plausible: tuple[float, float] | None = None,
    below_estar: bool = False,
    replace: bool = False,
) -> ph.Observable:
    """Add a measured quantity; a column ``name [unit]`` of impacts.csv then becomes a
    log-normal block of the model with its own scatter ``sigma_<name>``.

    ``log_value(p, impact, log_Dc)`` returns the observable's natural log in SI units at
    each impact: ``p`` holds the law's parameters and the observable's own, ``impact`` is
    a :class:`crater_infer.Impact` of SI arrays and ``log_Dc`` the law's ln D_c (D_c in
    metres); write it with ``jax.numpy``. ``params`` maps each of its own parameters to
    ``{"prior": {...}, "default": value}`` as in :func:`crater_infer.register_law` (it
    may be empty). ``unit`` is the unit it is usually written in (any unit pint reads:
    ``"mm^3"``, ``"ul"``); the column may be written in any unit of the same dimension, a
    per-row ``name_err`` column giving each measurement's error. ``plausible`` is its SI
    range (values outside are refused as unit slips; default: any positive value);
    ``below_estar`` measures it only at impacts below E* (as the residue diameter).

    Checked before it is added, as laws are: finite, one value per impact, a finite
    non-zero gradient in each of its parameters. A name that exists is refused unless
    ``replace=True`` (never a shipped one's).
    """
    if not isinstance(name, str) or not name.isidentifier() or name.startswith("sigma_"):
        raise InputError(
            f"observable name {name!r}: give an identifier (it is the column of impacts.csv "
            "and names its scatter sigma_<name>)"
        )
    old = ph.OBSERVABLES.get(name)
    if old is not None and old.origin == ph.laws.SHIPPED:
        raise InputError(f"{name!r} is shipped with crater_infer; give your observable a new name")
    origin = ph.laws.current_origin()
    if old is not None and not replace and not ph.laws.same_origin(old.origin, origin):
        where = "" if old.origin == "python" else f" (from {old.origin})"
        raise InputError(f"observable {name!r} exists{where}; pass replace=True to redefine it")
    if old is None and (name in schema.IMPACT_COLUMNS or name in RESERVED):
        raise InputError(
            f"observable name {name!r} is a column or name the package uses already; rename it"
        )
    if not callable(log_value):
        raise InputError(
            f"observable {name!r}: log_value must be a function log_value(p, impact, log_Dc)"
        )
    ph.laws.note_registered("observable", name)
    records = check_params(f"observable {name!r}", params, repr(name))
    taken = {p: o for n, o in ph.OBSERVABLES.items() if n != name for p in o.params}
    clash = sorted(set(records) & (set(taken) | RESERVED))
    if clash:
        o = taken.get(clash[0])
        owner = "the package"
        if o is not None and o.origin != ph.laws.SHIPPED:
            owner = f"the observable {o.name!r}"
        raise InputError(
            f"observable {name!r}: parameter name {clash[0]!r} is taken by {owner}; rename it"
        )
    check_shadowing(name, records)
    if plausible is None:
        plausible = (0.0, math.inf)
    lo, hi = (float(v) for v in plausible)
    if not 0 <= lo < hi:
        raise InputError(f"observable {name!r}: plausible must be (low, high) with 0 <= low < high")
    si = add_kind(name, str(unit))
    scatter = f"sigma_{name}"
    o = ph.Observable(
        name,
        meaning or f"the {name}",
        name,
        str(unit),
        (lo, hi),
        (*records, scatter),
        ph.observables.POSITIVE,
        applies="impacts below E* (a marble forms)" if below_estar else "every impact",
        log_value=log_value,
        err_plausible=(0, hi),
        si_unit=si,
        reference=str(reference),
        priors={**{k: p.prior for k, p in records.items()}, scatter: dict(SCATTER_PRIOR)},
        defaults={**{k: p.default for k, p in records.items()}, scatter: SCATTER_DEFAULT},
        origin=origin,
    )
    check_observable(o)
    ph.OBSERVABLES[name] = o
    schema.add_observable(o)
    return o


def unregister_observable(name: str) -> None:
    """Remove an observable registered by the user (shipped ones stay)."""
    o = ph.OBSERVABLES.get(name)
    if o is None:
        raise InputError(f"no observable {name!r}")
    if o.origin == ph.laws.SHIPPED:
        raise InputError(f"{name!r} is shipped with crater_infer and cannot be removed")
    del ph.OBSERVABLES[name]
    schema.remove_observable(name)
