"""Prediction at new impacts: D_c against E with each law's predictive band and the stacked one."""

import numpy as np

from .style import MM, energy_unit, impacts, in_own_settings, observed, tidy_log


def _materials(fit, liquid, grain):
    """The liquid and bed of that name with the properties the fit's campaign gave them
    (its own materials included), else the registry's."""
    from types import SimpleNamespace

    from ..campaign import get_grain, get_liquid

    const = fit.datatree["constant_data"]
    liquids = const["impact_liquid"].values.astype(str)
    grains = const["impact_grain"].values.astype(str)

    def of(name, names, fields, registry):
        rows = np.flatnonzero(names == name)
        if rows.size == 0:
            return registry(name)
        values = {k: float(const[k].values[rows[0]]) for k in fields}
        return SimpleNamespace(name=name, **values)

    return (
        of(liquid, liquids, ("rho", "sigma", "eta"), get_liquid),
        of(grain, grains, ("d_grain", "rho_grain", "phi"), get_grain),
    )


def _usual_conditions(fit):
    """The campaign's most measured (liquid, bed, drop size) and its energy range; where
    each drop has its own size (no size repeats), the most measured liquid and bed at the
    median of their drops' sizes."""
    x, liquid, grain = impacts(fit)
    keys = list(zip(liquid, grain, np.round(x.D, 6)))
    liq, bed, D = max(sorted(set(keys)), key=keys.count)
    if keys.count((liq, bed, D)) == 1:
        pairs = list(zip(liquid, grain))
        liq, bed = max(sorted(set(pairs)), key=pairs.count)
        D = np.median(x.D[(liquid == liq) & (grain == bed)])
    return liq, bed, float(D), (float(x.E.min()), float(x.E.max()))


NEAR_D = 0.05  # measured drops within 5% of the drawn size are shown where sizes do not repeat


def _smooth(values, half=2):
    """A running mean over ``2 half + 1`` neighbouring energies (fewer at the ends), in
    logs: Monte Carlo quantiles of a band, freed of their jitter (the band itself is smooth
    in E, nearly a straight line over 5 of 60 points)."""
    logs = np.log(np.asarray(values, dtype=float))
    out = np.empty_like(logs)
    for i in range(logs.size):
        part = logs[max(0, i - half) : i + half + 1]
        out[i] = np.mean(part[np.isfinite(part)]) if np.isfinite(part).any() else np.nan
    return np.exp(out)


@in_own_settings
def prediction(fits, liquid=None, grain=None, D=None, E=None, *, level=0.94, weights=None):
    """D_c against E at one liquid, bed and drop size: each fit's predictive band of a new
    measurement (the constants' uncertainty and the scatter) and, for several fits, the
    stacked one (:func:`crater_infer.predict`), with the campaign's measurements there.

    ``fits``: one fit, a list or a dict name -> fit (of one campaign). By default the
    campaign's most measured liquid, bed and drop size, over its energies (``E``: the
    range, or the energies, in J).
    """
    import matplotlib.pyplot as plt

    from ..comparison.compare import named_fits
    from ..comparison.stacked import predict
    from ..inference.prediction import impacts_at

    fits = named_fits([fits] if hasattr(fits, "datatree") else fits)
    first = next(iter(fits.values()))
    usual = _usual_conditions(first)
    liquid, grain = liquid or usual[0], grain or usual[1]
    D = float(D if D is not None else usual[2])
    E = usual[3] if E is None else E
    E = np.geomspace(E[0] / 2, E[1] * 2, 60) if np.size(E) == 2 else np.asarray(E, float)
    liq, bed = _materials(first, liquid, grain)
    grid = impacts_at(liq, bed, D, E)
    fig, ax = plt.subplots(figsize=(7.5, 4.8), constrained_layout=True)
    k, e_unit = energy_unit(E)
    Ek = E * k
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    pct = f"{100 * level:g}%"
    for i, (name, f) in enumerate(fits.items()):
        s = f.predict(grid, level=level).summary  # draws as the precision needs
        c = cycle[i % len(cycle)]
        low, high = _smooth(s["Dc_low"]) * MM, _smooth(s["Dc_high"]) * MM
        ax.fill_between(Ek, low, high, color=c, alpha=0.25, lw=0)
        ax.plot(
            Ek, _smooth(s["Dc_median"]) * MM, color=c, lw=1.6, zorder=2,
            label=f"{name}: median, {pct} predictive",
        )  # fmt: skip
    title = f"prediction: {liquid} drop, D = {D * 1e3:.3g} mm, on {grain}"
    if len(fits) > 1:
        stacked = predict(fits, grid, weights=weights, level=level)
        s = stacked.summary
        w = ", ".join(f"{n} {v:.2f}" for n, v in stacked.weights.items())
        # dashed and on top: a law with all the weight shows through its stacked twin
        ax.plot(Ek, _smooth(s["Dc_low"]) * MM, color="k", lw=0.9, ls=":", zorder=3)
        ax.plot(Ek, _smooth(s["Dc_high"]) * MM, color="k", lw=0.9, ls=":", zorder=3)
        ax.plot(
            Ek, _smooth(s["Dc_median"]) * MM, color="k", lw=1.0, ls="--", zorder=3,
            label=f"stacked ({w}): median (dashed), {pct} (dotted)",
        )  # fmt: skip
    x, liquids, grains = impacts(first)
    if "Dc" in first.spec.observables:
        idx, y = observed(first, "Dc")
        here = (liquids[idx] == liquid) & (grains[idx] == grain)
        exact = np.isclose(x.D[idx], D, rtol=0.01)
        near = exact if (here & exact).sum() >= 2 else np.isclose(x.D[idx], D, rtol=NEAR_D)
        if (here & near).any():
            what = "measured" if near is exact else f"measured, D within {NEAR_D:.0%}"
            ax.scatter(
                x.E[idx][here & near] * k, y[here & near] * MM, s=16, color="k", zorder=4,
                label=what,
            )  # fmt: skip
    ax.set(
        xscale="log",
        yscale="log",
        xlabel=f"impact energy E [{e_unit}]",
        ylabel="crater diameter $D_c$ [mm]",
        title=title,
    )
    ax.title.set_fontsize(10)
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    tidy_log(ax)
    return fig
