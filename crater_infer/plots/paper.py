"""The seed paper's figures for any campaign and law: D_c against E (Fig. 3A), the collapse
(Fig. 3B), the depth (Fig. 4), the phase diagram (Fig. 5) and the residue (Fig. 6)."""

import numpy as np

from .. import physics as ph
from .common import BAND, Style, figure_axes, impacts, observed, posterior_draws, tidy_log
from .grid import label_panels, panels


def law_curve(fit, config: ph.Impact, E):
    """(median, low, high) of D_c [m] over energies ``E`` for one configuration."""
    import jax

    law = ph.get_law(fit.spec.law)
    draws = posterior_draws(fit, list(law.param_names))
    x = config._replace(E=np.asarray(E, dtype=float))

    log_Dc = np.asarray(jax.vmap(law.log_diameter, in_axes=(0, None))(draws, x))
    q = np.exp(np.quantile(log_Dc, (0.5, *BAND), axis=0))
    return q[0], q[1], q[2]


MAX_SIZES = 4  # distinct drop sizes of a liquid on a bed drawn one curve each


def _curves(x, liquid, grain, rows):
    """(impacts, drop size) of each curve to draw for the impacts ``rows``: one per drop
    size of each (liquid, bed) over that size's energies; where a liquid on a bed has more
    than ``MAX_SIZES`` sizes (a lab measuring each drop), one at their median over all its
    energies; a size met at one energy only is drawn over its liquid and bed's energies."""
    pairs = {}
    for i in rows:
        pairs.setdefault((liquid[i], grain[i]), []).append(i)
    out = []
    for pair in pairs.values():
        pair = np.asarray(pair)
        sizes = {}
        for i in pair:
            sizes.setdefault(round(float(x.D[i]), 9), []).append(i)
        if len(sizes) > MAX_SIZES:
            out.append((pair, float(np.median(x.D[pair]))))
            continue
        for D, same in sizes.items():
            same = np.asarray(same)
            out.append((same if np.ptp(x.E[same]) > 0 else pair, D))
    return out


def _per_liquid(fit, block, n_energies, band, ylabel, title, **title_kw):
    """One panel per liquid: the block's measurements against E, one marker per bed, and
    ``band(ax, config, E, colour)`` drawn for each curve of :func:`_curves`."""
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    idx, y = observed(fit, block)
    names = sorted(set(liquid[idx]))
    fig, axes = panels(len(names), 3, (3.6, 3.0))
    for ax, liq in zip(axes.flat, names):
        colour = style.colours[liq]
        mine = idx[liquid[idx] == liq]
        for rows, D in _curves(x, liquid, grain, mine):
            E = np.geomspace(x.E[rows].min(), x.E[rows].max(), n_energies)
            config = ph.Impact(*(np.full(1, f[rows[0]]) for f in x))._replace(D=np.full(1, D))
            band(ax, config, E, colour)
        for bed in sorted(set(grain[mine])):
            keep = (liquid[idx] == liq) & (grain[idx] == bed)
            ax.scatter(
                x.E[idx][keep], y[keep], s=10, color=colour, marker=style.markers[bed], zorder=3
            )
        ax.set(xscale="log", yscale="log", title=liq)
        ax.title.set_fontsize(9)
        tidy_log(ax)
    label_panels(axes, len(names), "impact energy E [J]")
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
    x, liquid, grain = impacts(fit)
    idx, Dc = observed(fit, "Dc")
    draws = posterior_draws(fit, list(law.param_names))
    median = {k: float(np.median(v)) for k, v in draws.items()}
    pre = law.prefactor
    unit = {**median, pre: 1.0} if pre else median
    shape = np.exp(np.asarray(law.log_diameter(unit, x._replace(E=x.E))))[idx]
    y = Dc / shape
    fig, ax = figure_axes(ax, plt)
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
    tidy_log(ax)
    return fig


def depth(fit, ax=None):
    """d_c against D_c with the fitted aspect ratio α and its band (the paper's Fig. 4)."""
    import matplotlib.pyplot as plt

    if "dc" not in fit.spec.blocks:
        raise ValueError("this fit has no crater depths (no dc observation block)")
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    idx_d, dc = observed(fit, "dc")
    idx_D, Dc = observed(fit, "Dc")
    where = {int(i): k for k, i in enumerate(idx_D)}
    both = [k for k, i in enumerate(idx_d) if int(i) in where]
    depth_rows = np.asarray(both, dtype=int)
    diam = Dc[[where[int(idx_d[k])] for k in both]]
    fig, ax = figure_axes(ax, plt)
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
    alpha = posterior_draws(fit, ["alpha"])["alpha"]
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
    tidy_log(ax)
    return fig


def phase_diagram(fit):
    """E* against drop size per liquid, one panel per bed, with its posterior band; the
    campaign's morphology labels as points, filled below E* (ring, pellet) and hollow above
    (asymmetric, splash) (the paper's Fig. 6)."""
    import jax

    if "morphology" not in fit.spec.blocks and "Estar" not in fit.spec.blocks:
        raise ValueError("this fit has no morphology labels or measured E* (no E* to draw)")
    law = ph.get_law(fit.spec.law)
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    names = [*law.param_names, "A", "phi_c"]
    draws = posterior_draws(fit, names, n=100)
    beds = sorted(set(grain))

    def one(p, config):
        q = {k: p[k] for k in law.param_names}
        return ph.jamming_energy(law, q, config, p["A"], p["phi_c"]).E_star

    e_star_of = jax.jit(jax.vmap(one, in_axes=(0, None)))  # one program for every curve
    fig, axes = panels(len(beds), 4, (3.4, 3.0))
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
            idx, above = observed(fit, "morphology")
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
        tidy_log(ax)
    label_panels(axes, len(beds), "drop diameter D [mm]")
    for ax in axes[:, 0]:
        ax.set_ylabel("E* [J]")
    fig.suptitle(
        f"{fit.spec.law}: jamming transition energy E* (band: 94% posterior); impacts filled"
        " below E* (ring, pellet), hollow above (asymmetric, splash)",
        fontsize=9,
    )
    style.legend(axes[0, -1])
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
    draws = posterior_draws(fit, names, n=100)
    width = fit.spec.width

    def one(p, config, E):
        x = config._replace(E=E)
        log_dg = ph.residue.log_residue_diameter_from_log(
            x.D,
            law.log_diameter(p, x),
            x.d_grain,
            x.rho,
            x.rho_grain,
            x.sigma,
            p["C1"],
            p["C2"],
            width,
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
