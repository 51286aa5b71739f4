"""Values implausible against the campaign itself: a decimal slip the unit checks miss.

A crater 112 mm across from a 3 mm drop passes every fixed range (craters up to 0.5 m
are read), yet sits ten times above its neighbours. Each size ratio (D_c/D, d_c/D,
D_g/D) is regressed on the logs of the impact's inputs (energy and its square, drop size,
the liquid's and the bed's properties) by iteratively reweighted least squares with
Tukey's biweight, which a few slips cannot drag; a value whose residual exceeds
``OUTLIER_Z`` robust standard deviations and a factor ``OUTLIER_FACTOR`` is named. So is
a measured E* far from the campaign's other configurations (regressed on the same
inputs, bar the energy), when eight or more are measured.
"""

import numpy as np

from ..base.options import option

OUTLIER_Z = 6.0  # robust standard deviations (1.4826 MAD) beyond which a value is named
OUTLIER_FACTOR = 1.5  # ... and at least this ratio from what its neighbours suggest
MIN_ROWS = 12  # fewer measured values than this: no neighbours to judge by
MIN_TRANSITIONS = 8
PROPERTIES = ("rho", "sigma", "eta", "d_grain", "rho_grain", "phi")
RATIOS = {"Dc": "D_c/D", "dc": "d_c/D", "Dg": "D_g/D"}  # each over the drop's own size


def _design(columns: dict, energy: bool) -> np.ndarray:
    parts = [np.log(columns["D"])] + [np.log(columns[p]) for p in PROPERTIES if p in columns]
    if energy:
        logE = np.log(columns["E"])
        parts += [logE, logE**2]
    X = np.column_stack([np.ones_like(parts[0]), *parts])
    X = X - np.r_[0.0, X[:, 1:].mean(axis=0)]  # centred: the square term well conditioned
    return X[:, np.r_[True, np.ptp(X[:, 1:], axis=0) > 0]]


def robust_residuals(X: np.ndarray, y: np.ndarray, steps: int = 30) -> tuple[np.ndarray, float]:
    """Residuals of a biweight regression of ``y`` on ``X``, and their robust scale."""
    w = np.ones_like(y)
    scale = np.inf
    for _ in range(steps):
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        res = y - X @ coef
        scale = max(1.4826 * np.median(np.abs(res - np.median(res))), 1e-12)
        u = res / (4.685 * scale)
        w = np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0)
    return res, scale


def _flagged(X, y, fewest=MIN_ROWS):
    """Indices (into y) of the values far from the regression, with their expected logs."""
    if y.size < max(fewest, 2 * X.shape[1]):
        return []
    res, scale = robust_residuals(X, y)
    far = (np.abs(res) > OUTLIER_Z * scale) & (np.abs(res) > np.log(OUTLIER_FACTOR))
    return [(int(i), float(y[i] - res[i])) for i in np.flatnonzero(far)]


def outliers(table, columns: dict, exclude=None) -> list[str]:
    """Warnings naming each impact of ``table`` (a read :class:`~.table.Table`) whose size
    ratio is far from its neighbours'; ``columns``: the impacts' SI columns (``D``, ``E``,
    the liquid's and the bed's properties, the sizes); ``exclude``: rows (a mask) left out
    of the regression, whose problems are said elsewhere.

    Where every size the row measured (at least two) is off by about one factor, the drop
    size is the cell named: one slip in D shifts D_c/D, d_c/D and D_g/D alike."""
    inputs = (*PROPERTIES, "D", "E")
    flagged: dict = {}  # row index -> {size: (ratio, typical)}
    residual: dict = {}  # size -> (rows, residual of each)
    for name in RATIOS:
        if name not in columns:
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.log(columns[name] / columns["D"])
        if exclude is not None:
            y = np.where(exclude, np.nan, y)
        keep = np.flatnonzero(np.isfinite(y))
        if keep.size < MIN_ROWS:
            continue
        X = _design({k: v[keep] for k, v in columns.items() if k in inputs}, True)
        if keep.size < max(MIN_ROWS, 2 * X.shape[1]):
            continue
        res, scale = robust_residuals(X, y[keep])
        residual[name] = (keep, res / scale)
        for i, expected in _flagged(X, y[keep]):
            j = keep[i]
            flagged.setdefault(j, {})[name] = (float(np.exp(y[j])), float(np.exp(expected)))
    out = []
    odd = odd_drop_sizes(columns["D"], exclude)
    for j in sorted(odd):
        out.append(_odd_drop_warning(table, columns, j, odd[j]))
    for j in sorted(flagged):
        if j in odd:
            continue  # the drop size named: the sizes follow from it
        sizes = _one_factor(j, residual, flagged[j])
        if sizes:
            out.append(_drop_size_warning(table, columns, j, sizes, flagged[j]))
            continue
        for name, (ratio, typical) in flagged[j].items():
            unit = table.stated.get(name, "m")
            near = columns["D"][j] * typical / table.units.get(name, 1.0)
            out.append(
                f"{table.path}, row {table.rows[j]}, column '{name}': "
                f"{table.columns[name][j]} {unit} gives {RATIOS[name]} = {ratio:.3g}, "
                f"{max(ratio / typical, typical / ratio):.1f} times from the {typical:.3g} "
                f"of the campaign's impacts like it (a {name} near {near:.3g} {unit}): a "
                "typo, such as a slipped decimal point? Correct the cell, or fit with "
                f"{option('likelihood', 'student')}, which a few wild values cannot drag"
            )
    return out


DROP_FACTOR = 4.0  # a drop size this many times from the campaign's median, and an outlier


def odd_drop_sizes(D, exclude=None) -> dict:
    """Rows whose drop size is far from every other drop of the campaign (a factor
    ``DROP_FACTOR`` from the median and ``OUTLIER_Z`` robust sds): row index -> the median."""
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(np.asarray(D, dtype=float))
    if exclude is not None:
        y = np.where(exclude, np.nan, y)
    keep = np.flatnonzero(np.isfinite(y))
    if keep.size < MIN_ROWS:
        return {}
    centre = float(np.median(y[keep]))
    scale = 1.4826 * float(np.median(np.abs(y[keep] - centre)))
    far = (np.abs(y[keep] - centre) > np.log(DROP_FACTOR)) & (
        np.abs(y[keep] - centre) > OUTLIER_Z * scale
    )
    return {int(j): float(np.exp(centre)) for j in keep[far]}


def _odd_drop_warning(table, columns, j, median) -> str:
    unit = table.stated.get("D", "m")
    factor = columns["D"][j] / median
    how = f"{factor:.2g} times above" if factor > 1 else f"{1 / factor:.2g} times below"
    typical = median / table.units.get("D", 1.0)
    return (
        f"{table.path}, row {table.rows[j]}, column 'D': {table.columns['D'][j]} {unit} is "
        f"{how} the campaign's median drop ({typical:.3g} {unit}), far from every other: a "
        f"typo, or a length in another unit than the header's {unit}? Its energy and "
        "sizes' ratios follow from it: correct the drop size, not the sizes"
    )


def _one_factor(j, residual, flagged) -> dict:
    """The row's size ratios, if every one it measured (two or more) is off by about the
    same factor, each past the threshold (a slip of the drop size); else nothing."""
    measured = {n: z[np.searchsorted(rows, j)] for n, (rows, z) in residual.items() if j in rows}
    if len(measured) < 2 or len(flagged) < 2:
        return {}
    z = np.array(list(measured.values()))
    same_sign = np.all(z > 0) or np.all(z < 0)
    if not (same_sign and np.all(np.abs(z) > OUTLIER_Z / 2) and len(flagged) >= len(z) - 1):
        return {}
    return measured


def _drop_size_warning(table, columns, j, sizes, flagged) -> str:
    unit = table.stated.get("D", "m")
    cell = table.columns["D"][j]
    factor = float(np.exp(np.mean([np.log(r / t) for r, t in flagged.values()])))
    how = f"{factor:.2g} times above" if factor > 1 else f"{1 / factor:.2g} times below"
    return (
        f"{table.path}, row {table.rows[j]}, column 'D': {cell} {unit} puts every size of "
        f"the row ({', '.join(sizes)}) {how} the ratio to D of the campaign's impacts like "
        "it: the drop size is the cell to check (a typo, or a length in another unit than "
        f"the header's {unit}?), not the sizes"
    )


def transition_outliers(table, columns: dict) -> list[str]:
    """Warnings naming each measured E* of ``table`` (transitions.csv, read) far from the
    campaign's other configurations'; ``columns``: ``Estar``, ``D`` and the properties of
    each transition's liquid and bed, in SI."""
    y = np.log(columns["Estar"])
    keep = np.flatnonzero(np.isfinite(y))
    if keep.size < MIN_TRANSITIONS:
        return []
    X = _design({k: v[keep] for k, v in columns.items() if k in (*PROPERTIES, "D")}, False)
    out = []
    for i, expected in _flagged(X, y[keep], MIN_TRANSITIONS):
        j = keep[i]
        value, typical = np.exp(y[j]), np.exp(expected)
        out.append(
            f"{table.path}, row {table.rows[j]}, column 'Estar': {value:.3g} J is "
            f"{max(value / typical, typical / value):.1f} times from the {typical:.3g} J the "
            "campaign's other transitions suggest: a typo, or another criterion for E*?"
        )
    return out
