"""A fit file checked on load: it may come from anyone, and every later step trusts it.

Its attributes must parse (priors as JSON, whole numbers where they are counts), name
methods, observables and pooling the package knows, and its posterior draws must be
finite and inside the supports of their priors. Anything else is refused in one line
naming the file and what is wrong.
"""

import json
import math
import re

import numpy as np

from .. import physics as ph
from ..base.options import LIKELIHOODS, METHOD_NAMES
from ..base.prior_spec import check_prior
from ..errors import InputError, excerpt

_NAME = re.compile(r"^[\w.+-]{1,80}$")  # a law's name as register_law allows it
_LABEL = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,79}$")  # a pooled column, as a header names it


def _whole(a, key, path, low=0) -> int:
    value = a.get(key)
    try:
        n = int(value)
        ok = n >= low and float(value) == n
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise InputError(f"{path}: attribute {key!r} is {excerpt(value)}, not a whole number")
    return n


def check_attrs(a, path) -> dict:
    """The fit's priors, after its attributes are checked."""
    for key in ("model", "method", "observables", "priors", "seed"):
        if not isinstance(a.get(key), (str, int, np.integer)):
            raise InputError(f"{path}: attribute {key!r} is missing; not a fit crater-infer wrote")
    if not _NAME.match(str(a["model"])):
        raise InputError(f"{path}: attribute 'model' is {excerpt(a['model'])}, not a law's name")
    if a["method"] not in METHOD_NAMES:
        raise InputError(
            f"{path}: attribute 'method' is {excerpt(a['method'])}; a fit is made by one of "
            f"{', '.join(METHOD_NAMES)}"
        )
    observables = [b for b in str(a["observables"]).split(",") if b]
    unknown = [b for b in observables if b not in ph.OBSERVABLES]
    if unknown or not observables:
        what = f"names {excerpt(unknown[0])}" if unknown else "is empty"
        raise InputError(
            f"{path}: attribute 'observables' {what}, not an observable "
            f"({', '.join(ph.OBSERVABLES)}; a user's own must be registered first)"
        )
    if a.get("likelihood", "lognormal") not in LIKELIHOODS:
        raise InputError(f"{path}: attribute 'likelihood' is {excerpt(a['likelihood'])}")
    pool = [p for p in str(a.get("pool", "")).split(",") if p]
    if any(not _LABEL.match(p) for p in pool):
        raise InputError(f"{path}: attribute 'pool' is {excerpt(a['pool'])}")
    check_materials(a, path)
    _whole(a, "seed", path)
    for key in ("chains", "draws", "warmup"):
        if key in a:
            _whole(a, key, path, low=0)
    try:
        priors = json.loads(a["priors"])
    except (TypeError, ValueError, RecursionError):
        raise InputError(
            f"{path}: attribute 'priors' is not JSON ({excerpt(a['priors'])})"
        ) from None
    if not isinstance(priors, dict):
        raise InputError(f"{path}: attribute 'priors' is not a table of priors")
    for name, spec in priors.items():
        try:
            check_prior(name, spec)
        except InputError as err:
            raise InputError(f"{path}: attribute 'priors': {err}") from None
    return priors


def support(name: str, spec: dict) -> tuple[float, float]:
    """The interval a parameter's draws lie in, from its prior."""
    kind = spec["dist"]
    if kind in ("uniform", "truncnormal"):
        return spec["low"], spec["high"]
    if kind in ("lognormal", "halfnormal") or name.startswith(("sigma_", "tau_")):
        return 0.0, math.inf
    return -math.inf, math.inf


SCATTER_MAX = 10.0  # a log-scale sd of 10: a factor 22,000 either way, no measurement's


def check_draws(dt, priors: dict, path) -> None:
    """Every posterior draw finite, and each parameter's inside its prior's support."""
    if "posterior" not in dt.children:
        raise InputError(f"{path}: has no posterior group; not a fit crater-infer wrote")
    post = dt["posterior"]
    for name, var in post.data_vars.items():
        values = np.asarray(var.values)
        if not np.issubdtype(values.dtype, np.number):
            raise InputError(f"{path}: posterior {excerpt(name)} is not numeric")
        if values.size == 0 or not np.all(np.isfinite(values)):
            raise InputError(
                f"{path}: posterior {excerpt(name)} holds NaN or infinite draws; the file is "
                "damaged or was edited: fit again"
            )
        if name.startswith("sigma_") and np.max(values) > SCATTER_MAX:
            raise InputError(
                f"{path}: posterior {excerpt(name)} reaches {np.max(values):.3g}, a log-scale "
                "scatter no measurement has: its campaign could not pin it (too few "
                "observations); fit a campaign with more"
            )
        if name in priors:
            lo, hi = support(name, priors[name])
            if np.any(values < lo) or np.any(values > hi) or (lo == 0 and np.any(values == 0)):
                raise InputError(
                    f"{path}: posterior {excerpt(name)} has draws outside its prior's support "
                    f"({lo:g} to {hi:g}): the file is damaged or was edited: fit again"
                )


_RANGES = {  # each property's bounds (exclusive) as a fit file may give it, in SI
    "rho": (0.0, math.inf),
    "sigma": (0.0, math.inf),
    "eta": (0.0, math.inf),
    "d_grain": (0.0, math.inf),
    "rho_grain": (0.0, math.inf),
    "phi": (0.0, 1.0),
}


def check_materials(a, path) -> dict:
    """The liquids and beds a fit's campaign used (its attribute ``campaign_materials``),
    checked: names as a campaign writes them, every property a finite number in its range.
    A fit written before fits carried them has none: ``{"liquid": {}, "grain": {}}``."""
    from ..campaign.materials import GRAIN_PROPERTIES, LIQUID_PROPERTIES

    text = a.get("campaign_materials", "")
    if not text:
        return {"liquid": {}, "grain": {}}
    try:
        found = json.loads(text)
    except (TypeError, ValueError, RecursionError):
        found = None
    ok = isinstance(found, dict) and set(found) == {"liquid", "grain"}
    ok = ok and all(isinstance(v, dict) for v in found.values())
    if not ok:
        raise InputError(f"{path}: attribute 'campaign_materials' is not a table of materials")
    for kind, props in (("liquid", LIQUID_PROPERTIES), ("grain", GRAIN_PROPERTIES)):
        for name, entry in found[kind].items():
            if not isinstance(entry, dict) or not isinstance(entry.get("source", ""), str):
                raise InputError(f"{path}: the {kind} {excerpt(name)} is not a material's record")
            for prop in props:
                lo, hi = _RANGES[prop]
                value = entry.get(prop)
                if not (isinstance(value, (int, float)) and lo < value < hi):
                    raise InputError(
                        f"{path}: the {kind} {excerpt(name)} has {prop} {excerpt(value)}, not a "
                        "finite number in its range: the file is damaged or was edited"
                    )
    return found


def fit_materials(fits) -> list:
    """``(where, materials)`` of each fit, as :func:`crater_infer.load_campaign` takes them:
    the liquids and beds each fit's campaign knew (its own ``materials.csv`` among them)."""
    out = []
    for f in fits:
        where = str(f.path) if f.path is not None else f"the fit of {f.spec.law}"
        out.append((where, check_materials(f.attrs, where)))
    return out


def check_scales(a, path) -> tuple:
    """The pooled measurement scales of a fit (attribute ``pool_scales``, JSON
    ``[[label, [observable, ...]], ...]``), checked: labels as a header names them,
    observables the fit measured. A fit without them has none."""
    text = a.get("pool_scales", "")
    if not text:
        return ()
    try:
        found = json.loads(text)
    except (TypeError, ValueError, RecursionError):
        found = None
    observables = [b for b in str(a.get("observables", "")).split(",") if b]
    ok = isinstance(found, list) and all(
        isinstance(e, list)
        and len(e) == 2
        and isinstance(e[0], str)
        and _LABEL.match(e[0])
        and isinstance(e[1], list)
        and e[1]
        and all(isinstance(n, str) and n in observables for n in e[1])
        for e in found
    )
    if not ok:
        raise InputError(f"{path}: attribute 'pool_scales' is {excerpt(text)}, not pooled scales")
    return tuple((label, tuple(names)) for label, names in found)
