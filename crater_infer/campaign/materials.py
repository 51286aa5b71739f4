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
    """' (did you mean a, b?)' for the closest of ``names``, or ''."""
    close = difflib.get_close_matches(str(name), list(names), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(close)}?)" if close else ""


def _entry(kind: str, name: str, defined) -> tuple[dict, str]:
    """(properties, source) of the liquid or grain ``name``: a campaign's own definition
    (``defined``, name -> properties and source) first, then the registry."""
    table = liquids() if kind == "liquid" else grains()
    if defined and name in defined:
        entry = defined[name]
        return entry, str(entry.get("source", ""))
    if name not in table:
        names = [*(defined or {}), *table]
        raise InputError(
            f"unknown {'grain' if kind == 'grain' else 'liquid'} {excerpt(name)}"
            f"{suggest(name, names)}; known: {', '.join(names)}"
        )
    row = table[name]
    return row, str(row["source"])


def get_liquid(name: str, defined=None) -> Liquid:
    """The liquid called ``name``: one of ``defined`` (a campaign's or fit's own
    liquids, name -> ``rho``, ``sigma``, ``eta``, ``source``), else the registry's."""
    row, source = _entry("liquid", name, defined)
    verified = row.get("verified") == "yes"
    return Liquid(name, float(row["rho"]), float(row["sigma"]), float(row["eta"]), verified, source)


def get_grain(name: str, defined=None) -> Grain:
    """The grain called ``name``: one of ``defined`` (a campaign's or fit's own beds,
    name -> ``d_grain``, ``rho_grain``, ``phi``, ``source``), else the registry's."""
    row, source = _entry("grain", name, defined)
    verified = row.get("verified") == "yes"
    return Grain(
        name, float(row["d_grain"]), float(row["rho_grain"]), float(row["phi"]), verified, source
    )


def no_materials() -> dict:
    """An empty set of a campaign's own materials: ``{"liquid": {}, "grain": {}}``."""
    return {"liquid": {}, "grain": {}}


def merge_materials(parts) -> dict:
    """The own materials of several sources as one, ``parts`` a list of ``(where, materials)``.

    A name defined by two sources with other values is refused, naming both sources and
    the values that differ: a prediction must not silently take one lab's bed for another's.
    """
    merged = no_materials()
    origin: dict = {"liquid": {}, "grain": {}}
    for where, materials in parts:
        for kind in ("liquid", "grain"):
            props = LIQUID_PROPERTIES if kind == "liquid" else GRAIN_PROPERTIES
            for name, entry in (materials or {}).get(kind, {}).items():
                if name in merged[kind]:
                    before = merged[kind][name]
                    differ = [p for p in props if not _same(before[p], entry[p])]
                    if differ:
                        changes = ", ".join(f"{p} {before[p]:g} and {entry[p]:g}" for p in differ)
                        raise InputError(
                            f"the {kind} {excerpt(name)} is defined in {origin[kind][name]} and "
                            f"again in {where} with other values ({changes}); give one of them "
                            "another name, or the same values"
                        )
                    continue
                merged[kind][name] = dict(entry)
                origin[kind][name] = where
    return merged


def _same(a, b) -> bool:
    return abs(float(a) - float(b)) <= 1e-12 * max(abs(float(a)), abs(float(b)))
