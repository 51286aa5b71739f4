"""Figures of a fit, in the seed paper's forms, for any campaign and law.

Each function takes a fit (:func:`crater_infer.fit` or :func:`crater_infer.load_fit`) and
returns a matplotlib figure. Points are the campaign's measurements, one colour per liquid
and one marker per bed, the same in every figure of a campaign (:class:`Style`); lines are
posterior medians and bands the 94% equal-tailed posterior intervals of the law (the
constants' uncertainty, not the measurement scatter); axes are logarithmic where the paper's
are. matplotlib is imported on first use.
"""

import contextlib
import textwrap
import warnings
from dataclasses import dataclass

import numpy as np

from . import physics as ph

BAND = (0.03, 0.97)  # the posterior interval drawn as a band
CURVE_DRAWS = 200  # posterior draws a band is computed from
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")


@dataclass(frozen=True)
class Style:
    """One colour per liquid and one marker per bed, fixed by the campaign's names."""

    colours: dict
    markers: dict

    @classmethod
    def of(cls, fit) -> "Style":
        import matplotlib.pyplot as plt

        const = fit.datatree["constant_data"]
        liquids = sorted(set(const["impact_liquid"].values.astype(str)))
        grains = sorted(set(const["impact_grain"].values.astype(str)))
        cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        return cls(
            {n: cycle[i % len(cycle)] for i, n in enumerate(liquids)},
            {n: MARKERS[i % len(MARKERS)] for i, n in enumerate(grains)},
        )

    def legend(self, ax) -> None:
        """Legend beside the axes: colours for the liquids, markers (hollow) for the beds."""
        for name, colour in self.colours.items():
            ax.scatter([], [], color=colour, marker="o", label=name)
        for name, marker in self.markers.items():
            ax.scatter([], [], facecolors="none", edgecolors="k", marker=marker, label=name)
        ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.02, 1))


def _impacts(fit):
    """The campaign's impacts (constant_data) as arrays, and each impact's labels."""
    const = fit.datatree["constant_data"]
    x = ph.Impact(*(np.asarray(const[k].values, dtype=float) for k in ph.impact.FIELDS))
    return x, const["impact_liquid"].values.astype(str), const["impact_grain"].values.astype(str)


def _observed(fit, block):
    """(impact index, observed values) of one observation block."""
    dt = fit.datatree
    idx = np.asarray(dt["constant_data"][f"{block}_impact"].values, dtype=int)
    return idx, np.asarray(dt["observed_data"][block].values, dtype=float)


def _draws(fit, names, n=CURVE_DRAWS):
    """``n`` posterior draws (evenly spaced over all chains) of the named parameters."""
    post = fit.datatree["posterior"]
    flat = {k: np.asarray(post[k].values).reshape(-1) for k in names}
    pick = np.linspace(0, len(next(iter(flat.values()))) - 1, min(n, len(flat[names[0]])))
    return {k: v[pick.astype(int)] for k, v in flat.items()}


def law_curve(fit, config: ph.Impact, E):
    """(median, low, high) of D_c [m] over energies ``E`` for one configuration."""
    import jax

    law = ph.get_law(fit.spec.law)
    draws = _draws(fit, list(law.param_names))
    x = config._replace(E=np.asarray(E, dtype=float))

    log_dc = np.asarray(jax.vmap(law.log_dc, in_axes=(0, None))(draws, x))
    q = np.exp(np.quantile(log_dc, (0.5, *BAND), axis=0))
    return q[0], q[1], q[2]


def _configs(x, liquid, grain, rows):
    """The distinct (liquid, bed, drop size) configurations of the impacts ``rows``."""
    seen = {}
    for i in rows:
        seen.setdefault((liquid[i], grain[i], round(float(x.D[i]), 9)), []).append(i)
    return seen


def _per_liquid(fit, block, n_energies, band, ylabel, title, **title_kw):
    """One panel per liquid: the block's measurements against E, one marker per bed, and
    ``band(ax, config, E, colour)`` drawn for each (bed, drop size) configuration."""
    style = Style.of(fit)
    x, liquid, grain = _impacts(fit)
    idx, y = _observed(fit, block)
    names = sorted(set(liquid[idx]))
    fig, axes = _panels(len(names), 3, (3.6, 3.0))
    for ax, liq in zip(axes.flat, names):
        colour = style.colours[liq]
        mine = idx[liquid[idx] == liq]
        for rows in _configs(x, liquid, grain, mine).values():
            E = np.geomspace(x.E[rows].min(), x.E[rows].max(), n_energies)
            band(ax, ph.Impact(*(np.full(1, f[rows[0]]) for f in x)), E, colour)
        for bed in sorted(set(grain[mine])):
            keep = (liquid[idx] == liq) & (grain[idx] == bed)
            ax.scatter(
                x.E[idx][keep], y[keep], s=10, color=colour, marker=style.markers[bed], zorder=3
            )
        ax.set(xscale="log", yscale="log", title=liq)
        ax.title.set_fontsize(9)
        _tidy_log(ax)
    _label_panels(axes, len(names), "impact energy E [J]")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    fig.suptitle(title, **title_kw)
    style.legend(axes[0, -1])
    return fig


def crater_diameter(fit):
    """D_c against E with the fitted law and its band for each drop size and bed, one panel
    per liquid (the paper's Fig. 3A)."""

    def band(ax, config, E, colour):
        mid, lo, hi = law_curve(fit, config, E)
        ax.fill_between(E, lo, hi, color=colour, alpha=0.2, lw=0)
        ax.plot(E, mid, color=colour, lw=0.8)

    return _per_liquid(
        fit,
        "Dc",
        60,
        band,
        "crater diameter $D_c$ [m]",
        f"{fit.spec.law}: crater diameter against energy (band: 94% posterior)",
    )


def collapse(fit, ax=None):
    """Every D_c divided by the law's dependence on E, D and the materials, against E.

    The law's own collapse variable (the paper's Fig. 3B for S-H: D_c / ((ρg)^-β D^(1-4β)
    E^β) at the posterior median β): what remains is the prefactor, drawn with its band,
    so a law that describes the data puts every point on one flat line.
    """
    import matplotlib.pyplot as plt

    law = ph.get_law(fit.spec.law)
    style = Style.of(fit)
    x, liquid, grain = _impacts(fit)
    idx, Dc = _observed(fit, "Dc")
    draws = _draws(fit, list(law.param_names))
    median = {k: float(np.median(v)) for k, v in draws.items()}
    pre = law.prefactor
    unit = {**median, pre: 1.0} if pre else median
    shape = np.exp(np.asarray(law.log_dc(unit, x._replace(E=x.E))))[idx]
    y = Dc / shape
    fig, ax = _axes(ax, plt)
    for liq, bed in sorted(set(zip(liquid[idx], grain[idx]))):
        keep = (liquid[idx] == liq) & (grain[idx] == bed)
        ax.scatter(
            x.E[idx][keep], y[keep], s=12, color=style.colours[liq], marker=style.markers[bed]
        )
    level = draws[pre] if pre else np.ones(1)
    lo, mid, hi = np.quantile(level, (BAND[0], 0.5, BAND[1]))
    ax.axhspan(lo, hi, color="0.5", alpha=0.25, lw=0)
    ax.axhline(mid, color="0.2", lw=1)
    what = f"D_c / (law with {pre} = 1)" if pre else "D_c / law"
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="impact energy E [J]",
        ylabel=what,
        title=f"{fit.spec.law}: collapse (the band is {pre or 'the law'}'s posterior)",
    )
    style.legend(ax)
    _tidy_log(ax)
    return fig


def depth(fit, ax=None):
    """d_c against D_c with the fitted aspect ratio α and its band (the paper's Fig. 4)."""
    import matplotlib.pyplot as plt

    if "dc" not in fit.spec.blocks:
        raise ValueError("this fit has no crater depths (no dc observation block)")
    style = Style.of(fit)
    x, liquid, grain = _impacts(fit)
    idx_d, dc = _observed(fit, "dc")
    idx_D, Dc = _observed(fit, "Dc")
    where = {int(i): k for k, i in enumerate(idx_D)}
    both = [k for k, i in enumerate(idx_d) if int(i) in where]
    depth_rows = np.asarray(both, dtype=int)
    diam = Dc[[where[int(idx_d[k])] for k in both]]
    fig, ax = _axes(ax, plt)
    imp = idx_d[depth_rows]
    for liq, bed in sorted(set(zip(liquid[imp], grain[imp]))):
        keep = (liquid[imp] == liq) & (grain[imp] == bed)
        ax.scatter(
            diam[keep],
            dc[depth_rows][keep],
            s=12,
            color=style.colours[liq],
            marker=style.markers[bed],
            zorder=3,
        )
    alpha = _draws(fit, ["alpha"])["alpha"]
    lo, mid, hi = np.quantile(alpha, (BAND[0], 0.5, BAND[1]))
    D = np.geomspace(diam.min() / 1.2, diam.max() * 1.2, 50)
    ax.fill_between(D, lo * D, hi * D, color="0.5", alpha=0.3, lw=0)
    ax.plot(D, mid * D, color="0.2", lw=1, label=f"α = {mid:.3g} (94%: {lo:.3g} to {hi:.3g})")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="crater diameter $D_c$ [m]",
        ylabel="crater depth $d_c$ [m]",
        title="depth against diameter",
    )
    style.legend(ax)
    _tidy_log(ax)
    return fig


def _tidy_log(ax):
    """Readable log axes: on an axis spanning under two decades the 2s and 5s are labelled
    too, in plain numbers (0.002, 0.005, 0.01); wider ones keep powers of ten only."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if axis.get_scale() != "log":
            continue
        if hi / lo < 100:
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
            axis.set_minor_formatter(plain)
            axis.set_major_formatter(plain)
        else:
            axis.set_minor_formatter(NullFormatter())


def _panels(n, most_columns, size):
    """A grid of ``n`` panels with shared log axes, at most ``most_columns`` wide."""
    import matplotlib.pyplot as plt

    cols = min(most_columns, n)
    rows = -(-n // cols)
    return plt.subplots(
        rows,
        cols,
        figsize=(size[0] * cols + 1.8, size[1] * rows + 0.6),
        sharex=True,
        sharey=True,
        squeeze=False,
        constrained_layout=True,
    )


def _label_panels(axes, n, xlabel):
    """x labels on the bottom row; the spare panels of the grid hidden."""
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)


def _axes(ax, plt):
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
        return fig, ax
    return ax.figure, ax


def phase_diagram(fit):
    """E* against drop size per liquid, one panel per bed, with its posterior band; the
    campaign's morphology labels as points, filled below E* (ring, pellet) and hollow above
    (asymmetric, splash) (the paper's Fig. 6)."""
    import jax

    if "morphology" not in fit.spec.blocks and "Estar" not in fit.spec.blocks:
        raise ValueError("this fit has no morphology labels or measured E* (no E* to draw)")
    law = ph.get_law(fit.spec.law)
    style = Style.of(fit)
    x, liquid, grain = _impacts(fit)
    names = [*law.param_names, "A", "phi_c"]
    draws = _draws(fit, names, n=100)
    beds = sorted(set(grain))

    def one(p, config):
        q = {k: p[k] for k in law.param_names}
        return ph.jamming_energy(law, q, config, p["A"], p["phi_c"]).E_star

    e_star_of = jax.jit(jax.vmap(one, in_axes=(0, None)))  # one program for every curve
    fig, axes = _panels(len(beds), 4, (3.4, 3.0))
    for ax, bed in zip(axes.flat, beds):
        for liq in sorted(set(liquid[grain == bed])):
            rows = np.flatnonzero((liquid == liq) & (grain == bed))
            i = rows[0]
            D = np.geomspace(x.D[rows].min() / 1.3, x.D[rows].max() * 1.3, 25)
            config = ph.Impact(None, D, *(np.full(D.size, f[i]) for f in x[2:]))
            E_star = np.asarray(e_star_of(draws, config))
            lo, mid, hi = np.quantile(E_star, (BAND[0], 0.5, BAND[1]), axis=0)
            colour = style.colours[liq]
            ax.fill_between(D * 1e3, lo, hi, color=colour, alpha=0.25, lw=0)
            ax.plot(D * 1e3, mid, color=colour, lw=1)
        if "morphology" in fit.spec.blocks:
            idx, above = _observed(fit, "morphology")
            for liq in sorted(set(liquid[idx][grain[idx] == bed])):
                for up in (False, True):
                    keep = (grain[idx] == bed) & (liquid[idx] == liq) & ((above > 0.5) == up)
                    colour = style.colours[liq]
                    ax.scatter(
                        x.D[idx][keep] * 1e3,
                        x.E[idx][keep],
                        s=14,
                        marker=style.markers[bed],
                        facecolors="none" if up else colour,
                        edgecolors=colour,
                        zorder=3,
                    )
        ax.set(xscale="log", yscale="log", title=bed)
        ax.title.set_fontsize(9)
        _tidy_log(ax)
    _label_panels(axes, len(beds), "drop diameter D [mm]")
    for ax in axes[:, 0]:
        ax.set_ylabel("E* [J]")
    fig.suptitle(
        f"{fit.spec.law}: jamming transition energy E* (band: 94% posterior); impacts filled"
        " below E* (ring, pellet), hollow above (asymmetric, splash)",
        fontsize=9,
    )
    style.legend(axes[0, -1])
    return fig


def comparison(result):
    """elpd_loo of each model with its standard error, the difference to the best with its
    error, and the stacking weights (a :class:`crater_infer.Comparison`)."""
    import matplotlib.pyplot as plt

    models = [m for m in result.models if m.get("elpd_loo") is not None]
    names = [m["model"] for m in models]
    y = np.arange(len(models))[::-1]
    fig, (ax, wx) = plt.subplots(
        1,
        2,
        figsize=(8, 0.6 * len(models) + 1.6),
        sharey=True,
        gridspec_kw={"width_ratios": (3, 1)},
        constrained_layout=True,
    )
    best = models[0]["elpd_loo"]
    diff = np.array([m["elpd_loo"] - best for m in models])
    dse = np.array([m.get("dse") or 0.0 for m in models])
    se = np.array([m["se"] for m in models])
    ax.errorbar(diff, y, xerr=se, fmt="o", color="0.6", capsize=0, label="elpd_loo ± se")
    ax.errorbar(
        diff,
        y - 0.15,
        xerr=dse,
        fmt="s",
        color="k",
        ms=4,
        capsize=3,
        label="difference to the best ± its se",
    )
    ax.axvline(0, color="0.3", lw=0.8, ls=":")
    ax.set(yticks=y, yticklabels=names, xlabel=f"elpd_loo - elpd_loo({names[0]}) [nats]")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=2, frameon=False)
    weights = [m.get("weight") or 0.0 for m in models]
    wx.barh(y, weights, color="0.5")
    wx.set(xlim=(0, 1), xlabel="stacking weight")
    fig.suptitle(textwrap.fill(result.verdict, 110), fontsize=8)
    return fig


def elpd_by_group(result):
    """Where each law wins: every model's elpd_loo minus the best model's, summed over the
    observations of each liquid and of each bed, with the standard error of the difference
    (a :class:`crater_infer.Comparison`). Right of zero, that model predicts the group better."""
    import matplotlib.pyplot as plt

    rivals = [m for m in result.models[1:] if m.get("by_liquid")]
    if not rivals:
        raise ValueError("a comparison of at least two models, with per-group differences")
    keys = [k for k in ("liquid", "grain") if f"by_{k}" in rivals[0]]
    groups = {k: sorted(rivals[0][f"by_{k}"]) for k in keys}
    height = 0.32 * max(len(g) for g in groups.values()) * max(1, len(rivals) / 2) + 1.8
    fig, axes = plt.subplots(
        1, len(keys), figsize=(5 * len(keys) + 1, height), squeeze=False, constrained_layout=True
    )
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"][::-1]  # not the liquids' colours
    offsets = np.linspace(0.15, -0.15, len(rivals)) if len(rivals) > 1 else [0.0]
    for ax, key in zip(axes[0], keys):
        y = np.arange(len(groups[key]))[::-1]
        for i, m in enumerate(rivals):
            part = m[f"by_{key}"]
            diff = np.array([part[g]["elpd_diff"] for g in groups[key]])
            dse = np.array([part[g]["dse"] for g in groups[key]])
            ax.errorbar(
                diff,
                y + offsets[i],
                xerr=dse,
                fmt="o",
                ms=4,
                capsize=2,
                color=cycle[i % len(cycle)],
                label=m["model"],
            )
        ax.axvline(0, color="0.3", lw=0.8, ls=":")
        for edge in y[:-1] - 0.5:  # a rule between groups
            ax.axhline(edge, color="0.9", lw=0.6, zorder=0)
        ax.set(
            yticks=y,
            yticklabels=groups[key],
            ylim=(-0.5, len(y) - 0.5),
            xlabel=f"elpd_loo - elpd_loo({result.best}) [nats]",
            title=f"per {'bed' if key == 'grain' else key}",
        )
        ax.margins(x=0.08)
    axes[0, -1].legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1))
    fig.suptitle(
        f"Each model against {result.best}, group by group (right of 0: that model predicts "
        "the group better)",
        fontsize=9,
    )
    return fig


def residue(fit):
    """Residue diameter D_g against E below E*, with the marble model's band for each drop
    size and bed and the median E* marked, one panel per liquid (the paper's Fig. 5)."""
    import jax

    if "Dg" not in fit.spec.blocks:
        raise ValueError("this fit has no residue diameters (no Dg observation block)")
    law = ph.get_law(fit.spec.law)
    # E* is marked where the fit learned it (morphology labels or measured E*)
    with_estar = all(n in fit.datatree["posterior"] for n in ("A", "phi_c"))
    jam = ("A", "phi_c") if with_estar else ()
    names = list(dict.fromkeys([*law.param_names, "C1", "C2", *jam]))
    draws = _draws(fit, names, n=100)
    width = fit.spec.width

    def one(p, config, E):
        x = config._replace(E=E)
        log_dg = ph.residue.log_residue_diameter_from_log(
            x.D, law.log_dc(p, x), x.d_grain, x.rho, x.rho_grain, x.sigma, p["C1"], p["C2"], width
        )
        if not with_estar:
            return jax.numpy.exp(log_dg), jax.numpy.nan
        q = {k: p[k] for k in law.param_names}
        e_star = ph.jamming_energy(law, q, config, p["A"], p["phi_c"]).E_star[0]
        return jax.numpy.exp(log_dg), e_star

    # one compiled program for every configuration (the same shapes), not an eager E* solve
    curves_of = jax.jit(jax.vmap(one, in_axes=(0, None, None)))

    def band(ax, config, E, colour):
        curves, e_star = (np.asarray(a) for a in curves_of(draws, config, E))
        lo, mid, hi = np.quantile(curves, (BAND[0], 0.5, BAND[1]), axis=0)
        ax.fill_between(E, lo, hi, color=colour, alpha=0.2, lw=0)
        ax.plot(E, mid, color=colour, lw=0.8)
        if with_estar:
            ax.axvline(float(np.median(e_star)), color=colour, lw=0.6, ls=":")

    return _per_liquid(
        fit,
        "Dg",
        40,
        band,
        "residue diameter $D_g$ [m]",
        f"{fit.spec.law}: residue below E* (band: 94% posterior"
        + ("; dotted: median E*)" if with_estar else ")"),
        fontsize=9,
    )


INPUTS = (  # (field, label, scale, factor to the unit of the label)
    ("E", "E [J]", "log", 1.0),
    ("D", "D [mm]", "linear", 1e3),
    ("eta", "η [Pa s]", "log", 1.0),
    ("sigma", "σ [N/m]", "linear", 1.0),
    ("d_grain", "$d_g$ [µm]", "log", 1e6),
)


def residuals(fit):
    """Each observable's residuals, ln(observed) minus the mean of ln(posterior predictive),
    against every input (E, D, η, σ, d_grain): where a law fails shows up here first."""
    import matplotlib.pyplot as plt

    blocks = [b for b in fit.spec.blocks if b in ("Dc", "dc", "Dg")]
    style = Style.of(fit)
    x, liquid, grain = _impacts(fit)
    dt = fit.datatree
    fig, axes = plt.subplots(
        len(blocks),
        len(INPUTS),
        figsize=(2.6 * len(INPUTS) + 1.8, 2.2 * len(blocks) + 0.6),
        sharey="row",
        squeeze=False,
        constrained_layout=True,
    )
    for row, b in zip(axes, blocks):
        idx, y = _observed(fit, b)
        pp = np.log(np.asarray(dt["posterior_predictive"][b].values, dtype=float))
        r = np.log(y) - pp.reshape(-1, y.size).mean(0)
        for ax, (name, label, scale, factor) in zip(row, INPUTS):
            v = getattr(x, name)[idx] * factor
            for liq, bed in sorted(set(zip(liquid[idx], grain[idx]))):
                keep = (liquid[idx] == liq) & (grain[idx] == bed)
                ax.scatter(
                    v[keep], r[keep], s=6, color=style.colours[liq], marker=style.markers[bed]
                )
            ax.axhline(0, color="0.3", lw=0.8)
            ax.set_xscale(scale)
            if scale == "linear":
                from matplotlib.ticker import MaxNLocator

                ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.set_xlabel(label)
            _tidy_log(ax)
        row[0].set_ylabel(f"ln {b} residual")
    fig.suptitle(f"{fit.spec.law}: residuals against the inputs", fontsize=9)
    style.legend(axes[0, -1])
    return fig


CONTINUOUS = ("Dc", "dc", "Dg", "Estar")  # the blocks checked as distributions (in logs)


@contextlib.contextmanager
def _quiet_arviz():
    """ArviZ's own deprecation notices (of pandas and xarray calls inside it) are not the
    user's to act on: silenced while it draws."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=FutureWarning, module="arviz_(plots|stats)")
        yield


def _log_predictive(fit, group):
    """A DataTree of ln(predictive draws) and ln(observations) of the continuous blocks."""
    import arviz as az

    dt = fit.datatree
    blocks = [b for b in fit.spec.blocks if b in CONTINUOUS]
    pred = {b: np.log(np.asarray(dt[group][b].values, dtype=float)) for b in blocks}
    obs = {b: np.log(np.asarray(dt["observed_data"][b].values, dtype=float)) for b in blocks}
    dims = {b: [f"{b}_obs"] for b in blocks}
    return az.from_dict({group: pred, "observed_data": obs}, dims=dims), blocks


def predictive(fit, group="posterior_predictive", num_samples=50):
    """Predictive check of each measured size (ln D_c, ln d_c, ln D_g, ln E*, natural logs
    of SI values): the distribution of the observations (black) against ``num_samples``
    predictive replicates (ArviZ's ``plot_ppc_dist``); ``group="prior_predictive"`` for the
    prior predictive check."""
    import arviz_plots as azp

    dt, blocks = _log_predictive(fit, group)
    if not blocks:
        raise ValueError("this fit measured no sizes (only morphology labels)")
    with _quiet_arviz():
        pc = azp.plot_ppc_dist(
            dt, var_names=blocks, group=group, num_samples=num_samples, backend="matplotlib"
        )
    fig = pc.get_viz("figure")
    units = "ln of metres" + (", E* of joules" if "Estar" in blocks else "")
    fig.suptitle(
        f"{fit.spec.law}: {group.replace('_', ' ')} check ({units}); black: the campaign, "
        f"blue: {num_samples} replicates",
        fontsize=9,
        y=1.04,  # above the panels' titles (ArviZ's figure has no constrained layout)
    )
    return fig


def morphology_check(fit, group="posterior_predictive"):
    """The fraction of labelled impacts above E*, overall and on each bed: its predictive
    94% interval and median (grey) against the campaign's fraction (black)."""
    import matplotlib.pyplot as plt

    if "morphology" not in fit.spec.blocks:
        raise ValueError("this fit has no morphology labels")
    dt = fit.datatree
    _, _, grain = _impacts(fit)
    idx, above = _observed(fit, "morphology")
    pred = np.asarray(dt[group]["morphology"].values, dtype=float).reshape(-1, above.size)
    parts = [("all", np.ones(above.size, dtype=bool))]
    parts += [(bed, grain[idx] == bed) for bed in sorted(set(grain[idx]))]
    fig, ax = plt.subplots(figsize=(6.5, 0.4 * len(parts) + 1.2), constrained_layout=True)
    y = np.arange(len(parts))[::-1]
    for row, (_, keep) in zip(y, parts):
        lo, mid, hi = np.quantile(pred[:, keep].mean(1), (BAND[0], 0.5, BAND[1]))
        ax.plot([lo, hi], [row, row], color="0.6", lw=5, solid_capstyle="butt")
        ax.plot([mid], [row], "|", color="0.3", ms=12)
        ax.plot([above[keep].mean()], [row], "o", color="k", ms=5)
    ax.set(
        yticks=y,
        yticklabels=[f"{n} ({int(k.sum())})" for n, k in parts],
        xlim=(0, 1),
        xlabel="fraction of labelled impacts above E* (asymmetric or splash)",
        title=f"{fit.spec.law}: {group.replace('_', ' ')} (grey, 94%) and campaign (black)",
    )
    ax.title.set_fontsize(9)
    return fig


def loo_pit(fit):
    """LOO-PIT of each measured size with its simultaneous envelope (ArviZ's
    ``plot_loo_pit``): uniform where the law's predictive distributions are calibrated."""
    import arviz_plots as azp

    blocks = [b for b in fit.spec.blocks if b in CONTINUOUS]
    with _quiet_arviz():
        pc = azp.plot_loo_pit(fit.datatree, var_names=blocks, backend="matplotlib")
    return pc.get_viz("figure")


def pair(fit, var_names=None):
    """Pairwise posterior draws of the constants (ArviZ's ``plot_pair``), e.g. how A and
    φc trade off; by default the law's constants, then A, φc, α, C1, C2 (six at most)."""
    import arviz_plots as azp

    if var_names is None:  # the law's constants and the jamming pair (at most 6 in all)
        posterior = fit.datatree["posterior"]
        extra = [n for n in ("A", "phi_c", "alpha", "C1", "C2") if n in posterior]
        var_names = [*ph.get_law(fit.spec.law).param_names, *extra][:6]
    with _quiet_arviz():
        pc = azp.plot_pair(fit.datatree, var_names=list(var_names), backend="matplotlib")
    return pc.get_viz("figure")


def pareto_k(fit):
    """PSIS-LOO's Pareto k of every observation, observable by observable, with the
    threshold above which ``compare`` refits exactly (the joint LOO of all observables)."""
    import matplotlib.pyplot as plt

    from .comparison.loo import MAX_REFITS, joint_log_likelihood, psis_loo

    blocks = list(fit.spec.blocks)
    ll = {b: np.asarray(fit.datatree["log_likelihood"][b].values) for b in blocks}
    loo, _, k = psis_loo(joint_log_likelihood(ll, blocks))
    fig, ax = plt.subplots(figsize=(8, 3.2), constrained_layout=True)
    start = 0
    for b in blocks:
        n = ll[b].shape[-1]
        ax.scatter(np.arange(start, start + n), k[start : start + n], s=8, label=f"{b} ({n})")
        start += n
    good = float(loo.good_k)
    ax.axhline(good, color="0.3", lw=0.8, ls="--")
    ax.text(
        0,
        good,
        f" k = {good:.2f}: compare refits the highest ({MAX_REFITS} at most)",
        va="bottom",
        fontsize=7,
    )
    ax.set(
        xlabel="observation (by observable)",
        ylabel="Pareto k",
        title=f"{fit.spec.law}: PSIS-LOO Pareto k ({int((k > good).sum())} above {good:.2f})",
    )
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1))
    return fig


def _materials(fit, liquid, grain):
    """The liquid and bed of that name with the properties the fit's campaign gave them
    (its own materials included), else the registry's."""
    from types import SimpleNamespace

    from .campaign import get_grain, get_liquid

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
    """The campaign's most measured (liquid, bed, drop size) and its energy range."""
    x, liquid, grain = _impacts(fit)
    keys = list(zip(liquid, grain, np.round(x.D, 6)))
    liq, bed, D = max(set(keys), key=keys.count)
    return liq, bed, float(D), (float(x.E.min()), float(x.E.max()))


def prediction(fits, liquid=None, grain=None, D=None, E=None, *, level=0.94, weights=None):
    """D_c against E at one liquid, bed and drop size: each fit's predictive band of a new
    measurement (the constants' uncertainty and the scatter) and, for several fits, the
    stacked one (:func:`crater_infer.predict`), with the campaign's measurements there.

    ``fits``: one fit, a list or a dict name -> fit (of one campaign). By default the
    campaign's most measured liquid, bed and drop size, over its energies (``E``: the
    range, or the energies, in J).
    """
    import matplotlib.pyplot as plt

    from .comparison.compare import named_fits
    from .comparison.stacked import predict
    from .inference.prediction import DRAWS, impacts_at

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
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    pct = f"{100 * level:g}%"
    for i, (name, f) in enumerate(fits.items()):
        s = f.predict(grid, level=level, draws=DRAWS).summary  # the stacked pass's shape
        c = cycle[i % len(cycle)]
        ax.fill_between(E, s["Dc_low"], s["Dc_high"], color=c, alpha=0.18, lw=0)
        ax.plot(E, s["Dc_median"], color=c, lw=1, label=f"{name}: median, {pct} predictive")
    title = f"prediction: {liquid} drop, D = {D * 1e3:.3g} mm, on {grain}"
    if len(fits) > 1:
        stacked = predict(fits, grid, weights=weights, level=level, draws=DRAWS)
        s = stacked.summary
        w = ", ".join(f"{n} {v:.2f}" for n, v in stacked.weights.items())
        ax.plot(E, s["Dc_low"], color="k", lw=1, ls="--", label=f"stacked ({w})")
        ax.plot(E, s["Dc_high"], color="k", lw=1, ls="--")
        ax.plot(E, s["Dc_median"], color="k", lw=1.2)
    x, liquids, grains = _impacts(first)
    if "Dc" in first.spec.blocks:
        idx, y = _observed(first, "Dc")
        here = (liquids[idx] == liquid) & (grains[idx] == grain)
        here &= np.isclose(x.D[idx], D, rtol=0.01)
        if here.any():
            ax.scatter(x.E[idx][here], y[here], s=12, color="k", zorder=3, label="measured")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="impact energy E [J]",
        ylabel="crater diameter $D_c$ [m]",
        title=title,
    )
    ax.title.set_fontsize(10)
    ax.legend(fontsize=7, frameon=False, loc="upper left")
    _tidy_log(ax)
    return fig


def sensitivity(fit, var_names=None):
    """How each constant's posterior moves when the prior (left) or the likelihood (right)
    is power-scaled by 0.8 and 1.25 (ArviZ's ``plot_psense_dist``, Kallioinen et al.
    2024): curves that part show a posterior the prior (or the data) moves. By default the
    constants the sensitivity check flagged, else the law's and A, φc (six at most)."""
    import arviz_plots as azp
    import xarray as xr

    dt = fit.datatree
    if "log_prior" not in dt.children:
        raise ValueError("this fit has no log prior (fitted before version 0.2): refit it")
    found = fit.diagnostics.get("sensitivity", {})
    if var_names is None:
        flagged = [n for n, s in found.items() if s["diagnosis"] != "ok"]
        usual = [*ph.get_law(fit.spec.law).param_names, "A", "phi_c"]
        var_names = list(dict.fromkeys(flagged + usual))
    names = [n for n in var_names if n in dt["log_prior"].data_vars][:6]
    # ArviZ names a dimension of its own "alpha" (the power): the constant alpha is renamed
    renamed = {n: f"{n} " for n in names if n == "alpha"}
    small = xr.DataTree.from_dict(
        {
            "posterior": dt.posterior.to_dataset()[names].rename(renamed),
            "log_prior": dt["log_prior"].to_dataset()[names].rename(renamed),
            "log_likelihood": dt["log_likelihood"].to_dataset(),
        }
    )
    with _quiet_arviz(), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # PSIS's k notices: a diagnostic
        pc = azp.plot_psense_dist(
            small,
            var_names=[renamed.get(n, n) for n in names],
            backend="matplotlib",
            figure_kwargs={"figsize": (9, 1.9 * len(names) + 0.8)},
        )
    fig = pc.get_viz("figure")
    fig.subplots_adjust(hspace=1.0)  # ArviZ's two-line titles clear the ticks above
    fig.suptitle(
        f"{fit.spec.law}: prior and likelihood sensitivity (power-scaled by 0.8, 1, 1.25)",
        fontsize=9,
        y=1.02,
    )
    return fig
