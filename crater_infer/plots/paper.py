"""The seed paper's figures for any campaign and law: D_c against E (Fig. 3A), the collapse
D_c/D against Π (Fig. 3B), the depth (Fig. 4), the residue (Fig. 5) and the phase diagram
(Fig. 6). Lengths are in mm, energies in µJ, mJ or J as the campaign's range asks."""

import numpy as np

from .. import physics as ph
from .grid import finish, label_panels, panels
from .style import (
    BAND,
    BED_COLOUR,
    MM,
    Style,
    energy_unit,
    figure_axes,
    impacts,
    in_own_settings,
    limits_once,
    observed,
    posterior_draws,
    tidy_log,
)


def law_draws(fit, config: ph.Impact, E):
    """ln D_c [ln m] of posterior draws (rows) over energies ``E`` [J] (columns) for one
    configuration."""
    from ..inference.curves import law_curves

    law = ph.get_law(fit.spec.law)
    draws = posterior_draws(fit, list(law.param_names))
    x = config._replace(E=np.asarray(E, dtype=float))
    return law_curves(law, draws, x, ("Dc",))["Dc"]


def law_curve(fit, config: ph.Impact, E):
    """(median, low, high) of D_c [m] over energies ``E`` [J] for one configuration."""
    q = np.exp(np.quantile(law_draws(fit, config, E), (0.5, *BAND), axis=0))
    return q[0], q[1], q[2]


Z94 = 1.8807936081512509  # the standard normal's 97th percentile: a central 94% interval


def scatter_band(fit, block, log_draws):
    """(low, high) of a new measurement's 94% interval from the law's draws ``log_draws``
    (ln values, draws by points) and the fitted scatter ``sigma_<block>`` (normal in logs);
    None where the fit has no such scatter."""
    name = f"sigma_{block}"
    if name not in fit.datatree["posterior"]:
        return None
    sigma = posterior_draws(fit, [name])[name]
    sd = np.sqrt(log_draws.var(0) + np.mean(sigma**2))
    mean = log_draws.mean(0)
    return np.exp(mean - Z94 * sd), np.exp(mean + Z94 * sd)


MAX_SIZES = 4  # distinct drop sizes of a liquid on a bed drawn one curve each
MAX_CURVES = 6  # curves in one panel; a liquid with more gets a panel per bed
LINESTYLES = ("-", "--", "-.", (0, (6, 2, 1, 2, 1, 2)))  # a panel's curves, in turn
# (dotted is kept for a residue curve above its E*)


GAP, NOMINAL = 0.08, 0.15  # a step of 8% between sorted drop sizes starts a new size;
# sizes whose medians are within 15% are then one nominal size (one needle: its drops,
# measured 3% apart, can leave an 8% gap at a tail; needles differ by 20% or more)


def nominal_sizes(D) -> list[np.ndarray]:
    """The indices of ``D`` grouped by nominal drop size (a lab measures each drop of a
    needle's nominal size a little differently): sorted, a step of more than ``GAP`` starts
    a new group, and neighbouring groups whose medians are within ``NOMINAL`` merge,
    closest first."""
    D = np.asarray(D, dtype=float)
    order = np.argsort(D, kind="stable")
    cuts = [j for j in range(1, order.size) if D[order[j]] > D[order[j - 1]] * (1 + GAP)]
    groups = np.split(order, cuts)
    while len(groups) > 1:
        medians = [float(np.median(D[g])) for g in groups]
        ratios = [hi / lo for lo, hi in zip(medians, medians[1:])]
        k = int(np.argmin(ratios))
        if ratios[k] >= 1 + NOMINAL:
            break
        groups[k : k + 2] = [np.concatenate(groups[k : k + 2])]
    return groups


def _curves(x, liquid, grain, rows):
    """(impacts, drop size, label) of each curve to draw for the impacts ``rows``: one per
    nominal drop size of each (liquid, bed), at that size's median, over its energies
    (sizes within ``NOMINAL`` are one size, as a lab measuring each drop of
    one needle has them); where a liquid on a bed has more than ``MAX_SIZES`` sizes, one
    at their median over all its energies; a size met at one energy only is drawn over its
    liquid and bed's energies."""
    pairs: dict = {}
    for i in rows:
        pairs.setdefault((liquid[i], grain[i]), []).append(i)
    out = []
    for (_, bed), pair in pairs.items():
        pair = np.asarray(pair)
        sizes = [pair[g] for g in nominal_sizes(x.D[pair])]
        if len(sizes) > MAX_SIZES:
            D = float(np.median(x.D[pair]))
            out.append((pair, D, f"{bed}, D {D * MM:.2g} mm (median of all)"))
            continue
        for same in sizes:
            D = float(np.median(x.D[same]))
            rows_ = same if np.ptp(x.E[same]) > 0 else pair
            spread = np.ptp(x.D[same]) > 0
            label = f"{bed}, D {'~' if spread else ''}{D * MM:.2g} mm"
            out.append((rows_, D, label))
    return out


def _split(x, names, other, rows, most, count):
    """Panels (title, impacts) of ``rows``, one per value of ``names``; where any value's
    ``count(rows)`` exceeds ``most``, every value is split into one panel per value of
    ``other`` (one faceting for every panel of a figure)."""
    values = sorted(set(names[rows]))
    mine = {name: rows[names[rows] == name] for name in values}
    if all(count(m) <= most for m in mine.values()):
        return [(name, mine[name]) for name in values]
    out = []
    for name in values:
        for o in sorted(set(other[mine[name]])):
            out.append((f"{name}, {o}", mine[name][other[mine[name]] == o]))
    return out


def _config(x, rows, D):
    """The configuration (materials) of impact ``rows[0]`` with drop size ``D``, no E."""
    return ph.Impact(*(np.full(1, f[rows[0]]) for f in x))._replace(D=np.full(1, D))


def _curve_handle(colour, marker, ls, label):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=colour, ls=ls, marker=marker, ms=4, lw=1.2, label=label)


def _per_liquid(fit, block, n_energies, band, ylabel, title, extra=()):
    """One panel per liquid (per liquid and bed where a liquid has more than
    ``MAX_CURVES`` curves): the block's measurements [mm] against E, one marker per bed,
    and ``band(ax, config, E, colour, ls)`` drawn for each curve of :func:`_curves`, each
    named in the panel's legend (its bed's marker, its drop size)."""
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    idx, y = observed(fit, block)
    k, e_unit = energy_unit(x.E)
    groups = _split(x, liquid, grain, idx, MAX_CURVES, lambda r: len(_curves(x, liquid, grain, r)))
    fig, axes = panels(len(groups), 3, (3.8, 3.2), fixed=True)
    with limits_once(axes.flat):
        for ax, (name, mine) in zip(axes.flat, groups):
            liq = liquid[mine[0]]
            colour = style.colours[liq]
            handles = []
            # every curve of a panel over the panel's energies, each in its own line style
            lo, hi = x.E[mine].min(), x.E[mine].max()
            if hi <= lo * 1.5:  # a panel of one energy: its curves over a factor 2 about it
                lo, hi = lo / 2, hi * 2
            E = np.geomspace(lo, hi, n_energies)
            for j, (rows, D, label) in enumerate(_curves(x, liquid, grain, mine)):
                bed = grain[rows[0]]
                ls = LINESTYLES[j % len(LINESTYLES)]
                band(ax, _config(x, rows, D), E, colour, ls)
                handles.append(_curve_handle(colour, style.markers[bed], ls, label))
            keep = np.isin(idx, mine)
            style.scatter(ax, x.E[idx][keep] * k, y[keep] * MM, liquid[idx][keep], grain[idx][keep])
            ax.set(xscale="log", yscale="log", title=name)
            ax.title.set_fontsize(9)
            ax.legend(handles=handles, fontsize=6.5, frameon=False, loc="upper left")
    for ax in axes.flat[: len(groups)]:
        tidy_log(ax)
    label_panels(axes, len(groups), f"impact energy E [{e_unit}]")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    finish(fig, title=title)
    style.legend(fig, extra)
    return fig


def _band_handle(label, alpha=0.35):
    from matplotlib.patches import Patch

    return Patch(facecolor=BED_COLOUR, alpha=alpha, label=label)


BANDS = [  # what the two bands of a curve are
    _band_handle("94% posterior band of the law"),
    _band_handle("94% of new measurements (law and fitted scatter)", alpha=0.12),
]


@in_own_settings
def crater_diameter(fit):
    """D_c [mm] against E with the fitted law's median and 94% posterior band for each
    liquid, bed and drop size, one panel per liquid (the paper's Fig. 3A)."""
    x, *_ = impacts(fit)
    k, _ = energy_unit(x.E)

    def band(ax, config, E, colour, ls):
        log_Dc = law_draws(fit, config, E)
        mid, lo, hi = np.exp(np.quantile(log_Dc, (0.5, *BAND), axis=0)) * MM
        spread = scatter_band(fit, "Dc", log_Dc)
        if spread is not None:
            ax.fill_between(
                E * k, *(b * MM for b in spread), color=colour, alpha=0.12, lw=0, gid="scatter"
            )
        ax.fill_between(E * k, lo, hi, color=colour, alpha=0.35, lw=0, gid="law")
        ax.plot(E * k, mid, color=colour, lw=1.2, ls=ls)

    return _per_liquid(
        fit,
        "Dc",
        60,
        band,
        "crater diameter $D_c$ [mm]",
        f"{fit.spec.law}: crater diameter against impact energy",
        extra=BANDS,
    )


@in_own_settings
def collapse(fit, ax=None):
    """D_c/D against Π = E/(ρ g D⁴) on log-log axes (the paper's Fig. 3B): a law of the
    form D_c = C D Π^β (S-H) puts every impact on one line of slope β, drawn with its 94%
    posterior band; any other law is drawn per liquid, bed and drop size, so what does
    not collapse shows."""
    import matplotlib.pyplot as plt

    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    idx, Dc = observed(fit, "Dc")
    pi = np.asarray(ph.pi_group(x.E, x.D, x.rho))
    fig, ax = figure_axes(ax, plt)
    style.scatter(ax, pi[idx], Dc / x.D[idx], liquid[idx], grain[idx])
    grid = np.geomspace(pi[idx].min(), pi[idx].max(), 60)
    curves = []
    for rows, D, _ in _curves(x, liquid, grain, idx):
        config = _config(x, rows, D)
        E = grid * config.rho[0] * ph.G * D**4
        log_y = law_draws(fit, config, E) - np.log(D)  # ln(D_c/D) of each draw
        curves.append((rows, np.exp(np.quantile(log_y, (0.5, *BAND), axis=0)), log_y))
    one = all(np.allclose(c[1], curves[0][1], rtol=1e-6) for c in curves)
    extra = []
    if one:  # the law collapses: one line, its slope the law's exponent of Π
        mid, lo, hi = curves[0][1]
        spread = scatter_band(fit, "Dc", curves[0][2])
        if spread is not None:
            ax.fill_between(grid, *spread, color=BED_COLOUR, alpha=0.12, lw=0, gid="scatter")
        slope = float(np.polyfit(np.log(grid), np.log(mid), 1)[0])
        text = f"slope {slope:.3f}"
        if "beta" in fit.datatree["posterior"]:
            b = posterior_draws(fit, ["beta"], n=4000)["beta"]
            b_lo, b_hi = np.quantile(b, BAND)
            text = f"slope β = {slope:.3f} (94%: {b_lo:.3f} to {b_hi:.3f})"
        ax.fill_between(grid, lo, hi, color=BED_COLOUR, alpha=0.35, lw=0, gid="law")
        ax.plot(grid, mid, color="0.15", lw=1.3)
        extra = [_curve_handle("0.15", "", "-", f"{fit.spec.law}: median, {text}"), *BANDS]
    else:
        for rows, (mid, lo, hi), _ in curves:
            inside = (grid >= pi[rows].min()) & (grid <= pi[rows].max())
            inside |= np.isclose(grid, pi[rows].min()) | np.isclose(grid, pi[rows].max())
            colour = style.colours[liquid[rows[0]]]
            ax.fill_between(
                grid[inside], lo[inside], hi[inside], color=colour, alpha=0.25, lw=0, gid="law"
            )
            ax.plot(grid[inside], mid[inside], color=colour, lw=1)
        extra = [
            _curve_handle(BED_COLOUR, "", "-", f"{fit.spec.law}: each liquid, bed and size"),
            _band_handle("94% posterior band"),
        ]
    ax.set(
        xscale="log",
        yscale="log",
        xlabel=r"$\Pi = E/(\rho g D^4)$",
        ylabel="$D_c/D$",
        title=f"{fit.spec.law}: the collapse $D_c/D$ against $\\Pi$"
        + (" (one line: the law collapses)" if one else " (the law does not collapse)"),
    )
    ax.title.set_fontsize(10)
    style.legend(ax, extra)
    tidy_log(ax)
    return fig


@in_own_settings
def depth(fit, ax=None):
    """d_c against D_c [mm] with the fitted aspect ratio α and its band (the paper's
    Fig. 4)."""
    import matplotlib.pyplot as plt

    if "dc" not in fit.spec.observables:
        raise ValueError("this fit has no crater depths (no dc observation block)")
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    idx_d, dc = observed(fit, "dc")
    idx_D, Dc = observed(fit, "Dc")
    where = {int(i): k for k, i in enumerate(idx_D)}
    both = [k for k, i in enumerate(idx_d) if int(i) in where]
    depth_rows = np.asarray(both, dtype=int)
    diam = Dc[[where[int(idx_d[k])] for k in both]] * MM
    fig, ax = figure_axes(ax, plt)
    imp = idx_d[depth_rows]
    style.scatter(ax, diam, dc[depth_rows] * MM, liquid[imp], grain[imp])
    alpha = posterior_draws(fit, ["alpha"])["alpha"]
    lo, mid, hi = np.quantile(alpha, (BAND[0], 0.5, BAND[1]))
    D = np.geomspace(diam.min() / 1.2, diam.max() * 1.2, 50)
    ax.fill_between(D, lo * D, hi * D, color=BED_COLOUR, alpha=0.35, lw=0)
    (line,) = ax.plot(D, mid * D, color="0.15", lw=1.2)
    line.set_label(f"α = {mid:.3f} (94%: {lo:.3f} to {hi:.3f})")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="crater diameter $D_c$ [mm]",
        ylabel="crater depth $d_c$ [mm]",
        title="depth against diameter: $d_c = α D_c$",
    )
    ax.title.set_fontsize(10)
    style.legend(ax, [line, _band_handle("94% posterior band of α")])
    tidy_log(ax)
    return fig


MAX_LIQUIDS = 4  # liquids in one panel of the phase diagram; a bed with more gets one each


@in_own_settings
def phase_diagram(fit):
    """E* against drop size D [mm] with its 94% posterior band, one panel per bed (per bed
    and liquid where a bed has more than ``MAX_LIQUIDS`` liquids); the campaign's
    morphology labels as points, filled below E* (ring, pellet) and hollow above
    (asymmetric, splash), and its measured E* (transitions.csv) as stars, beside the band
    where a new measurement of E* falls (the paper's Fig. 6)."""
    from ..inference.curves import transition_energy

    if "morphology" not in fit.spec.observables and "Estar" not in fit.spec.observables:
        raise ValueError("this fit has no morphology labels or measured E* (no E* to draw)")
    law = ph.get_law(fit.spec.law)
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    k, e_unit = energy_unit(x.E)
    names = [*law.param_names, "A", "phi_c"]
    draws = posterior_draws(fit, names, n=100)
    everything = np.arange(x.D.size)
    groups = _split(x, grain, liquid, everything, MAX_LIQUIDS, lambda r: len(set(liquid[r])))

    labelled = "morphology" in fit.spec.observables
    idx, above = observed(fit, "morphology") if labelled else (np.zeros(0, int), np.zeros(0))
    const = fit.datatree["constant_data"]
    has_measured = "Estar" in fit.spec.observables and "Estar_D" in const

    def measured(liq, grains):  # the campaign's measured E* (transitions.csv) of a panel
        if not has_measured:
            return []
        E_t = np.asarray(fit.datatree["observed_data"]["Estar"].values, dtype=float)
        keep = (const["Estar_liquid"].values == liq) & np.isin(
            const["Estar_grain"].values, list(grains)
        )
        return zip(np.asarray(const["Estar_D"].values)[keep], E_t[keep])

    fig, axes = panels(len(groups), 4, (3.4, 3.0), fixed=True)
    with limits_once(axes.flat):
        for ax, (title, mine) in zip(axes.flat, groups):
            handles = []  # the panel's liquids told apart by colour and line style
            for j, liq in enumerate(sorted(set(liquid[mine]))):
                ls = LINESTYLES[j % len(LINESTYLES)]
                rows = mine[liquid[mine] == liq]
                i = rows[0]
                D = np.geomspace(x.D[rows].min() / 1.3, x.D[rows].max() * 1.3, 25)
                config = ph.Impact(None, D, *(np.full(D.size, f[i]) for f in x[2:]))
                E_star = np.asarray(transition_energy(law, draws, config)) * k
                lo, mid, hi = np.quantile(E_star, (BAND[0], 0.5, BAND[1]), axis=0)
                colour = style.colours[liq]
                spread = scatter_band(fit, "Estar", np.log(E_star))
                if spread is not None:  # where a new measurement of E* falls (sigma_Estar)
                    ax.fill_between(D * MM, *spread, color=colour, alpha=0.10, lw=0, gid="scatter")
                ax.fill_between(D * MM, lo, hi, color=colour, alpha=0.30, lw=0, gid="law")
                ax.plot(D * MM, mid, color=colour, lw=1.2, ls=ls)
                handles.append(_curve_handle(colour, "", ls, liq))
                for D_t, E_t in measured(liq, set(grain[mine])):
                    ax.scatter(
                        D_t * MM,
                        E_t * k,
                        s=70,
                        marker="*",
                        color=colour,
                        edgecolors="black",
                        linewidths=0.6,
                        gid="measured",
                        zorder=4,
                    )
                for up in (False, True) if labelled else ():
                    keep = np.isin(idx, rows) & ((above > 0.5) == up)
                    ax.scatter(
                        x.D[idx][keep] * MM,
                        x.E[idx][keep] * k,
                        s=22,
                        marker=style.markers[grain[i]],
                        facecolors="none" if up else colour,
                        edgecolors=colour,
                        linewidths=0.9,
                        zorder=3,
                    )
            ax.set(xscale="log", yscale="log", title=title)
            ax.title.set_fontsize(9)
            if len(handles) > 1:
                ax.legend(handles=handles, fontsize=6.5, frameon=False, loc="upper left")
    for ax in axes.flat[: len(groups)]:
        tidy_log(ax)
    label_panels(axes, len(groups), "drop diameter D [mm]")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"E* and impact energy E [{e_unit}]")
    from matplotlib.lines import Line2D

    extra = [
        _curve_handle(BED_COLOUR, "", "-", "E* (median)"),
        _band_handle("94% band of the law's E*", alpha=0.30),
    ]
    if scatter_band(fit, "Estar", np.zeros((2, 1))) is not None:
        extra.append(_band_handle("94% band of a new measurement of E*", alpha=0.10))
    if has_measured:
        extra.append(
            Line2D(
                [],
                [],
                ls="",
                marker="*",
                ms=10,
                color=BED_COLOUR,
                mec="black",
                mew=0.6,
                label="measured E* (transitions.csv)",
            )
        )
    if labelled:
        extra += [
            Line2D(
                [], [], ls="", marker="o", ms=6, color=BED_COLOUR, label="below E*: ring, pellet"
            ),
            Line2D(
                [],
                [],
                ls="",
                marker="o",
                ms=6,
                mfc="none",
                mec=BED_COLOUR,
                label="above E*: asymmetric, splash",
            ),
        ]
    finish(fig, title=f"{fit.spec.law}: the jamming transition energy E* against drop size")
    style.legend(fig, extra)
    return fig


@in_own_settings
def residue(fit):
    """Residue diameter D_g [mm] against E with the marble model's median and 94% band for
    each liquid, bed and drop size, one panel per liquid (the paper's Fig. 5); where the fit
    learned E*, each curve is solid up to its median E* (marked ``|``) and dotted above it,
    where the residue is no longer a marble."""
    from ..inference.curves import law_curves

    if "Dg" not in fit.spec.observables:
        raise ValueError("this fit has no residue diameters (no Dg observation block)")
    law = ph.get_law(fit.spec.law)
    # E* is marked where the fit learned it (morphology labels or measured E*)
    with_estar = all(n in fit.datatree["posterior"] for n in ("A", "phi_c"))
    jam = ("A", "phi_c") if with_estar else ()
    names = list(dict.fromkeys([*law.param_names, "C1", "C2", *jam]))
    draws = posterior_draws(fit, names, n=100)
    width = fit.spec.width
    x, *_ = impacts(fit)
    k, _ = energy_unit(x.E)

    def curves_of(draws, config, E):  # the law's curves program (one for every figure)
        out = law_curves(law, draws, config._replace(E=E), ("Dg",), with_estar, width)
        e_star = np.exp(out["Estar"][:, 0]) if with_estar else np.nan
        return np.exp(out["Dg"]), e_star

    def band(ax, config, E, colour, ls):
        curves, e_star = (np.asarray(a) for a in curves_of(draws, config, E))
        lo, mid, hi = np.quantile(curves, (BAND[0], 0.5, BAND[1]), axis=0) * MM
        below = E <= np.median(e_star) if with_estar else np.ones(E.size, bool)
        spread = scatter_band(fit, "Dg", np.log(curves))
        if spread is not None:
            s_lo, s_hi = (b[below] * MM for b in spread)
            ax.fill_between(E[below] * k, s_lo, s_hi, color=colour, alpha=0.12, lw=0, gid="scatter")
        ax.fill_between(
            E[below] * k, lo[below], hi[below], color=colour, alpha=0.35, lw=0, gid="law"
        )
        ax.plot(E[below] * k, mid[below], color=colour, lw=1.2, ls=ls)
        if with_estar and not below.all():
            ax.plot(E[~below] * k, mid[~below], color=colour, lw=0.7, ls=":")
        if with_estar and 0 < below.sum() < E.size:
            j = int(below.sum()) - 1
            ax.plot([E[j] * k], [mid[j]], "|", color=colour, ms=9, mew=1.5)

    extra = list(BANDS)
    if with_estar:
        extra.append(_curve_handle(BED_COLOUR, "|", ":", "above the median E* (|)"))
    return _per_liquid(
        fit,
        "Dg",
        40,
        band,
        "residue diameter $D_g$ [mm]",
        f"{fit.spec.law}: residue diameter against impact energy",
        extra=extra,
    )
