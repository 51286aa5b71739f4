"""Liquids and grains of a campaign: its ``materials.csv`` and the per-row properties."""

from pathlib import Path

import numpy as np

from ..errors import excerpt
from .materials import (
    GRAIN_PROPERTIES,
    LIQUID_PROPERTIES,
    grains,
    liquids,
    merge_materials,
    no_materials,
    suggest,
)
from .schema import MATERIAL_COLUMNS
from .table import Problems, numeric, read_checked, require, texts


def read_materials_file(path: Path) -> tuple[dict, dict, list]:
    """Liquids and grains defined in a campaign's ``materials.csv``, and warnings (a name
    of the registry redefined). A name defined twice with different values is refused."""
    problems = Problems(path)
    table = read_checked(path, MATERIAL_COLUMNS, problems)
    problems.raise_if_any()
    require(
        table,
        problems,
        ("kind", "name"),
        "materials.csv needs kind, name and the properties (rho, sigma, eta for a "
        "liquid; d_grain, rho_grain, phi for a grain)",
    )
    problems.raise_if_any()
    values = numeric(table, MATERIAL_COLUMNS, problems)
    defined: dict[str, dict] = {"liquid": {}, "grain": {}}  # name -> (first row, properties)
    warnings = []
    for i, row in enumerate(table.rows):
        kind, name = table.columns["kind"][i], table.columns["name"][i]
        props = LIQUID_PROPERTIES if kind == "liquid" else GRAIN_PROPERTIES
        if kind not in ("liquid", "grain"):
            problems.add(row, "kind", f"{excerpt(kind)} must be 'liquid' or 'grain'")
            continue
        missing = [p for p in props if p not in values or not np.isfinite(values[p][i])]
        if missing:
            problems.add(row, missing[0], f"the {kind} {excerpt(name)} needs {', '.join(missing)}")
            continue
        source = (table.columns.get("source") or [None] * len(table.rows))[i] or f"{path.name}"
        entry = {p: float(values[p][i]) for p in props} | {"source": source}
        if name in defined[kind]:
            first, before = defined[kind][name]
            if any(before[p] != entry[p] for p in props):
                problems.add(
                    row,
                    "name",
                    f"the {kind} {excerpt(name)} is defined again with other values (first on row "
                    f"{first}); keep one row per {kind}, or give the variant another name",
                )
            continue
        defined[kind][name] = (row, entry)
        registry = liquids() if kind == "liquid" else grains()
        if name in registry:
            changes = ", ".join(f"{p} {float(registry[name][p]):g} -> {entry[p]:g}" for p in props)
            warnings.append(
                f"{path}, row {row}, column 'name': redefines the registry's {kind} "
                f"{excerpt(name)} "
                f"({changes}); the campaign's values are used"
            )
    problems.raise_if_any()
    found = {k: {n: e for n, (_, e) in d.items()} for k, d in defined.items()}
    return found["liquid"], found["grain"], warnings


def resolve_materials(table, problems, overrides, extra, kind):
    """Per-row property arrays for liquids or grains, and the per-row source."""
    props = LIQUID_PROPERTIES if kind == "liquid" else GRAIN_PROPERTIES
    registry = liquids() if kind == "liquid" else grains()
    names = texts(table, kind)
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
        elif name in registry:
            base, src = registry[name], registry[name]["source"]
        elif len(given) == len(props):
            base, src = {}, "impacts.csv columns"
        else:
            lacking = [p for p in props if p not in given]
            problems.add(
                row,
                kind,
                f"unknown {kind} {excerpt(name)}{suggest(name, [*extra, *registry])}; "
                f"use a registry name, define it in materials.csv, or give its "
                f"{', '.join(lacking)} columns",
            )
            continue
        for p in props:
            values[p][i] = given[p] if p in given else float(base[p])
        overridden = [p for p in given if len(base)]
        sources[i] = src + (f" ({', '.join(overridden)} from the row)" if overridden else "")
    return names, values, sources


def campaign_materials(folder_file: Path | None, given=()) -> tuple[dict, list]:
    """The own materials a campaign reads (``materials.csv`` of its folder, if any, and
    ``given``: ``(where, materials)`` pairs such as a fit's), merged, and the file's
    warnings. A name the file and a given source define with other values is refused."""
    parts, warnings = list(given), list[str]()
    if folder_file is not None:
        own_liquids, own_grains, warnings = read_materials_file(folder_file)
        parts.append((str(folder_file), {"liquid": own_liquids, "grain": own_grains}))
    return merge_materials(parts) if parts else no_materials(), warnings


def used_materials(names, values, kind: str, defined: dict) -> dict:
    """The liquids or grains the rows use, name -> properties and source: a campaign's own
    definition, or the registry's row (a fit carries them, so that a prediction from it
    knows every material its campaign knew). A name whose rows give it other values (the
    property columns of the impacts) is left out: it has no one definition."""
    props = LIQUID_PROPERTIES if kind == "liquid" else GRAIN_PROPERTIES
    registry = liquids() if kind == "liquid" else grains()
    out = {}
    for name in dict.fromkeys(names):
        rows = names == name
        row_values = {p: np.unique(values[p][rows]) for p in props}
        if any(v.size != 1 for v in row_values.values()):
            continue
        if name in defined:
            source = defined[name]["source"]
        elif name in registry:
            source = registry[name]["source"]
        else:
            source = "impacts.csv columns"
        out[str(name)] = {p: float(row_values[p][0]) for p in props} | {"source": str(source)}
    return out
