"""What a campaign file may hold: its columns, their kinds of quantity, plausible ranges."""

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
    "Dc": "length",
    "dc": "length",
    "Dg": "length",
    "Dc_err": "length",
    "dc_err": "length",
    "Dg_err": "length",
    "h_err": "length",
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
    "Estar": "energy",
    "Estar_err": "energy",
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
    "E": (1e-14, 1.0, "uJ"),
    "Dc": (1e-5, 0.5, "mm"),
    "dc": (1e-7, 0.1, "mm"),
    "Dg": (1e-5, 0.5, "mm"),
    "Dc_err": (0, 0.05, "mm"),
    "dc_err": (0, 0.01, "mm"),
    "Dg_err": (0, 0.05, "mm"),
    "h_err": (0, 100.0, "cm"),
    "d_grain": (1e-7, 0.01, "um"),
    "rho": (300.0, 5000.0, "kg/m^3"),
    "rho_grain": (300.0, 20000.0, "kg/m^3"),
    "sigma": (1e-3, 1.0, "mN/m"),
    "eta": (1e-5, 1e3, "mPa s"),
    "Estar": (1e-14, 1.0, "uJ"),
    "Estar_err": (0, 1.0, "uJ"),
}
ZERO_ALLOWED = {"Dc_err", "dc_err", "Dg_err", "h_err", "Estar_err"}
TRANSITION_D_TOLERANCE = 0.02  # relative: a transition's D matches impacts within 2%

# what each column means, for messages that must tell D from d_grain, Dc from dc
MEANINGS = {
    "D": "the drop diameter",
    "E": "the impact energy",
    "U": "the impact velocity",
    "h": "the release height",
    "Dc": "the crater diameter",
    "dc": "the crater depth",
    "Dg": "the residue diameter",
    "d_grain": "the grain diameter",
    "rho": "the liquid density",
    "rho_grain": "the grain density",
    "sigma": "the surface tension",
    "eta": "the viscosity",
    "phi": "the packing fraction",
    "Estar": "the transition energy",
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
    "crater_diameter": "Dc",
    "crater": "Dc",
    "depth": "dc",
    "crater_depth": "dc",
    "residue": "Dg",
    "residue_diameter": "Dg",
    "density": "rho",
    "viscosity": "eta",
    "surface_tension": "sigma",
    "bed": "grain",
    "grains": "grain",
    "sand": "grain",
    "liquids": "liquid",
    "fluid": "liquid",
}


def si_unit(name: str) -> str:
    """The SI unit of a numeric column."""
    from .units import SI_UNITS

    return SI_UNITS[IMPACT_COLUMNS.get(name) or TRANSITION_COLUMNS[name]]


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
