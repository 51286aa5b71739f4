"""The form of a prior: shared by the law records, ``campaign.toml`` and the models.

A prior is a mapping, in Python or in a campaign's ``campaign.toml``::

    beta = {dist = "normal", loc = 0.17, scale = 0.02}

Distributions: ``lognormal`` (``loc``, ``scale`` of the logarithm), ``normal`` (``loc``,
``scale``), ``uniform`` (``low``, ``high``), ``halfnormal`` (``scale``), ``truncnormal``
(``loc``, ``scale``, ``low``, ``high``), ``fixed`` (``value``: not sampled); each may
carry a ``reason``.
"""

import math
from typing import Any

from ..errors import InputError

FORMS = {
    "lognormal": ("loc", "scale"),
    "normal": ("loc", "scale"),
    "uniform": ("low", "high"),
    "halfnormal": ("scale",),
    "truncnormal": ("loc", "scale", "low", "high"),
    "fixed": ("value",),
}


def check_prior(name: str, spec) -> dict:
    """A validated copy of one prior specification (a clear error otherwise).

    Refused: a table without a known ``dist``, a missing or unknown key, a value that
    is not a finite number (booleans included), a scale that is not positive, bounds
    out of order, and a fixed noise scale (``sigma_*``, ``tau_*``) that is not positive.
    """
    example = '{dist = "normal", loc = 0.17, scale = 0.02}'
    if not isinstance(spec, dict) or "dist" not in spec:
        raise InputError(f"prior for {name!r} must be a table with 'dist', e.g. {example}")
    kind = spec["dist"]
    if not isinstance(kind, str) or kind not in FORMS:
        raise InputError(
            f"prior for {name!r}: unknown dist {kind!r}; use one of {', '.join(FORMS)}"
        )
    missing = [a for a in FORMS[kind] if a not in spec]
    if missing:
        raise InputError(f"prior for {name!r}: {kind} needs {', '.join(missing)}")
    unknown = [k for k in spec if k not in (*FORMS[kind], "dist", "reason")]
    if unknown:
        raise InputError(
            f"prior for {name!r}: {kind} takes {', '.join(FORMS[kind])} (and a reason), "
            f"not {', '.join(map(repr, unknown))}; remove or rename it"
        )
    out: dict[str, Any] = {"dist": kind}
    for a in FORMS[kind]:
        v = spec[a]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        try:
            value = float(v) if ok else math.nan
        except OverflowError:  # an integer of hundreds of digits
            value = math.inf
        if not math.isfinite(value):
            raise InputError(
                f"prior for {name!r}: {a} must be a finite number (got {str(v)[:40]!r})"
            )
        out[a] = value
    if out.get("scale", 1) <= 0:
        raise InputError(f"prior for {name!r}: scale must be positive (got {out['scale']:g})")
    if "low" in out and not out["low"] < out["high"]:
        raise InputError(f"prior for {name!r}: low must be below high")
    if kind == "fixed" and name.startswith(("sigma_", "tau_")) and out["value"] <= 0:
        raise InputError(f"prior for {name!r}: a fixed scale must be positive")
    out["reason"] = str(spec.get("reason", "set by the user"))
    return out
