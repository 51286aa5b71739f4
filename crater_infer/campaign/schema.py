"""What a campaign file may hold: its columns, their kinds of quantity, plausible ranges.

The measured columns (D_c, d_c, D_g, morphology, E* and their ``_err`` columns) come from
the observables' records (:data:`crater_infer.physics.OBSERVABLES`)."""

from ..physics.observables import OBSERVABLES

_SIZES = [o for o in OBSERVABLES.values() if o.size]
_MEASURED = [o for o in OBSERVABLES.values() if o.plausible is not None]

MORPHOLOGIES = ("ring", "pellet", "asymmetric", "splash")
BELOW_ESTAR = ("ring", "pellet")

# column -> kind of quantity (for units); None for text columns
IMPACT_COLUMNS = {
    "liquid": None,
    "grain": None,
    "run": None,
    "session": None,
    "morphology": None,
    "D": "length",
    "E": "energy",
    "U": "velocity",
    "h": "length",
    **{o.name: o.quantity for o in _SIZES},
    **{f"{o.name}_err": o.quantity for o in _SIZES if o.err_plausible is not None},
    "h_err": "length",
    "D_err": "length",  # the drop size's error (imaging): with eiv, a latent true D
    "rho": "density",
    "sigma": "surface tension",
    "eta": "viscosity",
    "d_grain": "length",
    "rho_grain": "density",
    "phi": "dimensionless",
}
TRANSITION_COLUMNS = {
    "liquid": None,
    "grain": None,
    "D": "length",
    **{
        k: o.quantity
        for o in OBSERVABLES.values()
        if o.table == "transitions"
        for k in (o.name, f"{o.name}_err")
    },
}
MATERIAL_COLUMNS = {
    "kind": None,
    "name": None,
    "source": None,
    "rho": "density",
    "sigma": "surface tension",
    "eta": "viscosity",
    "d_grain": "length",
    "rho_grain": "density",
    "phi": "dimensionless",
}

# SI range outside of which a value is almost surely a unit slip: (low, high, typical unit)
PLAUSIBLE = {
    "D": (1e-5, 0.05, "mm"),
    "h": (1e-6, 1e4, "cm"),
    "U": (1e-3, 100.0, "m/s"),
    "E": (1e-14, 3.0, "uJ"),  # a 5 mm drop at 170 m/s, past any free fall: a unit slip
    **{o.name: (*o.plausible, o.unit) for o in _SIZES if o.plausible},
    **{f"{o.name}_err": (*o.err_plausible, o.unit) for o in _SIZES if o.err_plausible},
    "h_err": (0, 100.0, "cm"),
    "D_err": (0, 0.005, "mm"),
    "d_grain": (1e-7, 0.01, "um"),
    "rho": (300.0, 5000.0, "kg/m^3"),
    "rho_grain": (300.0, 20000.0, "kg/m^3"),
    "sigma": (1e-3, 1.0, "mN/m"),
    "eta": (1e-5, 1e3, "mPa s"),
    **{
        k: (*r, o.unit)
        for o in OBSERVABLES.values()
        if o.table == "transitions"
        for k, r in ((o.name, o.plausible), (f"{o.name}_err", o.err_plausible))
        if r is not None
    },
}
ZERO_ALLOWED = {"h_err", "D_err", *(f"{o.name}_err" for o in _MEASURED if o.err_plausible)}
TRANSITION_D_TOLERANCE = 0.02  # relative: a transition's D matches impacts within 2%

# what each column means, for messages that must tell D from d_grain, Dc from dc
MEANINGS = {
    "D": "the drop diameter",
    "E": "the impact energy",
    "U": "the impact velocity",
    "h": "the release height",
    **{o.name: o.meaning for o in _SIZES},
    "d_grain": "the grain diameter",
    "rho": "the liquid density",
    "rho_grain": "the grain density",
    "sigma": "the surface tension",
    "eta": "the viscosity",
    "phi": "the packing fraction",
    **{o.name: o.meaning for o in OBSERVABLES.values() if o.table == "transitions"},
}
# common spellings of the columns, refused with the name to use
SYNONYMS = {
    "height": "h",
    "release_height": "h",
    "drop_height": "h",
    "diameter": "D",
    "drop_diameter": "D",
    "drop_size": "D",
    "energy": "E",
    "impact_energy": "E",
    "velocity": "U",
    "speed": "U",
    **{spelling: o.name for o in OBSERVABLES.values() for spelling in o.synonyms},
    "density": "rho",
    "viscosity": "eta",
    "surface_tension": "sigma",
    "bed": "grain",
    "grains": "grain",
    "sand": "grain",
    "liquids": "liquid",
    "fluid": "liquid",
}


def add_observable(o) -> None:
    """Make a user's observable's columns (``name``, ``name_err``) known to the reader."""
    IMPACT_COLUMNS[o.name] = IMPACT_COLUMNS[f"{o.name}_err"] = o.quantity
    PLAUSIBLE[o.name] = (*o.plausible, o.unit)
    PLAUSIBLE[f"{o.name}_err"] = (*o.err_plausible, o.unit)
    ZERO_ALLOWED.add(f"{o.name}_err")
    MEANINGS[o.name] = o.meaning


def remove_observable(name: str) -> None:
    """Forget a user's observable's columns (:func:`add_observable` undone)."""
    for table in (IMPACT_COLUMNS, PLAUSIBLE):
        table.pop(name, None)
        table.pop(f"{name}_err", None)
    ZERO_ALLOWED.discard(f"{name}_err")
    MEANINGS.pop(name, None)


def si_unit(name: str) -> str:
    """The SI unit of a numeric column."""
    from .units import SI_UNITS

    return SI_UNITS[str(IMPACT_COLUMNS.get(name) or TRANSITION_COLUMNS[name])]


def implausible(name: str, si: float) -> str | None:
    """Why an SI value of ``name`` is implausible (almost surely a unit slip), or None.

    The one plausibility check of every quantity: the campaign reader, ``predict``,
    ``simulate`` and ``design`` all use it.
    """
    if name not in PLAUSIBLE or not si > 0:
        return None
    lo, hi, _ = PLAUSIBLE[name]
    if lo <= si <= hi:
        return None
    u = si_unit(name)
    return f"implausible for {name} ({MEANINGS.get(name, name)}: {lo:g} to {hi:g} {u})"
