"""Campaigns: a user's table of impacts, read safely into an ``xarray.Dataset``.

A campaign is one CSV file of impacts, or a folder holding ``impacts.csv`` and, optionally,
``transitions.csv`` (measured E* per liquid, grain and D), ``materials.csv`` (liquids and
grains not in the registry) and ``campaign.toml`` (title, who, when, notes, priors, and
``[laws] file`` naming the campaign's own crater laws).

Every problem of a file is collected and reported at once, each naming the file, the row
(as a spreadsheet counts it: the header is row 1), the column, what is wrong and how to
fix it. Nothing is written while reading.
"""

import json
import os
import stat
import tomllib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import physics as ph
from ..base.options import option
from ..base.prior_spec import check_prior
from ..errors import InputError, excerpt
from .campaign_materials import campaign_materials, resolve_materials, used_materials
from .materials import merge_materials, suggest
from .outliers import outliers
from .schema import IMPACT_COLUMNS, MORPHOLOGIES
from .table import Problems, Table, numeric, read_checked, repeated_rows, require, texts
from .transitions import read_transitions
from .units import SI_UNITS


def read_toml(path: Path) -> dict:
    """A campaign's ``campaign.toml`` as a dict (an :class:`InputError` if it is not TOML)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: is not UTF-8 text; save it as UTF-8") from None
    except OSError as err:
        raise InputError(
            f"{path}: cannot be read ({err.strerror}); check its permissions"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: not valid TOML ({err}); fix the line it names") from None
    except (ValueError, RecursionError) as err:  # a 5000-digit integer, tables 2000 deep
        kind = "nested too deeply" if isinstance(err, RecursionError) else str(err)[:80]
        raise InputError(f"{path}: cannot be read as a campaign file ({kind})") from None


META_KEYS = ("title", "who", "when", "notes", "synthetic", "priors", "truth", "laws")
SHARED_PARAMETERS = (
    *ph.SHARED_CONSTANTS,
    "sigma_Dc",
    "sigma_dc",
    "sigma_Dg",
    "sigma_Estar",
    "tau_liquid",
    "tau_grain",
)


def known_parameters() -> set[str]:
    """Every parameter a prior may name: each registered law's and the shared ones (and
    ``tau_<label>``, the pooling of any label)."""
    return {n for law in ph.LAWS.values() for n in law.params} | set(SHARED_PARAMETERS)


def is_parameter(name: str) -> bool:
    """Whether a prior may name ``name``."""
    return name in known_parameters() or (name.startswith("tau_") and len(name) > 4)


def check_meta(path: Path, meta: dict) -> None:
    """Refuse unknown keys of campaign.toml and priors that are malformed or name nothing.

    A prior may name a parameter of any registered law (a campaign can hold priors for
    several) or a shared one; one for the campaign's own law is checked once its laws
    file is loaded.
    """
    unknown = [k for k in meta if k not in META_KEYS]
    if unknown:
        raise InputError(
            f"{path}: unknown key {excerpt(unknown[0])}{suggest(unknown[0], META_KEYS)}; "
            f"campaign.toml takes {', '.join(META_KEYS)} (free text goes in notes)"
        )
    priors = meta.get("priors", {})
    if not isinstance(priors, dict):
        raise InputError(
            f"{path}: [priors] must be a table of name = {{dist = ..., ...}}, e.g. "
            'beta = {dist = "normal", loc = 0.17, scale = 0.02}'
        )
    known = known_parameters()
    for name, spec in priors.items():
        if not is_parameter(name) and not meta.get("laws"):
            raise InputError(
                f"{path}: [priors] {excerpt(name)} is not a parameter of any law"
                f"{suggest(name, sorted(known))}; parameters: {', '.join(sorted(known))}"
            )
        try:
            check_prior(name, spec)
        except InputError as err:
            raise InputError(f"{path}: [priors] {err}") from None


def locate(path) -> tuple[Path, Path | None]:
    """(impacts.csv, the campaign folder or None) of a campaign path."""
    path = Path(path)
    if path.is_dir():
        try:
            names = sorted(p.name for p in path.iterdir())
        except OSError as err:
            raise InputError(
                f"{path}: the campaign folder cannot be read ({err.strerror}); "
                "check its permissions"
            ) from None
        impacts_path = member(path, "impacts.csv")
        if impacts_path is None:
            raise InputError(
                f"{path}: a campaign folder needs impacts.csv (found "
                f"{', '.join(excerpt(n, 30) for n in names[:12]) or 'nothing'})"
            )
        return impacts_path, path
    if os.path.lexists(path):
        return _regular(path, path), None
    raise InputError(f"{path}: no such file or folder; give a campaign CSV or folder")


def member(folder: Path, name: str) -> Path | None:
    """The campaign file ``folder/name`` if there is one (None if not).

    A campaign's files are regular files inside its folder: a link leading out of it, a
    device, a pipe or a socket is refused, naming it (a campaign may come from anyone,
    and reading ``/dev/zero`` or a link to ``/etc/shadow`` must not happen).
    """
    path = folder / name
    if not os.path.lexists(path):
        return None
    if path.is_symlink() and not path.resolve().is_relative_to(folder.resolve()):
        raise InputError(
            f"{path}: is a link to a file outside the campaign folder; copy the file into "
            "the folder instead"
        )
    return _regular(path, path)


def _regular(path: Path, name: Path) -> Path:
    """``path`` if it is a regular file, else an :class:`InputError` naming ``name``."""
    try:
        mode = path.stat().st_mode
    except OSError as err:
        raise InputError(f"{name}: cannot be read ({err.strerror})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"{name}: is a folder where a file is expected")
    if not stat.S_ISREG(mode):
        raise InputError(
            f"{name}: is not a regular file (a device, pipe or socket); a campaign's "
            "files are CSV and TOML files"
        )
    return path


def _read_impacts(impacts_path: Path) -> tuple[Table, list, Problems]:
    """The impacts table and its energy columns, with the columns every impact needs."""
    problems = Problems(impacts_path)
    table = read_checked(impacts_path, IMPACT_COLUMNS, problems)
    require(table, problems, ("liquid", "grain", "D"), "every impact needs {name}")
    energy_cols = [c for c in ("E", "U", "h") if c in table.columns]
    if not energy_cols:
        problems.add(
            table.header_row,
            "E",
            "missing column; give the impact energy E, velocity U or release "
            "height h (one per row)",
        )
    problems.raise_if_any()
    return table, energy_cols, problems


def _check_rows(table: Table, num: dict, energy_cols: list, problems: Problems) -> None:
    """Row by row: one energy per row, height errors with heights, depth below diameter."""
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
        if "Dc" in num and "dc" in num and num["dc"][i] > num["Dc"][i]:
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
                    f"{excerpt(cell)} is not a morphology; use one of "
                    f"{', '.join(MORPHOLOGIES)}{suggest(cell, MORPHOLOGIES)}",
                )


def _kinematics(num: dict, energy_cols: list, rho: np.ndarray, n: int) -> dict:
    """E, U and h of every impact from whichever one its row gives (``energy_from``)."""
    D = num["D"]
    E = np.full(n, np.nan)
    energy_from = np.empty(n, dtype=object)
    for c in energy_cols:
        energy_from[np.isfinite(num[c])] = c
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
    return {"E": E, "U": U, "h": h, "energy_from": energy_from}


def _check_energies(table, num, kin, problems) -> None:
    """Every route to E checked as an E column is: a height or speed whose drop gives an
    energy no drop impact has (a size or height in the wrong unit) is named at its cell."""
    from .schema import PLAUSIBLE, implausible

    lo, hi, _ = PLAUSIBLE["E"]
    for i, row in enumerate(table.rows):
        col, E = kin["energy_from"][i], kin["E"][i]
        if col not in ("h", "U") or row in problems.rows or not np.isfinite(E):
            continue
        if implausible("E", E):
            D = num["D"][i]
            problems.add(
                row,
                col,
                f"{table.columns[col][i]} {table.stated.get(col, 'SI')} with D "
                f"{D * 1e3:.3g} mm gives E = {E:.3g} J, implausible for a drop impact "
                f"({lo:g} to {hi:g} J): check the units of D and {col}",
            )


COORDS = ("liquid", "grain", "run", "session", "transition_liquid", "transition_grain")


@dataclass(frozen=True)
class Checked:
    """A campaign read and checked, not yet a Dataset: its columns as NumPy arrays (SI) on
    the ``impact`` and ``transition`` dimensions, and its attributes. What ``validate``
    needs (it imports no xarray); :func:`load_campaign` makes the Dataset of it."""

    impact: dict
    transition: dict
    attrs: dict
    labels: tuple = ()  # the lab's own text columns (session, operator, ...): coordinates


def _impact_columns(table, num, kin, liquid, grain) -> dict:
    """The impacts' columns, in the Dataset's order: coordinates, then variables."""
    names, props, sources = liquid
    gnames, gprops, gsources = grain
    out = {"liquid": names.astype(str), "grain": gnames.astype(str)}
    for label in ("run", "session"):
        if label in table.columns:
            out[label] = texts(table, label).astype(str)
    out |= {"D": num["D"], "E": kin["E"], "U": kin["U"], "h": kin["h"], **props, **gprops}
    for name in (*ph.sizes(), *(f"{n}_err" for n in ph.sizes()), "h_err", "D_err"):
        if name in num:
            out[name] = num[name]
    out["energy_from"] = kin["energy_from"].astype(str)
    if "morphology" in table.columns:
        out["morphology"] = texts(table, "morphology").astype(str)
    out["liquid_source"] = sources.astype(str)
    out["grain_source"] = gsources.astype(str)
    out["file_row"] = np.asarray(table.rows, dtype=np.int64)
    for name, cells in table.extra.items():  # the lab's own labels (session, operator, ...)
        if name not in out:  # (a column named as what the package adds is refused)
            out[name] = np.asarray(cells, dtype=str)
    return out


def _dataset(campaign: Checked):
    """The impacts as a Dataset on one ``impact`` dimension, SI units in the attributes."""
    import xarray as xr

    dims = {
        **dict.fromkeys(campaign.impact, "impact"),
        **dict.fromkeys(campaign.transition, "transition"),
    }
    columns = campaign.impact | campaign.transition
    coords = (*COORDS, *campaign.labels)
    ds = xr.Dataset(
        {k: (dims[k], v) for k, v in columns.items() if k not in coords},
        coords={k: (dims[k], v) for k, v in columns.items() if k in coords},
    )
    for name, var in ds.data_vars.items():
        kind = IMPACT_COLUMNS.get(str(name))
        if kind is not None:
            var.attrs["units"] = SI_UNITS[kind] or "1"
    ds["E"].attrs["units"] = "J"
    for name, unit in (("transition_D", "m"), ("Estar", "J"), ("Estar_err", "J")):
        if name in ds:
            ds[name].attrs["units"] = unit
    ds.attrs.update(campaign.attrs)
    return ds


TABLE_D_MAX = 5.8e-3  # [m] the largest drop of the Gunn & Kinzer terminal-velocity table


def _sound_rows_warnings(table, num, kin, liquid, grain, problems) -> list[str]:
    """The warnings of the rows without a problem (a slipped decimal point among them),
    for a file that has problems too: every mistake of a file named in one pass."""
    bad = np.array([r in problems.rows for r in table.rows])
    if bad.all():
        return []
    with np.errstate(all="ignore"):
        impact = _impact_columns(table, num, kin, liquid, grain)
        return _warnings(table, num) + outliers(table, impact, exclude=bad)


def _rows(rows) -> str:
    return ", ".join(map(str, rows[:5])) + (" ..." if len(rows) > 5 else "")


def _warnings(table: Table, num: dict) -> list[str]:
    """What the campaign holds that it can read but should not trust without a look."""
    out = []
    measured = [c for c in ph.measured_columns() if c in table.columns]
    copies = repeated_rows(table) if measured else []
    if copies:
        out.append(
            f"{table.path}, rows {_rows([r for r, _ in copies])}: {len(copies)} row(s) repeat "
            f"earlier rows cell for cell (rows {_rows([e for _, e in copies])}); each copy "
            "counts again in the fit: delete the copies unless they are repeated measurements"
        )
    if len(table.rows) > 1 and len(np.unique(num["D"])) == 1:
        given = [num[c] for c in ("E", "U", "h") if c in num]
        if all(len(np.unique(v[np.isfinite(v)])) <= 1 for v in given):
            out.append(
                f"{table.path}: all {len(table.rows)} impacts share one drop size and one "
                "impact energy (or height); a law's exponents (beta) cannot be learned from "
                "them (their posterior stays their prior): vary D or h"
            )
    large = [row for row, D in zip(table.rows, num["D"]) if D > TABLE_D_MAX]
    if large:
        rows = ", ".join(map(str, large[:5])) + (" ..." if len(large) > 5 else "")
        out.append(
            f"{table.path}, row{'s' if len(large) > 1 else ''} {rows}, column 'D': "
            f"{len(large)} drop(s) larger than 5.8 mm, "
            "past the terminal-velocity table (such drops break up in free fall); "
            "check the column's unit (D [mm]?)"
        )
    return out


def laws_file(folder: Path | None, meta: dict) -> Path | None:
    """The campaign's own laws file named by ``[laws] file`` in campaign.toml, if any."""
    laws = meta.get("laws")
    if folder is None or laws is None:
        return None
    name = laws.get("file") if isinstance(laws, dict) else None
    if not isinstance(name, str) or not name:
        raise InputError(
            f'{folder / "campaign.toml"}: [laws] needs file = "laws.py", a Python file '
            "beside campaign.toml that calls crater_infer.register_law"
        )
    path = folder / name
    if Path(name).suffix != ".py":
        raise InputError(
            f"{folder / 'campaign.toml'}: [laws] file {excerpt(name)} is not a Python file; "
            'name the .py file that calls crater_infer.register_law (e.g. file = "laws.py")'
        )
    if Path(name).is_absolute() or not path.resolve().is_relative_to(folder.resolve()):
        raise InputError(
            f"{folder / 'campaign.toml'}: [laws] file {excerpt(name)} lies outside the "
            "campaign folder; a campaign runs only a laws file inside its own folder "
            '(e.g. file = "laws.py")'
        )
    if member(folder, name) is None:
        raise InputError(
            f"{folder / 'campaign.toml'}: [laws] file {excerpt(name)} does not exist in {folder}"
        )
    return path


def load_campaign(path, materials=()):
    """Read a campaign (a CSV file or a campaign folder) into an ``xarray.Dataset``.

    One ``impact`` dimension. Every row carries its liquid and grain names (coordinates),
    their properties (``rho``, ``sigma``, ``eta``, ``d_grain``, ``rho_grain``, ``phi``),
    the drop diameter ``D``, and the impact energy ``E``, velocity ``U`` and release height
    ``h`` (computed from whichever one the row gives; ``energy_from`` says which). The
    observables ``Dc``, ``dc``, ``Dg`` (NaN where not measured), ``morphology`` ("" where
    not labelled), and measurement errors ``*_err`` appear when the file has them.
    Measured transitions sit on a ``transition`` dimension (``Estar``). All SI; units and
    sources are in the attributes; it round-trips through NetCDF.

    A campaign's own laws file (``[laws] file``) is named in the attributes, never run
    here: :func:`crater_infer.load_laws` runs it.

    ``materials``: liquids and beds known beside the registry and the folder's own
    ``materials.csv``, as ``(where, {"liquid": {...}, "grain": {...}})`` pairs (a fit's,
    :func:`crater_infer.inference.fit_file.fit_materials`); a name defined twice with other
    values is refused, naming both. The attribute ``materials`` (JSON) records every
    liquid and bed the rows use, with its properties and source.

    Raises :class:`crater_infer.InputError` listing every problem found.
    """
    return _dataset(read_campaign(path, materials))


def read_campaign(path, materials=()) -> Checked:
    """Read and check a campaign as :func:`load_campaign` does, without making it a Dataset.

    Raises :class:`crater_infer.InputError` listing every problem found.
    """
    impacts_path, folder = locate(path)
    meta, own = {}, None
    if folder is not None:
        if toml := member(folder, "campaign.toml"):
            meta = read_toml(toml)
            check_meta(toml, meta)
        own = member(folder, "materials.csv")
    defined, material_warnings = campaign_materials(own, materials)
    own_laws = laws_file(folder, meta)

    table, energy_cols, problems = _read_impacts(impacts_path)
    num = numeric(table, IMPACT_COLUMNS, problems)
    _check_rows(table, num, energy_cols, problems)
    liquid = resolve_materials(table, problems, num, defined["liquid"], "liquid")
    grain = resolve_materials(table, problems, num, defined["grain"], "grain")
    with np.errstate(all="ignore"):  # (a row with a problem has NaN where it is bad)
        kin = _kinematics(num, energy_cols, liquid[1]["rho"], len(table.rows))
    _check_energies(table, num, kin, problems)
    if problems.items:  # one pass: the other rows' warnings said with the problems
        problems.warnings = _sound_rows_warnings(table, num, kin, liquid, grain, problems)
    problems.raise_if_any()
    used = {
        "liquid": used_materials(liquid[0], liquid[1], "liquid", defined["liquid"]),
        "grain": used_materials(grain[0], grain[1], "grain", defined["grain"]),
    }

    impact = _impact_columns(table, num, kin, liquid, grain)
    warnings = material_warnings + _warnings(table, num) + outliers(table, impact)
    transition: dict = {}
    transitions = member(folder, "transitions.csv") if folder is not None else None
    if transitions is not None:
        transition, transition_warnings = read_transitions(transitions, impact)
        warnings += transition_warnings
    labels = tuple(n for n in table.extra if n in impact)
    return Checked(
        impact,
        transition,
        {
            "title": str(meta.get("title", impacts_path.stem)),
            "who": str(meta.get("who", "")),
            "when": str(meta.get("when", "")),
            "notes": str(meta.get("notes", "")),
            "synthetic": int(bool(meta.get("synthetic", False))),
            "priors": json.dumps(meta.get("priors", {})),
            "truth": json.dumps(meta.get("truth", {})),
            "source": str(path),
            "path": str(Path(path).resolve()),
            "laws_file": str(own_laws.resolve()) if own_laws else "",
            "ignored_columns": ", ".join(table.ignored),
            "labels": ", ".join(labels),
            "materials": json.dumps(used),
            "warnings": json.dumps(warnings),
        },
        labels,
    )


def _columns(campaign) -> tuple[dict, dict]:
    """(columns by name, attributes) of a campaign Dataset or a :class:`Checked` one."""
    if isinstance(campaign, Checked):
        return campaign.impact | campaign.transition, campaign.attrs
    return {k: v.values for k, v in campaign.variables.items()}, campaign.attrs


def observables(campaign) -> list[str]:
    """The observables a campaign (its Dataset, or :class:`Checked`) measured: any of
    :data:`crater_infer.physics.OBSERVABLES`."""
    return _measured(_columns(campaign)[0])


def _measured(columns) -> list[str]:
    found = [n for n in ph.sizes() if n in columns and np.isfinite(columns[n]).any()]
    if "morphology" in columns and (columns["morphology"] != "").any():
        found.append("morphology")
    if len(columns.get("Estar", ())):
        found.append("Estar")
    return found


def summary(campaign) -> str:
    """A short text summary of a campaign (its Dataset, or :class:`Checked`): impacts per
    liquid and grain, observables, E range."""
    columns, attrs = _columns(campaign)
    D, E = columns["D"], columns["E"]
    lines = [
        f"{attrs.get('title', '')}: {len(D)} impacts"
        + (" (synthetic)" if attrs.get("synthetic") else "")
    ]
    counts = Counter(zip(columns["liquid"].tolist(), columns["grain"].tolist(), strict=True))
    lines += [f"  {liquid} on {grain}: {n}" for (liquid, grain), n in sorted(counts.items())]
    obs = []
    for name in _measured(columns):
        if name == "morphology":
            count = int((columns["morphology"] != "").sum())
        elif name == "Estar":
            count = len(columns["Estar"])
        else:
            count = int(np.isfinite(columns[name]).sum())
        obs.append(f"{name} ({count})")
    lines.append("observables: " + (", ".join(obs) or "none"))
    lines.append(
        f"E from {E.min():.3g} J to {E.max():.3g} J; D from {D.min() * 1e3:.3g}"
        f" to {D.max() * 1e3:.3g} mm"
    )
    kept = [n for n in attrs.get("labels", "").split(", ") if n]
    if kept:
        lines.append(
            f"other columns, kept as labels to pool by ({option('pool', kept[0])}): "
            + ", ".join(kept)
        )
    dropped = [n for n in attrs.get("ignored_columns", "").split(", ") if n and n not in kept]
    if dropped:
        lines.append(f"ignored columns: {', '.join(dropped)}")
    lines += [f"WARNING: {w}" for w in json.loads(attrs.get("warnings", "[]"))]
    return "\n".join(lines)


def save_dataset(ds, path) -> None:
    """Write a campaign Dataset to NetCDF (atomically: a temporary file, then a rename)."""
    from ..base.atomic import atomic_path
    from ..base.netcdf import to_netcdf

    with atomic_path(path) as tmp:
        to_netcdf(ds, tmp)


def open_dataset(path):
    """Read a campaign Dataset written by :func:`save_dataset`."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        return ds.load()


def load_campaigns(paths):
    """Several campaigns (CSV files or folders) as one Dataset, each impact and measured
    transition labelled with its campaign (the ``campaign`` coordinate: the file's or
    folder's name), so that ``pool=("campaign",)`` gives each its own level: two labs'
    data inform one law. One path (or a Dataset) is :func:`load_campaign`'s.

    A column or label one campaign lacks is empty (NaN, "") in its rows. The campaigns
    must state the same priors and laws file, if any.
    """
    import xarray as xr

    if isinstance(paths, (str, Path, xr.Dataset)):
        paths = [paths]
    paths = list(paths)
    if len(paths) == 1:
        return paths[0] if isinstance(paths[0], xr.Dataset) else load_campaign(paths[0])
    seen: dict = {}
    for p in paths:
        if isinstance(p, xr.Dataset):
            continue
        key = Path(p).resolve()
        if key in seen:
            raise InputError(
                f"{p}: the campaign is given twice ({seen[key]} and {p}); each of its impacts "
                "would count twice: give each campaign once"
            )
        seen[key] = p
    parts = [load_campaign(p) for p in paths]
    names = _campaign_names(paths)
    copies = _same_impacts(parts, paths)
    for attr in ("priors", "laws_file"):
        said = {p.attrs.get(attr, "") for p in parts}
        if len(said) > 1:
            what = "priors in campaign.toml" if attr == "priors" else "laws files ([laws] file)"
            raise InputError(
                f"{', '.join(map(str, paths))}: these campaigns state different {what}; "
                "fitted together they need one model: give them the same"
            )
    impacts = [_part(ds, "impact", name) for ds, name in zip(parts, names)]
    transitions = [_part(ds, "transition", name) for ds, name in zip(parts, names)]
    ds = xr.merge(
        [_concat(impacts, "impact"), _concat([t for t in transitions if t.sizes], "transition")]
    )
    first = parts[0].attrs
    ds.attrs = {
        **first,
        "title": " + ".join(p.attrs.get("title", "") for p in parts),
        "who": "; ".join(
            dict.fromkeys(p.attrs.get("who", "") for p in parts if p.attrs.get("who"))
        ),
        "when": "; ".join(
            dict.fromkeys(p.attrs.get("when", "") for p in parts if p.attrs.get("when"))
        ),
        "notes": " | ".join(f"{n}: {p.attrs.get('notes', '')}" for n, p in zip(names, parts)),
        "synthetic": int(all(p.attrs.get("synthetic", 0) for p in parts)),
        "truth": json.dumps(
            {n: json.loads(p.attrs.get("truth", "{}") or "{}") for n, p in zip(names, parts)}
        ),
        "source": " + ".join(str(p) for p in paths),
        "path": os.pathsep.join(p.attrs.get("path", "") for p in parts),
        "campaigns": json.dumps(dict(zip(names, (p.attrs.get("source", "") for p in parts)))),
        "ignored_columns": ", ".join(
            dict.fromkeys(
                c for p in parts for c in p.attrs.get("ignored_columns", "").split(", ") if c
            )
        ),
        "labels": ", ".join(
            dict.fromkeys(c for p in parts for c in p.attrs.get("labels", "").split(", ") if c)
        ),
        "materials": json.dumps(
            merge_materials(
                [
                    (str(path), json.loads(p.attrs.get("materials", "{}")))
                    for path, p in zip(paths, parts)
                ]
            )
        ),
        "warnings": json.dumps(
            [w for p in parts for w in json.loads(p.attrs.get("warnings", "[]"))] + copies
        ),
    }
    return ds


def _same_impacts(parts, paths) -> list[str]:
    """Warnings for campaigns whose impacts repeat another's, row for row (a folder copied
    under another name): each copy counts again in the fit."""
    keys = ("liquid", "grain", "D", "E", *(b for b in ph.measured_columns()))
    out: list = []
    prints: dict = {}
    for ds, path in zip(parts, paths):
        cells = [np.asarray(ds[k].values).astype(str) for k in keys if k in ds]
        mark = hash(tuple(map(tuple, cells)))
        if mark in prints:
            out.append(
                f"{path}: its impacts repeat those of {prints[mark]} row for row; each copy "
                "counts again in the fit: give each campaign once"
            )
        prints.setdefault(mark, path)
    return out


def _campaign_names(paths) -> list[str]:
    """Each campaign's name: its folder's (or file's stem), made unique."""
    names = []
    for p in paths:
        path = Path(p)
        base = path.stem if path.is_file() else path.name
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
    return names


def _part(ds, dim, name):
    """The variables of ``ds`` on ``dim``, labelled with the campaign's name."""
    keep = [k for k, v in ds.variables.items() if v.dims == (dim,)]
    part = ds[keep] if keep else ds[[]]
    if dim in ds.dims:
        label = "campaign" if dim == "impact" else "transition_campaign"
        part = part.assign_coords({label: (dim, [name] * ds.sizes[dim])})
    part.attrs = {}
    return part


def _concat(parts, dim):
    """Concatenate along ``dim``, a variable a part lacks filled (NaN, or "" for text)."""
    import xarray as xr

    if not parts:
        return xr.Dataset()
    names = list(dict.fromkeys(k for p in parts for k in p.variables))
    filled = []
    for p in parts:
        n = p.sizes[dim]
        for k in names:
            if k in p.variables:
                continue
            owner = next(q for q in parts if k in q.variables)
            like = owner[k]
            empty = np.full(
                n,
                "" if like.dtype.kind in "US" else np.nan,
                dtype=like.dtype if like.dtype.kind in "US" else float,
            )
            if k in owner.coords:
                p = p.assign_coords({k: (dim, empty)})
            else:
                p = p.assign({k: (dim, empty)})
                p[k].attrs = dict(like.attrs)
        filled.append(p)
    return xr.concat(filled, dim=dim, data_vars="all", coords="all", join="outer")
