"""Campaigns: a user's table of impacts, read safely into an ``xarray.Dataset``.

A campaign is one CSV file of impacts, or a folder holding ``impacts.csv`` and, optionally,
``transitions.csv`` (measured E* per liquid, grain and D), ``materials.csv`` (liquids and
grains not in the registry) and ``campaign.toml`` (title, who, when, notes, priors).

Every problem of a file is collected and reported at once, each naming the file, the row
(as a spreadsheet counts it: the header is row 1), the column, what is wrong and how to
fix it. Nothing is written while reading.
"""

import csv
import io
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from . import materials as mat
from . import physics as ph
from .errors import InputError
from .units import SI_UNITS, unit_factor

MORPHOLOGIES = ("ring", "pellet", "asymmetric", "splash")
BELOW_ESTAR = ("ring", "pellet")
OBSERVABLES = ("Dc", "dc", "Dg", "morphology")
LABELS = ("liquid", "grain", "run", "session")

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

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


@dataclass
class _Problems:
    """Problems found in one file, reported together."""

    path: Path
    items: list = field(default_factory=list)

    def add(self, row, column, message):
        where = f"{self.path}"
        if row is not None:
            where += f", row {row}"
        if column is not None:
            where += f", column {column!r}"
        self.items.append(f"{where}: {message}")

    def raise_if_any(self):
        if self.items:
            n = len(self.items)
            head = f"{n} problem{'s' if n > 1 else ''} in {self.path}:\n" if n > 1 else ""
            raise InputError(head + "\n".join(self.items))


@dataclass
class _Table:
    """A parsed CSV: SI values by column name, with the file row of each record."""

    path: Path
    columns: dict  # name -> list of raw cell strings (or None when empty)
    units: dict  # name -> factor to SI
    rows: list  # file row number (1-based) of each record
    ignored: list


def _read_table(path: Path, known: dict, problems: _Problems) -> _Table | None:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        problems.add(None, None, "is not UTF-8 text; save it as CSV (UTF-8)")
        return None
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    lines = [(i, s) for i, s in lines if s.strip() and not s.lstrip().startswith("#")]
    if not lines:
        problems.add(None, None, "is empty; it needs a header row and one row per record")
        return None
    parsed = list(csv.reader(io.StringIO("\n".join(s for _, s in lines))))
    header_row, header = lines[0][0], parsed[0]
    names, units, seen, ignored = [], {}, {}, []
    for j, cell in enumerate(header):
        m = _HEADER.match(cell)
        if not m:
            problems.add(
                header_row,
                cell,
                "cannot read this header; write it as name or name [unit], e.g. D [mm]",
            )
            names.append(None)
            continue
        name, unit = m.group(1), m.group(2)
        if name in seen:
            problems.add(
                header_row,
                cell,
                f"duplicated header (also column {seen[name] + 1}); keep one column per quantity",
            )
            names.append(None)
            continue
        seen[name] = j
        if name not in known:
            close = mat.suggest(name, known)
            if close:
                problems.add(header_row, cell, f"unknown column{close}")
            else:
                ignored.append(name)
            names.append(None)
            continue
        kind = known[name]
        if unit:
            if kind is None:
                problems.add(header_row, cell, "a text column takes no unit; remove the brackets")
            else:
                try:
                    units[name] = unit_factor(unit, kind, "unit")
                except InputError as err:
                    problems.add(header_row, cell, f"{err}; the column holds a {kind}")
        elif kind is not None:
            units[name] = 1.0
        names.append(name)
    if len(parsed) == 1:
        problems.add(None, None, "has a header but no data rows")
    columns = {n: [] for n in names if n is not None}
    rows = []
    for (row, _), cells in zip(lines[1:], parsed[1:]):
        if len(cells) != len(header):
            problems.add(
                row,
                None,
                f"has {len(cells)} fields but the header has {len(header)}; "
                "check for a missing or extra comma",
            )
            continue
        rows.append(row)
        for name, cell in zip(names, cells):
            if name is not None:
                cell = cell.strip()
                columns[name].append(cell if cell else None)
    return _Table(path, columns, units, rows, ignored)


def _numbers(table: _Table, name: str, kind: str, problems: _Problems) -> np.ndarray:
    """Column ``name`` (a ``kind`` of quantity) in SI, NaN where empty; each bad cell reported."""
    out = np.full(len(table.rows), np.nan)
    factor = table.units.get(name, 1.0)
    lo, hi, unit = PLAUSIBLE.get(name, (None, None, None))
    for i, (row, cell) in enumerate(zip(table.rows, table.columns[name])):
        if cell is None:
            continue
        try:
            value = float(cell)
        except ValueError:
            problems.add(row, name, f"{cell!r} is text in a numeric column; write a number")
            continue
        if not math.isfinite(value):
            problems.add(
                row,
                name,
                f"{cell} is not a finite number; write a measured value or leave the cell empty",
            )
            continue
        if value < 0 or (value == 0 and name not in ZERO_ALLOWED):
            problems.add(
                row, name, f"{cell} must be positive; a {name} of zero or less is not physical"
            )
            continue
        si = value * factor
        if name == "phi" and not si < 1:
            problems.add(row, name, f"{cell} is not a packing fraction; it must lie in (0, 1)")
            continue
        if lo is not None and si > 0 and not (lo <= si <= hi):
            problems.add(
                row,
                name,
                f"{cell} means {si:g} {SI_UNITS[kind]}, implausible for {name} (almost surely "
                f"a unit slip); if the column is in {unit}, write its header as '{name} [{unit}]'",
            )
            continue
        out[i] = si
    return out


def _require(table: _Table, problems: _Problems, names, hint: str) -> None:
    """Report each of ``names`` missing from the header (``hint`` may use {name})."""
    for name in names:
        if name not in table.columns:
            problems.add(1, name, "missing column; " + hint.format(name=name))


def _numeric(table: _Table, kinds: dict, problems: _Problems) -> dict:
    """Every numeric column of the table in SI (NaN where empty), bad cells reported."""
    return {
        n: _numbers(table, n, k, problems)
        for n, k in kinds.items()
        if k is not None and n in table.columns
    }


def _texts(table: _Table, name: str) -> np.ndarray:
    return np.array(
        [c if c is not None else "" for c in table.columns.get(name, [None] * len(table.rows))],
        dtype=object,
    )


def _read_materials(path: Path) -> tuple[dict, dict]:
    """Liquids and grains defined in a campaign's ``materials.csv``."""
    problems = _Problems(path)
    table = _read_table(path, MATERIAL_COLUMNS, problems)
    problems.raise_if_any()
    _require(
        table,
        problems,
        ("kind", "name"),
        "materials.csv needs kind, name and the properties (rho, sigma, eta for a "
        "liquid; d_grain, rho_grain, phi for a grain)",
    )
    problems.raise_if_any()
    values = _numeric(table, MATERIAL_COLUMNS, problems)
    liquids, grains = {}, {}
    for i, row in enumerate(table.rows):
        kind, name = table.columns["kind"][i], table.columns["name"][i]
        props = mat.LIQUID_PROPERTIES if kind == "liquid" else mat.GRAIN_PROPERTIES
        if kind not in ("liquid", "grain"):
            problems.add(row, "kind", f"{kind!r} must be 'liquid' or 'grain'")
            continue
        missing = [p for p in props if p not in values or not np.isfinite(values[p][i])]
        if missing:
            problems.add(row, missing[0], f"the {kind} {name!r} needs {', '.join(missing)}")
            continue
        source = (table.columns.get("source") or [None] * len(table.rows))[i] or f"{path.name}"
        entry = {p: float(values[p][i]) for p in props} | {"source": source}
        (liquids if kind == "liquid" else grains)[name] = entry
    problems.raise_if_any()
    return liquids, grains


def _resolve_materials(table, problems, overrides, extra, kind):
    """Per-row property arrays for liquids or grains, and the per-row source."""
    props = mat.LIQUID_PROPERTIES if kind == "liquid" else mat.GRAIN_PROPERTIES
    registry = mat.liquids() if kind == "liquid" else mat.grains()
    names = _texts(table, kind)
    n = len(table.rows)
    values = {p: np.full(n, np.nan) for p in props}
    sources = np.empty(n, dtype=object)
    for i, (row, name) in enumerate(zip(table.rows, names)):
        if not name:
            problems.add(
                row,
                kind,
                f"empty; name the {kind} (a registry name or one defined in materials.csv)",
            )
            continue
        given = {
            p: overrides[p][i] for p in props if p in overrides and np.isfinite(overrides[p][i])
        }
        if name in extra:
            base, src = extra[name], extra[name]["source"]
        elif name in registry.index:
            base, src = registry.loc[name], str(registry.loc[name].source)
        elif len(given) == len(props):
            base, src = {}, "impacts.csv columns"
        else:
            lacking = [p for p in props if p not in given]
            problems.add(
                row,
                kind,
                f"unknown {kind} {name!r}{mat.suggest(name, registry.index)}; "
                f"use a registry name, define it in materials.csv, or give its "
                f"{', '.join(lacking)} columns",
            )
            continue
        for p in props:
            values[p][i] = given[p] if p in given else float(base[p])
        overridden = [p for p in given if len(base)]
        sources[i] = src + (f" ({', '.join(overridden)} from the row)" if overridden else "")
    return names, values, sources


def _read_toml(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: not valid TOML ({err}); fix the line it names") from None


def load_campaign(path) -> xr.Dataset:
    """Read a campaign (a CSV file or a campaign folder) into an ``xarray.Dataset``.

    One ``impact`` dimension. Every row carries its liquid and grain names (coordinates),
    their properties (``rho``, ``sigma``, ``eta``, ``d_grain``, ``rho_grain``, ``phi``),
    the drop diameter ``D``, and the impact energy ``E``, velocity ``U`` and release height
    ``h`` (computed from whichever one the row gives; ``energy_from`` says which). The
    observables ``Dc``, ``dc``, ``Dg`` (NaN where not measured), ``morphology`` ("" where
    not labelled), and measurement errors ``*_err`` appear when the file has them.
    Measured transitions sit on a ``transition`` dimension (``Estar``). All SI; units and
    sources are in the attributes; it round-trips through NetCDF.

    Raises :class:`crater_infer.InputError` listing every problem found.
    """
    path = Path(path)
    if path.is_dir():
        impacts_path = path / "impacts.csv"
        if not impacts_path.is_file():
            raise InputError(
                f"{path}: a campaign folder needs impacts.csv (found "
                f"{', '.join(sorted(p.name for p in path.iterdir())) or 'nothing'})"
            )
        folder = path
    elif path.is_file():
        impacts_path, folder = path, None
    else:
        raise InputError(f"{path}: no such file or folder; give a campaign CSV or folder")

    meta = {}
    extra_liquids, extra_grains = {}, {}
    if folder is not None:
        if (folder / "campaign.toml").is_file():
            meta = _read_toml(folder / "campaign.toml")
        if (folder / "materials.csv").is_file():
            extra_liquids, extra_grains = _read_materials(folder / "materials.csv")

    problems = _Problems(impacts_path)
    table = _read_table(impacts_path, IMPACT_COLUMNS, problems)
    if table is None:
        problems.raise_if_any()
    _require(table, problems, ("liquid", "grain", "D"), "every impact needs {name}")
    energy_cols = [c for c in ("E", "U", "h") if c in table.columns]
    if not energy_cols:
        problems.add(
            1,
            "E",
            "missing column; give the impact energy E, velocity U or release "
            "height h (one per row)",
        )
    problems.raise_if_any()

    num = _numeric(table, IMPACT_COLUMNS, problems)
    n = len(table.rows)
    for i, row in enumerate(table.rows):
        raw = [c for c in energy_cols if table.columns[c][i] is not None]
        if len(raw) == 0:
            problems.add(row, "/".join(energy_cols), "none of E, U, h is given; give exactly one")
        elif len(raw) > 1:
            problems.add(
                row,
                "/".join(raw),
                f"both {' and '.join(raw)} are given; give exactly one of E, U, h per row",
            )
        if "h_err" in num and np.isfinite(num["h_err"][i]) and raw != ["h"]:
            problems.add(
                row,
                "h_err",
                "a height error needs the release height h on the same row; remove it or give h",
            )
        if "D" in num and table.columns["D"][i] is None:
            problems.add(row, "D", "empty; every impact needs its drop diameter")
    if "Dc" in num and "dc" in num:
        for i, row in enumerate(table.rows):
            if num["dc"][i] > num["Dc"][i]:
                problems.add(
                    row,
                    "dc",
                    f"a crater depth ({num['dc'][i]:.4g} m) larger than its "
                    f"diameter ({num['Dc'][i]:.4g} m) is not physical; check the "
                    "columns or their units",
                )
    if "morphology" in table.columns:
        for row, cell in zip(table.rows, table.columns["morphology"]):
            if cell is not None and cell not in MORPHOLOGIES:
                problems.add(
                    row,
                    "morphology",
                    f"{cell!r} is not a morphology; use one of "
                    f"{', '.join(MORPHOLOGIES)}{mat.suggest(cell, MORPHOLOGIES)}",
                )

    liquid, lprops, lsource = _resolve_materials(table, problems, num, extra_liquids, "liquid")
    grain, gprops, gsource = _resolve_materials(table, problems, num, extra_grains, "grain")
    problems.raise_if_any()

    D, rho = num["D"], lprops["rho"]
    E = np.full(n, np.nan)
    energy_from = np.empty(n, dtype=object)
    for c in energy_cols:
        rows = np.isfinite(num[c])
        energy_from[rows] = c
    if "E" in num:
        m = energy_from == "E"
        E[m] = num["E"][m]
    if "U" in num:
        m = energy_from == "U"
        E[m] = np.asarray(ph.impact_energy(num["U"][m], D[m], rho[m]))
    if "h" in num:
        m = energy_from == "h"
        E[m] = np.asarray(
            ph.impact_energy(ph.velocity_from_height(num["h"][m], D[m], rho[m]), D[m], rho[m])
        )
    U = np.asarray(ph.velocity_from_energy(E, D, rho))
    h = np.array(ph.height_from_velocity(U, D, rho))
    if "h" in num:
        m = energy_from == "h"
        h[m] = num["h"][m]

    data = {
        "D": D,
        "E": E,
        "U": U,
        "h": h,
        **lprops,
        **gprops,
    }
    for name in ("Dc", "dc", "Dg", "Dc_err", "dc_err", "Dg_err", "h_err"):
        if name in num:
            data[name] = num[name]
    coords = {"liquid": ("impact", liquid.astype(str)), "grain": ("impact", grain.astype(str))}
    for label in ("run", "session"):
        if label in table.columns:
            coords[label] = ("impact", _texts(table, label).astype(str))
    ds = xr.Dataset({k: ("impact", v) for k, v in data.items()}, coords=coords)
    ds["energy_from"] = ("impact", energy_from.astype(str))
    if "morphology" in table.columns:
        ds["morphology"] = ("impact", _texts(table, "morphology").astype(str))
    ds["liquid_source"] = ("impact", lsource.astype(str))
    ds["grain_source"] = ("impact", gsource.astype(str))
    ds["file_row"] = ("impact", np.asarray(table.rows, dtype=np.int64))
    for name, var in ds.data_vars.items():
        kind = IMPACT_COLUMNS.get(name)
        if kind is not None:
            var.attrs["units"] = SI_UNITS[kind] or "1"
    ds["E"].attrs["units"] = "J"

    if folder is not None and (folder / "transitions.csv").is_file():
        ds = _attach_transitions(ds, folder / "transitions.csv")

    ds.attrs.update(
        {
            "title": str(meta.get("title", impacts_path.stem)),
            "who": str(meta.get("who", "")),
            "when": str(meta.get("when", "")),
            "notes": str(meta.get("notes", "")),
            "synthetic": int(bool(meta.get("synthetic", False))),
            "priors": json.dumps(meta.get("priors", {})),
            "truth": json.dumps(meta.get("truth", {})),
            "source": str(path),
            "ignored_columns": ", ".join(table.ignored),
        }
    )
    return ds


def _attach_transitions(ds: xr.Dataset, path: Path) -> xr.Dataset:
    problems = _Problems(path)
    table = _read_table(path, TRANSITION_COLUMNS, problems)
    problems.raise_if_any()
    _require(
        table,
        problems,
        ("liquid", "grain", "D", "Estar"),
        "transitions.csv needs liquid, grain, D, Estar (and optionally Estar_err)",
    )
    problems.raise_if_any()
    num = _numeric(table, TRANSITION_COLUMNS, problems)
    liquids, grains = _texts(table, "liquid"), _texts(table, "grain")
    imp_l, imp_g, imp_D = ds.liquid.values, ds.grain.values, ds.D.values
    for i, row in enumerate(table.rows):
        if not np.isfinite(num["D"][i]) or not np.isfinite(num["Estar"][i]):
            if table.columns["D"][i] is None or table.columns["Estar"][i] is None:
                problems.add(
                    row,
                    "Estar" if table.columns["D"][i] else "D",
                    "empty; a transition needs D and Estar",
                )
            continue
        same = (imp_l == liquids[i]) & (imp_g == grains[i])
        if not same.any():
            problems.add(
                row,
                "liquid",
                f"no impacts of {liquids[i]} on {grains[i]} in "
                "impacts.csv; a transition must describe impacts of the campaign",
            )
            continue
        close = np.abs(imp_D[same] / num["D"][i] - 1) <= TRANSITION_D_TOLERANCE
        if not close.any():
            problems.add(
                row,
                "D",
                f"no impacts of {liquids[i]} on {grains[i]} with D = "
                f"{num['D'][i] * 1e3:.3g} mm (within 2%); sizes there: "
                f"{', '.join(f'{d * 1e3:.3g}' for d in np.unique(imp_D[same]))} mm",
            )
    problems.raise_if_any()
    ds = ds.assign_coords(
        transition_liquid=("transition", liquids.astype(str)),
        transition_grain=("transition", grains.astype(str)),
    )
    ds["transition_D"] = ("transition", num["D"], {"units": "m"})
    ds["Estar"] = ("transition", num["Estar"], {"units": "J"})
    if "Estar_err" in num:
        ds["Estar_err"] = ("transition", num["Estar_err"], {"units": "J"})
    return ds


def observables(ds: xr.Dataset) -> list[str]:
    """The observables a campaign measured: any of Dc, dc, Dg, morphology, Estar."""
    found = [n for n in ("Dc", "dc", "Dg") if n in ds and np.isfinite(ds[n].values).any()]
    if "morphology" in ds and (ds["morphology"].values != "").any():
        found.append("morphology")
    if "Estar" in ds and ds.sizes.get("transition", 0):
        found.append("Estar")
    return found


def summary(ds: xr.Dataset) -> str:
    """A short text summary: impacts per liquid and grain, observables, E range."""
    import pandas as pd

    lines = [
        f"{ds.attrs.get('title', '')}: {ds.sizes['impact']} impacts"
        + (" (synthetic)" if ds.attrs.get("synthetic") else "")
    ]
    counts = pd.Series(1, index=pd.MultiIndex.from_arrays([ds.liquid.values, ds.grain.values]))
    for (liquid, grain), count in counts.groupby(level=[0, 1]).sum().items():
        lines.append(f"  {liquid} on {grain}: {count}")
    obs = []
    for name in observables(ds):
        if name == "morphology":
            count = int((ds.morphology.values != "").sum())
        elif name == "Estar":
            count = ds.sizes["transition"]
        else:
            count = int(np.isfinite(ds[name].values).sum())
        obs.append(f"{name} ({count})")
    lines.append("observables: " + (", ".join(obs) or "none"))
    E = ds.E.values
    lines.append(
        f"E from {E.min():.3g} J to {E.max():.3g} J; D from {ds.D.values.min() * 1e3:.3g}"
        f" to {ds.D.values.max() * 1e3:.3g} mm"
    )
    if ds.attrs.get("ignored_columns"):
        lines.append(f"ignored columns: {ds.attrs['ignored_columns']}")
    return "\n".join(lines)


def save_dataset(ds: xr.Dataset, path) -> None:
    """Write a campaign Dataset to NetCDF (atomically: a temporary file, then a rename)."""
    from .io import atomic_path

    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp)


def open_dataset(path) -> xr.Dataset:
    """Read a campaign Dataset written by :func:`save_dataset`."""
    with xr.open_dataset(path) as ds:
        return ds.load()
