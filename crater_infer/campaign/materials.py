"""The registry of liquids and grains shipped in ``data/`` (SI units, with sources)."""

import difflib
from dataclasses import dataclass
from functools import lru_cache

import pandas as pd

from .._paths import data_dir
from ..errors import InputError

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


@lru_cache(maxsize=1)
def liquids() -> pd.DataFrame:
    """The liquid registry as a table indexed by name."""
    return pd.read_csv(data_dir() / "liquids.csv", comment="#").set_index("name")


@lru_cache(maxsize=1)
def grains() -> pd.DataFrame:
    """The grain registry as a table indexed by name."""
    return pd.read_csv(data_dir() / "grains.csv", comment="#").set_index("name")


def suggest(name: str, names) -> str:
    """' (did you mean a, b?)' for the closest registry names, or ''."""
    close = difflib.get_close_matches(str(name), list(names), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(close)}?)" if close else ""


def get_liquid(name: str) -> Liquid:
    """The registry's liquid called ``name``."""
    table = liquids()
    if name not in table.index:
        raise InputError(
            f"unknown liquid {name!r}{suggest(name, table.index)}; known: {', '.join(table.index)}"
        )
    row = table.loc[name]
    return Liquid(
        name,
        float(row.rho),
        float(row.sigma),
        float(row.eta),
        row.verified == "yes",
        str(row.source),
    )


def get_grain(name: str) -> Grain:
    """The registry's grain called ``name``."""
    table = grains()
    if name not in table.index:
        raise InputError(
            f"unknown grain {name!r}{suggest(name, table.index)}; known: {', '.join(table.index)}"
        )
    row = table.loc[name]
    return Grain(
        name,
        float(row.d_grain),
        float(row.rho_grain),
        float(row.phi),
        row.verified == "yes",
        str(row.source),
    )
