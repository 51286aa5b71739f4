"""The registry of liquids and grains shipped in ``data/`` (SI units, with sources)."""

import csv
import difflib
from dataclasses import dataclass
from functools import lru_cache

from ..base.paths import data_dir
from ..errors import InputError, excerpt

LIQUID_PROPERTIES = ("rho", "sigma", "eta")
GRAIN_PROPERTIES = ("d_grain", "rho_grain", "phi")


@dataclass(frozen=True)
class Liquid:
    """A liquid: density rho [kg/m^3], surface tension sigma [N/m], viscosity eta [Pa s]."""

    name: str
    rho: float
    sigma: float
    eta: float
    verified: bool = False
    source: str = ""


@dataclass(frozen=True)
class Grain:
    """A granular bed: grain diameter d_grain [m], grain density rho_grain [kg/m^3], packing phi."""

    name: str
    d_grain: float
    rho_grain: float
    phi: float
    verified: bool = False
    source: str = ""


@lru_cache(maxsize=2)
def _rows(file: str) -> dict:
    """A registry file's rows by name (read with the standard library: predict stays quick)."""
    with (data_dir() / file).open(newline="") as f:
        lines = [line for line in f if not line.lstrip().startswith("#")]
    return {row["name"]: row for row in csv.DictReader(lines)}


def liquids() -> dict:
    """The liquid registry: each liquid's row (strings, as in the file) by name."""
    return _rows("liquids.csv")


def grains() -> dict:
    """The grain registry: each bed's row (strings, as in the file) by name."""
    return _rows("grains.csv")


def suggest(name: str, names) -> str:
    """' (did you mean a, b?)' for the closest registry names, or ''."""
    close = difflib.get_close_matches(str(name), list(names), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(close)}?)" if close else ""


def get_liquid(name: str) -> Liquid:
    """The registry's liquid called ``name``."""
    table = liquids()
    if name not in table:
        raise InputError(
            f"unknown liquid {excerpt(name)}{suggest(name, table)}; known: {', '.join(table)}"
        )
    row = table[name]
    return Liquid(
        name,
        float(row["rho"]),
        float(row["sigma"]),
        float(row["eta"]),
        row["verified"] == "yes",
        str(row["source"]),
    )


def get_grain(name: str) -> Grain:
    """The registry's grain called ``name``."""
    table = grains()
    if name not in table:
        raise InputError(
            f"unknown grain {excerpt(name)}{suggest(name, table)}; known: {', '.join(table)}"
        )
    row = table[name]
    return Grain(
        name,
        float(row["d_grain"]),
        float(row["rho_grain"]),
        float(row["phi"]),
        row["verified"] == "yes",
        str(row["source"]),
    )
