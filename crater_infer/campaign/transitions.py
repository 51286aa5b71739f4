"""Measured transitions: ``transitions.csv``, one E* per liquid, grain and drop size."""

from pathlib import Path

import numpy as np

from .outliers import PROPERTIES, transition_outliers
from .schema import TRANSITION_COLUMNS, TRANSITION_D_TOLERANCE
from .table import Problems, numeric, read_checked, repeated_rows, require, texts


def read_transitions(path: Path, impact: dict) -> tuple[dict, list]:
    """The measured transitions of a campaign whose impacts' columns are ``impact``
    (``liquid``, ``grain``, ``D`` [m] and the properties), as columns on the
    ``transition`` dimension (SI), and warnings about them (repeated rows, one liquid,
    bed and drop size given E* values far apart, or an E* far from the others')."""
    imp_l, imp_g, imp_D = impact["liquid"], impact["grain"], impact["D"]
    problems = Problems(path)
    table = read_checked(path, TRANSITION_COLUMNS, problems)
    problems.raise_if_any()
    require(
        table,
        problems,
        ("liquid", "grain", "D", "Estar"),
        "transitions.csv needs liquid, grain, D, Estar (and optionally Estar_err)",
    )
    problems.raise_if_any()
    num = numeric(table, TRANSITION_COLUMNS, problems)
    liquids, grains = texts(table, "liquid"), texts(table, "grain")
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
    warnings = _disagreements(path, table, num, liquids, grains)
    first = [int(np.flatnonzero((imp_l == lq) & (imp_g == g))[0]) for lq, g in zip(liquids, grains)]
    props = {p: np.asarray(impact[p])[first] for p in PROPERTIES if p in impact}
    warnings += transition_outliers(table, {**props, "D": num["D"], "Estar": num["Estar"]})
    columns = {
        "transition_liquid": liquids.astype(str),
        "transition_grain": grains.astype(str),
        "transition_D": num["D"],
        "Estar": num["Estar"],
    }
    if "Estar_err" in num:
        columns["Estar_err"] = num["Estar_err"]
    return columns, warnings


SPREAD = 1.5  # E* of one liquid, bed and drop size further apart than this ratio: warned


def _disagreements(path, table, num, liquids, grains) -> list:
    out = [
        f"{path}, row {row}: repeats row {first}; a repeated E* counts twice in the fit: "
        "delete the copy"
        for row, first in repeated_rows(table)
    ]
    D, E = num["D"], num["Estar"]
    for i, row in enumerate(table.rows):
        for j in range(i):  # the first earlier transition of the same configuration
            same = liquids[i] == liquids[j] and grains[i] == grains[j]
            if not same or abs(D[i] / D[j] - 1) > TRANSITION_D_TOLERANCE:
                continue
            ratio = max(E[i], E[j]) / min(E[i], E[j])
            if ratio > SPREAD:
                out.append(
                    f"{path}, rows {table.rows[j]} and {row}: E* of {liquids[i]} on {grains[i]} "
                    f"at D = {D[i] * 1e3:.3g} mm differ {ratio:.1f}-fold ({E[j]:.3g} and "
                    f"{E[i]:.3g} J); check the rows or their units"
                )
            break
    return out
