"""The figures draw what they say: the campaign's points, the fitted law inside its band."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PathCollection, PolyCollection

from crater_infer import fit, plots

from .helpers import DATA, campaign


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    ds, _ = campaign(tmp_path_factory.mktemp("plots"), seed=12)
    return fit(ds, "sh", method="laplace", chains=2, draws=300, seed=1)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The lab case: each drop its own measured D, every observable."""
    ds, _ = campaign(tmp_path_factory.mktemp("lab"), seed=21)
    rng = np.random.default_rng(1)
    ds["D"] = ds.D * np.exp(0.04 * rng.standard_normal(ds.sizes["impact"]))
    return fit(ds, "sh", method="laplace", draws=200, seed=2)


FIGURES = {
    "crater_diameter": plots.crater_diameter,
    "collapse": plots.collapse,
    "depth": plots.depth,
    "residue": plots.residue,
    "phase_diagram": plots.phase_diagram,
    "predictive": plots.predictive,
    "morphology_check": plots.morphology_check,
    "loo_pit": plots.loo_pit,
    "pareto_k": plots.pareto_k,
    "residuals": plots.residuals,
    "pair": plots.pair,
    "prediction": plots.prediction,
}


@pytest.mark.parametrize("name", sorted(FIGURES))
@pytest.mark.parametrize("which", ["demo", "lab"])
def test_every_figure_keeps_its_text_inside_its_axes_and_saves_as_pdf_and_svg(
    name, which, result, lab
):
    import io

    fig = FIGURES[name](result if which == "demo" else lab)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        for text in ax.texts:  # annotations inside their panel, not on its edge
            t = text.get_window_extent(renderer)
            assert box.x0 - 1 <= t.x0 and t.x1 <= box.x1 + 1, text.get_text()
            assert box.y0 - 1 <= t.y0 and t.y1 <= box.y1 + 1, text.get_text()
        for label in (ax.get_xlabel(), ax.get_ylabel()):  # SI lengths and energies: scaled
            assert "[m]" not in label and "[J]" not in label, label
    for form in ("pdf", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=form)
        assert buf.getbuffer().nbytes > 1000
    plt.close(fig)


def test_phase_diagram_gives_a_bed_with_many_liquids_a_panel_per_liquid(tmp_path):
    from crater_infer.plots.paper import MAX_LIQUIDS

    f = fit(DATA / "zhao2015-design", "sh", method="laplace", draws=60, observables=("morphology",))
    fig = plots.phase_diagram(f)
    axes = [ax for ax in fig.axes if ax.axison]
    const = f.datatree["constant_data"]
    liquid = const["impact_liquid"].values.astype(str)
    grain = const["impact_grain"].values.astype(str)
    titles = [ax.get_title() for ax in axes]
    for bed in sorted(set(grain)):
        many = len(set(liquid[grain == bed])) > MAX_LIQUIDS
        mine = [t for t in titles if t.split(", ")[0] == bed]
        assert len(mine) == (len(set(liquid[grain == bed])) if many else 1)
    for ax in axes:  # every panel readable: a few E* curves at most
        assert len([ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]) <= MAX_LIQUIDS
    plt.close(fig)


def _points(ax):
    """Every scatter point drawn (legend stand-ins are empty)."""
    pts = [np.asarray(c.get_offsets()) for c in ax.collections if isinstance(c, PathCollection)]
    return np.concatenate([p for p in pts if len(p)])


FACTOR = {"[µJ]": 1e6, "[mJ]": 1e3, "[J]": 1.0, "[mm]": 1e3, "[m]": 1.0}


def _factor(label):
    """The factor from SI to the unit an axis label names."""
    return next(f for unit, f in FACTOR.items() if label.endswith(unit))


def _si(ax):
    """The axes' points in SI units, read back through its labels' units."""
    fig_axes = [a for a in ax.figure.axes if a.axison]
    xlabel = next(a.get_xlabel() for a in fig_axes if a.get_xlabel())
    ylabel = next(a.get_ylabel() for a in fig_axes if a.get_ylabel())
    return _points(ax) / [_factor(xlabel), _factor(ylabel)]


def _bands(ax):
    """The law's posterior bands (not the wider bands of new measurements)."""
    return [c for c in ax.collections if isinstance(c, PolyCollection) and c.get_gid() != "scatter"]


def _spreads(ax):
    return [c for c in ax.collections if c.get_gid() == "scatter"]


def _inside(band, xs, ys):
    path = band.get_paths()[0]
    # a point on the curve, nudged by nothing: inside or on the band's outline
    return path.contains_points(np.column_stack([xs, ys]), radius=1e-12)


def test_crater_diameter_has_the_campaigns_points_and_each_curve_inside_its_band(result):
    fig = plots.crater_diameter(result)
    axes = [ax for ax in fig.axes if ax.axison]
    dt = result.datatree
    idx = dt["constant_data"]["Dc_impact"].values
    liquids = dt["constant_data"]["impact_liquid"].values.astype(str)[idx]
    assert [ax.get_title() for ax in axes] == sorted(set(liquids))  # one panel per liquid
    want = np.column_stack([dt["constant_data"]["E"].values[idx], dt["observed_data"]["Dc"].values])
    got = np.concatenate([_si(ax) for ax in axes])
    assert got.shape == want.shape
    assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0))
    assert axes[-1].get_xlabel() == "impact energy E [µJ]"  # drops: µJ, sizes in mm
    assert axes[0].get_ylabel() == "crater diameter $D_c$ [mm]"
    for ax in axes:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        # each curve named in the panel's legend, with its bed's marker and its line style
        entries = ax.get_legend().legend_handles
        curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        assert [h.get_linestyle() for h in entries] == [c.get_linestyle() for c in curves]
        assert all(", D " in t.get_text() for t in ax.get_legend().get_texts())
    lines = [ln for ax in axes for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    bands = [b for ax in axes for b in _bands(ax)]
    assert len(lines) == len(bands) > 0
    for line, band in zip(lines, bands):
        x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        verts = band.get_paths()[0].vertices
        lo = np.interp(np.log(x), np.log(verts[:60, 0]), verts[:60, 1])
        assert np.all(y >= lo * (1 - 1e-9))
        assert _inside(band, x[1:-1], y[1:-1]).mean() > 0.9
    # the wider band of new measurements: one per curve, holding about 94% of the points
    spreads = [s for ax in axes for s in _spreads(ax)]
    assert len(spreads) == len(bands)
    held = []
    for ax in axes:
        pts = _points(ax)
        paths = [s.get_paths()[0] for s in _spreads(ax)]
        held += [any(p.contains_point(q) for p in paths) for q in pts]
    assert 0.85 < np.mean(held) <= 1.0
    plt.close(fig)


def test_with_a_drop_size_per_impact_each_nominal_size_has_its_curve(tmp_path):
    # the lab case: every drop's own measured D (no two alike, 3% about its needle's size);
    # one curve per bed and nominal size, over its panel's energies (not one zero-length
    # curve per drop, nor one curve at the median drop for every size)
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=5)
    nominal = ds.D.values.copy()
    rng = np.random.default_rng(0)
    ds["D"] = ds.D * np.exp(0.03 * rng.standard_normal(ds.sizes["impact"]))
    f = fit(ds, "sh", method="laplace", draws=200)
    fig = plots.crater_diameter(f)
    liquid, grain = ds.liquid.values.astype(str), ds.grain.values.astype(str)
    for ax in [a for a in fig.axes if a.axison]:
        title = ax.get_title().split(", ")  # a liquid, or a liquid and a bed
        mine = (liquid == title[0]) & (grain == title[1] if len(title) > 1 else True)
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        curves = sorted({(b, n) for b, n in zip(grain[mine], nominal[mine])})
        assert len(lines) == len(curves) == len(_bands(ax)) > 0
        E = ds.E.values[mine] * 1e6  # µJ: each curve over its panel's energies
        for line in lines:
            assert np.isclose(min(line.get_xdata()), E.min())
            assert np.isclose(max(line.get_xdata()), E.max())
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert all("~" in label and "median" not in label for label in labels)
    plt.close(fig)


def _legend(fig):
    """The figure's legend of liquids and beds (the figure's own, or its one axes')."""
    if fig.legends:
        return fig.legends[0]
    return next(ax.get_legend() for ax in fig.axes if ax.get_legend())


def test_every_figure_gives_a_liquid_the_same_colour_and_a_bed_the_same_marker(result):
    style = plots.Style.of(result)
    figs = [plots.crater_diameter(result), plots.collapse(result), plots.residue(result)]
    for fig in figs:
        legend = _legend(fig)
        labels = [t.get_text() for t in legend.get_texts()]
        assert set(style.colours) | set(style.markers) <= set(labels)
        handles = dict(zip(labels, legend.legend_handles))
        for bed, marker in style.markers.items():  # filled, as the points are
            assert handles[bed].get_marker() == marker
            assert handles[bed].get_markerfacecolor() != "none"
        points = [c for ax in fig.axes for c in ax.collections if isinstance(c, PathCollection)]
        assert all(len(c.get_facecolors()) for c in points if len(c.get_offsets()))
        plt.close(fig)
    assert plots.Style.of(result) == style


def test_collapse_of_sh_is_one_line_of_slope_beta_through_dc_over_d_against_pi(result):
    fig = plots.collapse(result)
    ax = fig.axes[0]
    dt = result.datatree
    const = dt["constant_data"]
    idx = const["Dc_impact"].values
    E, D, rho = (const[k].values[idx] for k in ("E", "D", "rho"))
    want = np.column_stack([E / (rho * 9.81 * D**4), dt["observed_data"]["Dc"].values / D])
    assert np.allclose(np.sort(_points(ax), axis=0), np.sort(want, axis=0))
    assert ax.get_xscale() == ax.get_yscale() == "log"
    (line,) = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]  # one line: collapsed
    x, y = np.log(line.get_xdata()), np.log(line.get_ydata())
    slope, level = np.polyfit(x, y, 1)
    beta = float(dt.posterior["beta"].median())
    C = float(dt.posterior["C"].median())
    assert slope == pytest.approx(beta, abs=0.01) and np.exp(level) == pytest.approx(C, rel=0.05)
    assert "slope β" in " ".join(t.get_text() for t in _legend(fig).get_texts())
    plt.close(fig)


def test_collapse_of_a_law_that_does_not_collapse_draws_each_configuration(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=3)
    f = fit(ds, "quarter", method="laplace", draws=100)
    fig = plots.collapse(f)
    lines = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 2]
    assert len(lines) > 1 and "does not collapse" in fig.axes[0].get_title()
    plt.close(fig)


def test_depth_draws_alpha_through_the_points(result):
    fig = plots.depth(result)
    ax = fig.axes[0]
    pts = _points(ax)
    alpha = float(result.datatree.posterior["alpha"].median())
    assert abs(np.median(pts[:, 1] / pts[:, 0]) / alpha - 1) < 0.05
    line = next(ln for ln in ax.get_lines() if ln.get_label().startswith("α"))
    assert np.allclose(line.get_ydata() / line.get_xdata(), alpha, rtol=1e-2)
    plt.close(fig)


def test_depth_of_a_fit_without_depths_says_so(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=2)
    r = fit(ds, "sh", method="laplace", chains=1, draws=50)
    with pytest.raises(ValueError, match="no crater depths"):
        plots.depth(r)


def test_phase_diagram_draws_each_label_and_the_median_e_star_inside_its_band(result):
    fig = plots.phase_diagram(result)
    axes = [ax for ax in fig.axes if ax.axison]
    dt = result.datatree
    idx = dt["constant_data"]["morphology_impact"].values
    above = dt["observed_data"]["morphology"].values > 0.5
    points = [c for ax in axes for c in ax.collections if isinstance(c, PathCollection)]
    stars = [c for c in points if c.get_gid() == "measured"]  # transitions.csv's E*
    drawn = [c for c in points if len(c.get_offsets()) and c not in stars]
    assert sum(len(c.get_offsets()) for c in drawn) == idx.size
    assert sum(len(c.get_offsets()) for c in stars) == dt["observed_data"].sizes["Estar_obs"]
    hollow = sum(len(c.get_offsets()) for c in drawn if len(c.get_facecolors()) == 0)
    assert hollow == int(above.sum())  # above E*: hollow markers
    for ax in axes:
        assert ax.get_yscale() == "log"
        for line, band in zip(ax.get_lines(), _bands(ax)):
            v = band.get_paths()[0].vertices
            n = len(line.get_xdata())
            lo, hi = v[1 : n + 1, 1], v[n + 2 : 2 * n + 2, 1][::-1]
            y = np.asarray(line.get_ydata())
            assert np.all((lo <= y * (1 + 1e-12)) & (y <= hi * (1 + 1e-12)))
    plt.close(fig)


def test_comparison_figure_shows_each_model_and_its_weight(tmp_path):
    from crater_infer import compare

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=4)
    fits = {m: fit(ds, m, method="laplace", chains=2, draws=200) for m in ("sh", "quarter")}
    result = compare(fits, criteria=("loo",))
    fig = plots.comparison(result)
    ax, wx = fig.axes[:2]
    labels = [t.get_text().split("\n")[0] for t in ax.get_yticklabels()]
    assert labels == [m.model for m in result.models]
    x = ax.containers[0].lines[0].get_xdata()  # the differences, with their own errors
    np.testing.assert_allclose(x, [m.elpd_loo - result.models[0].elpd_loo for m in result.models])
    widths = sorted(p.get_width() for p in wx.patches)
    assert np.allclose(widths, sorted(m.weight for m in result.models))
    plt.close(fig)

    # where each law wins: the per-group differences add up to the total, one point each
    rival = result.models[1]
    fig = plots.elpd_by_group(result)
    for ax, key in zip(fig.axes, ("liquid", "grain")):
        parts = getattr(rival, f"by_{key}")
        assert sum(p["elpd_diff"] for p in parts.values()) == pytest.approx(rival.elpd_diff)
        assert sum(p["n"] for p in parts.values()) == ds.sizes["impact"]
        labels = [t.get_text() for t in ax.get_yticklabels()]  # top down, sorted, counted
        names = [t.rsplit(" (", 1)[0] for t in labels]
        assert names == sorted(set(ds[key].values.astype(str)))
        assert labels == [f"{g} ({parts[g]['n']})" for g in names]
        x = ax.containers[0].lines[0].get_xdata()  # per observation: sum over count
        np.testing.assert_allclose(x, [parts[g]["elpd_diff"] / parts[g]["n"] for g in names])
    plt.close(fig)


def test_residue_draws_the_campaigns_residues_with_bands_and_e_star(result):
    fig = plots.residue(result)
    axes = [ax for ax in fig.axes if ax.axison]
    dt = result.datatree
    idx = dt["constant_data"]["Dg_impact"].values
    want = np.column_stack([dt["constant_data"]["E"].values[idx], dt["observed_data"]["Dg"].values])
    got = np.concatenate([_si(ax) for ax in axes])
    assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0))
    ends = []
    for ax in axes:
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        solid = [ln for ln in lines if ln.get_linestyle() != ":"]
        assert len(solid) == len(_bands(ax)) > 0  # one band per configuration
        ends += [ln.get_xdata()[-1] for ln in solid]
    ticks = [ln for ax in axes for ln in ax.get_lines() if ln.get_marker() == "|"]
    assert ticks  # each curve ends at its median E* (where that falls in its energies)
    for t in ticks:
        assert np.isclose(ends, t.get_xdata()[0]).any()
    plt.close(fig)


def test_residuals_are_small_and_drawn_against_every_input(result):
    fig = plots.residuals(result)
    axes = [ax for ax in fig.axes if ax.axison]
    blocks = [b for b in result.spec.observables if b in ("Dc", "dc", "Dg")]
    assert len(axes) == len(blocks) * len(plots.INPUTS)
    for ax in axes:
        r = _points(ax)[:, 1]
        assert abs(np.mean(r)) < 0.02 and np.std(r) < 0.15  # the law fits its own simulation
    plt.close(fig)


def test_predictive_checks_draw_every_measured_size_and_the_labels(result):
    blocks = [b for b in result.spec.observables if b in plots.CONTINUOUS]
    for group in ("posterior_predictive", "prior_predictive"):
        fig = plots.predictive(result, group=group)
        titles = {ax.get_title() for ax in fig.axes}
        assert set(blocks) <= titles
        plt.close(fig)
    fig = plots.morphology_check(result)
    ax = fig.axes[0]
    dt = result.datatree
    grains = dt["constant_data"]["impact_grain"].values.astype(str)
    idx = dt["constant_data"]["morphology_impact"].values
    above = dt["observed_data"]["morphology"].values > 0.5
    dots = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    assert len(dots) == 1 + len(set(grains[idx]))  # overall, then each bed
    assert dots[0].get_xdata()[0] == pytest.approx(above.mean())
    bars = [ln for ln in ax.get_lines() if ln.get_linewidth() == 5]
    lo, hi = bars[0].get_xdata()
    assert lo <= above.mean() <= hi  # the campaign's own simulator: inside its 94% interval
    plt.close(fig)


def test_loo_pit_and_pair_come_from_arviz(result):
    fig = plots.loo_pit(result)
    assert {b for b in result.spec.observables if b in plots.CONTINUOUS} <= {
        ax.get_title() for ax in fig.axes
    }
    plt.close(fig)
    fig = plots.pair(result, ["A", "phi_c"])
    labels = {ax.get_xlabel() for ax in fig.axes} | {ax.get_ylabel() for ax in fig.axes}
    assert {"A", "phi_c"} <= labels
    plt.close(fig)


def test_pareto_k_draws_one_point_per_observation_and_the_refit_threshold(result):
    fig = plots.pareto_k(result)
    ax = fig.axes[0]
    n = sum(result.datatree["log_likelihood"][b].shape[-1] for b in result.spec.observables)
    assert len(_points(ax)) == n
    legend = {t.get_text().split(" ")[0] for t in ax.get_legend().get_texts()}
    assert legend == set(result.spec.observables)
    assert any(ln.get_linestyle() == "--" for ln in ax.get_lines())
    plt.close(fig)
