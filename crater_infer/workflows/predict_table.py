"""``crater-infer predict --fit``: predictions of fitted laws at new impacts, as a table.

The new impacts are one impact given on the command line or a plan in the campaign CSV
format (``--impacts``, e.g. what ``crater-infer design`` wrote). The table written by
``--out`` keeps every column of the plan and adds, for each size the fits model,
``<name>_median``, ``<name>_low``, ``<name>_high`` in the campaign's units, and
``Estar_median``, ``Estar_low``, ``Estar_high`` (a new measurement of E*) and
``p_above_Estar`` where the fits model E*.
"""

import csv
import io
from pathlib import Path

import numpy as np
import xarray as xr

from .. import physics as ph
from ..errors import InputError


def _unit(name) -> str:
    """A size's unit where the fitted campaign names none (its record's)."""
    o = ph.OBSERVABLES.get(name)
    return o.unit if o is not None and o.unit is not None else "mm"


def _kind(name) -> str:
    o = ph.OBSERVABLES.get(name)
    return o.quantity if o is not None and o.quantity is not None else "length"


def one_impact(liquid, grain, D, *, E=None, U=None, h=None) -> xr.Dataset:
    """One new impact as a campaign Dataset (registry liquid and grain, SI values)."""
    from ..campaign.predict import checked_impact, release_height

    E, U = checked_impact(liquid, D, E=E, U=U, h=h)
    height = release_height(U, D, liquid.rho) if h is None else h
    values = {
        "D": D,
        "E": E,
        "U": U,
        "h": np.nan if height is None else height,
        "rho": liquid.rho,
        "sigma": liquid.sigma,
        "eta": liquid.eta,
        "d_grain": grain.d_grain,
        "rho_grain": grain.rho_grain,
        "phi": grain.phi,
    }
    coords = {"liquid": ("impact", [liquid.name]), "grain": ("impact", [grain.name])}
    return xr.Dataset({k: ("impact", [float(v)]) for k, v in values.items()}, coords=coords)


def campaign_units(fit) -> dict:
    """The unit of each size in the header of the campaign the fit was made from."""
    from .design import header_unit

    campaign = fit.attrs.get("campaign_path") or fit.attrs.get("campaign_source") or ""
    sizes = [b for b in fit.spec.observables if b in ph.sizes()] or ["Dc"]
    return {n: header_unit(campaign, n, _unit(n)) for n in sizes}


def _raw(path: Path, ds) -> tuple[list, list]:
    """The plan's header and, for each impact of ``ds``, its cells as written."""
    from ..campaign.load import locate
    from ..campaign.table import Problems, records

    path = locate(path)[0]  # a plan folder's impacts.csv
    parsed = records(path.read_text(encoding="utf-8-sig"), Problems(path))
    header = list(parsed[0].cells)
    while len(header) > 1 and not header[-1].strip():
        header.pop()
    by_row = {r.row: r.cells for r in parsed[1:]}
    rows = [list(by_row[int(r)][: len(header)]) for r in ds.file_row.values]
    return header, rows


def write_table(prediction, plan: Path, ds, out, units, *, force=False, inputs=()) -> Path:
    """The plan with the predictions appended, written atomically to ``out``."""
    from ..base.atomic import write_result
    from ..campaign.units import unit_factor

    header, rows = _raw(plan, ds)
    s = prediction.summary
    added, columns = [], []
    for name in prediction.sizes:
        f = unit_factor(units[name], _kind(name), name)
        for stat in ("median", "low", "high"):
            added.append(f"{name}_{stat} [{units[name]}]")
            columns.append(np.asarray(s[f"{name}_{stat}"], dtype=float) / f)
    if "p_above_Estar" in s:
        for stat in ("median", "low", "high"):  # a new measurement of E*, as for the sizes
            added.append(f"Estar_{stat} [J]")
            columns.append(np.asarray(s[f"Estar_{stat}"], dtype=float))
        added.append("p_above_Estar")
        columns.append(np.asarray(s["p_above_Estar"], dtype=float))
    clash = [c for c in added if c in header]
    if clash:
        raise InputError(
            f"{plan}: the plan already has a column {clash[0]!r}; give the plan without "
            "earlier predictions"
        )
    from .._version import __version__
    from ..base.atomic import GENERATOR

    precision = [n for n in prediction.notes if "posterior draws:" in n]
    text = io.StringIO()
    text.write(  # one line: a reader skips it, as a plan's
        f"# {GENERATOR} {__version__}: the plan {plan.name} with the predictions of "
        f"{', '.join(prediction.weights)}{''.join(f' ({n})' for n in precision)}; a cell "
        "beginning with = + - @, a tab or a carriage return that is not a number is written "
        "after a ' so that a spreadsheet shows it as text, not as a formula\n"
    )
    w = csv.writer(text, lineterminator="\n")
    w.writerow([as_text(c) for c in header + added])
    cells_added = zip(*(_formatted(c, "{:.6g}") for c in columns))  # a column at a time
    w.writerows([as_text(c) for c in cells] + list(new) for cells, new in zip(rows, cells_added))

    def write(tmp):
        Path(tmp).write_text(text.getvalue(), encoding="utf-8")

    return write_result(out, write, force=force, inputs=inputs, kind="table")


def _formatted(values, spec, missing="") -> list[str]:
    """Each value of a column as ``spec`` writes it (``missing`` where it is not finite)."""
    values = np.asarray(values, dtype=float)
    finite = np.isfinite(values).tolist()
    return [spec.format(v) if ok else missing for v, ok in zip(values.tolist(), finite)]


_FORMULA = ("=", "+", "-", "@", "\t", "\r")


def as_text(cell: str) -> str:
    """A cell a spreadsheet would run as a formula (``=cmd|' /C calc'!A0``, ``@SUM(1)``)
    written after a ``'`` so that it shows as text (OWASP's rule); numbers stay as they are."""
    if not cell.startswith(_FORMULA):
        return cell
    try:
        float(cell)
        return cell
    except ValueError:
        return "'" + cell


def _numeric(frame) -> list[str]:
    import pandas as pd

    return [k for k in frame.columns if pd.api.types.is_numeric_dtype(frame[k].dtype)]


def lines(prediction, units) -> list[str]:
    """The prediction as readable lines, one block per impact."""
    from ..campaign.units import unit_factor

    p, out = prediction, []
    pct = f"{100 * p.level:g}%"
    if len(p.weights) > 1:
        out.append(
            "stacked over " + ", ".join(f"{n} (weight {w:.3f})" for n, w in p.weights.items())
        )
    s = p.summary
    column = {k: s[k].tolist() for k in s.columns}  # Python values: formatted fast
    finite = {k: np.isfinite(np.asarray(s[k], dtype=float)).tolist() for k in _numeric(s)}
    factor = {name: unit_factor(units[name], _kind(name), name) for name in p.sizes}
    for i in range(len(s)):
        r = {k: v[i] for k, v in column.items()}
        h = "" if not finite["h"][i] else f", h = {r['h'] * 100:.4g} cm"
        out.append(
            f"{r['liquid']} drop, D = {r['D'] * 1e3:.4g} mm, on {r['grain']}: "
            f"E = {r['E']:.4g} J, U = {r['U']:.4g} m/s{h}"
        )
        for name in p.sizes:
            f = factor[name]
            if not finite[f"{name}_median"][i]:
                out.append(f"  {name:<6} n/a (above the law's E* in every draw: no marble)")
                continue
            out.append(
                f"  {name:<6} {r[f'{name}_median'] / f:.4g} {units[name]}, {pct} interval "
                f"{r[f'{name}_low'] / f:.4g} to {r[f'{name}_high'] / f:.4g} (a new "
                f"measurement); the law alone {r[f'{name}_curve_low'] / f:.4g} to "
                f"{r[f'{name}_curve_high'] / f:.4g}"
            )
        if "p_above_Estar" in r:
            out.append(
                f"  E*     {r['Estar_median']:.4g} J, {pct} interval {r['Estar_low']:.4g} to "
                f"{r['Estar_high']:.4g} (a new measurement); the law alone "
                f"{r['Estar_curve_low']:.4g} to {r['Estar_curve_high']:.4g}"
            )
            out.append(
                f"  P(above E*) = {r['p_above_Estar']:.3f} (this impact's own E* scatters "
                "as a new measurement does)"
            )
    out += [f"note: {n}" for n in p.notes]
    return out
