"""The figures of a simulation-based calibration: rank ECDFs in their simultaneous bands,
and the coverage of the central intervals."""

import numpy as np

from .grid import label_panels, panels
from .style import in_own_settings


@in_own_settings
def calibration(result) -> dict:
    """A calibration's figures (:func:`crater_infer.workflows.calibrate.calibrate`): the
    rank ECDF differences with their simultaneous bands and the coverage of the
    central intervals against their nominal levels.

    The band is ``arviz_stats.ecdf_utils.ecdf_pit``'s envelope (Säilynoja et al. 2022), the
    one the verdict uses; ArviZ's ``plot_ecdf_pit(method="envelope")`` would draw it, but
    fails in arviz_plots 1.x (it passes an array where NumPy wants a count).
    """
    import matplotlib.pyplot as plt

    ds = result.dataset
    names = [str(p) for p in ds.parameter.values]
    s = result.summary
    ecdf, axes = panels(len(names), 4, (3.2, 2.6), sharex=False, margin=(0, 0))
    for ax, p in zip(axes.flat, names):
        x, f, lo, hi = result.bands[p]
        ok = s["parameters"][p]["passed"]
        ax.fill_between(x, lo - x, hi - x, step="post", color="0.85", lw=0)
        ax.step(x, f - x, where="post", color="C0" if ok else "C3", lw=1)
        ax.axhline(0, color="0.4", lw=0.6)
        ax.set_title(f"{p}: {'pass' if ok else 'FAIL'}", fontsize=9)
    label_panels(axes, len(names), "PIT of the rank", "ECDF - uniform")
    ecdf.suptitle(
        f"SBC of {s['model']} ({s['method']}), {s['n_ok']} simulations: rank ECDF minus uniform "
        f"in its {100 * s['envelope']:.2f}% simultaneous band (all pass at "
        f"{100 * s['family_level']:.0f}%)",
        fontsize=9,
    )
    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    n = ds.sizes["sim"]
    levels = np.asarray(ds.level.values, dtype=float)
    se = np.sqrt(levels * (1 - levels) / n)
    ax.fill_between(levels, levels - 2 * se, levels + 2 * se, color="0.85", label="nominal ± 2 se")
    ax.plot(levels, levels, color="0.4", lw=0.8)
    for p in names:
        ax.plot(levels, ds.covered.sel(parameter=p).mean("sim").values, "o-", ms=3, lw=0.8, label=p)
    ax.set(
        xlabel="nominal level of the central posterior interval",
        ylabel="share of simulations whose truth it holds",
        title=f"coverage over {n} simulations",
    )
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1))
    return {"ecdf": ecdf, "coverage": fig}
