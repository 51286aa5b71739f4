"""Units: quantities with units in command-line values and CSV headers, parsed by pint."""

import re
import sys
from functools import lru_cache

from ..errors import InputError, excerpt
from .unit_table import FACTORS


@lru_cache(maxsize=1)
def _pint():
    """pint, imported on first use with Dask hidden: pint imports Dask (0.4 s) only to
    wrap Dask arrays in quantities, which the package never does; a process that uses Dask
    imports it itself, before or after (a ``None`` in ``sys.modules`` reads as "not
    installed")."""
    if "pint" in sys.modules or "dask" in sys.modules:
        import pint

        return pint
    sys.modules["dask"] = None  # type: ignore[assignment]  # reads as "not installed"
    try:
        import pint
    finally:
        del sys.modules["dask"]
    return pint


DIMENSIONS = {
    "length": "[length]",
    "energy": "[mass] * [length] ** 2 / [time] ** 2",
    "velocity": "[length] / [time]",
    "density": "[mass] / [length] ** 3",
    "surface tension": "[mass] / [time] ** 2",
    "viscosity": "[mass] / [length] / [time]",
    "dimensionless": "",
}
SI_UNITS = {
    "length": "m",
    "energy": "J",
    "velocity": "m/s",
    "density": "kg/m^3",
    "surface tension": "N/m",
    "viscosity": "Pa s",
    "dimensionless": "",
}


def add_kind(kind: str, unit: str) -> str:
    """A kind of quantity measured in ``unit`` (any unit pint knows), under the name
    ``kind``; returns its SI unit. Refused with a message where pint cannot read it."""
    q = _quantity(unit, f"observable {kind!r}")
    base = q.to_base_units()
    DIMENSIONS.setdefault(kind, str(q.dimensionality) if not q.dimensionless else "")
    SI_UNITS.setdefault(kind, f"{base.units:~}" if not q.dimensionless else "")
    return SI_UNITS[kind]


@lru_cache(maxsize=1)
def registry():
    """The package's pint registry (``um`` and ``µm`` both mean micrometre).

    pint's disk cache of parsed definitions is left off: it unpickles its files, and a
    damaged one broke every later run. Parsing the definitions takes about 0.15 s, once
    per process, and only where a unit is read.
    """
    return _pint().UnitRegistry(cache_folder=None)


def _check_dimension(q, kind: str, what: str):
    ureg = registry()
    if not q.check(DIMENSIONS[kind] or ureg.dimensionless.dimensionality):
        raise InputError(
            f"{what}: {q.units:~} is not a unit of {kind} (use e.g. {SI_UNITS[kind] or 'no unit'})"
        )


def _quantity(unit: str, what: str):
    """One ``unit`` as a pint quantity, or an error naming ``what`` it was given for."""
    try:
        return registry().Quantity(1.0, unit.replace("µ", "u"))
    except Exception as err:  # noqa: BLE001  (pint's parser raises many kinds, tokenize's too)
        raise InputError(f"{what}: {excerpt(unit)} is not a unit pint knows ({err})") from None


def unit_factor(unit: str, kind: str, what: str) -> float:
    """The factor that converts a value in ``unit`` to SI for a quantity of ``kind``.

    The units campaigns commonly use (``mm``, ``mPa s``, ...) come from a memo of pint's
    answers (``unit_table.py``), which spares a process pint's import and registry (about
    0.5 s); any other unit is pint's to read.
    """
    factor = FACTORS.get((unit, kind))
    return factor if factor is not None else pint_factor(unit, kind, what)


def pint_factor(unit: str, kind: str, what: str) -> float:
    """pint's factor that converts a value in ``unit`` to SI for a quantity of ``kind``."""
    q = _quantity(unit, what)
    _check_dimension(q, kind, what)
    return _clean(float(q.to(SI_UNITS[kind] or registry().dimensionless).magnitude))


def _clean(x: float) -> float:
    """Drop the last-digit noise of a unit conversion (3.1 mm gives 0.0031, not 0.00310...03)."""
    return float(f"{x:.15g}")


_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(text: str, kind: str, what: str) -> float:
    """A value like ``3.1mm``, ``6e-5J`` or ``60 µJ`` as an SI float; a bare number is SI.

    The number and the unit are split before pint reads the unit, so ``1e15J`` is 1e15
    joules (Python would read the digits glued to ``J`` as an imaginary literal).
    """
    s = str(text).strip()
    m = _NUMBER.match(s)
    if not m:
        raise InputError(
            f"{what}: cannot read {excerpt(text)}; write a number and a unit, e.g. 3.1mm or 6e-5J"
        )
    value, unit = float(m.group(1)), m.group(2)
    if not unit:
        return value
    return _clean(value * unit_factor(unit, kind, what))
