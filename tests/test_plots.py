"""The figures draw what they say: the campaign's points, the fitted law inside its band."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PathCollection, PolyCollection  # noqa: E402

from crater_infer import fit, plots  # noqa: E402

from .helpers import campaign  # noqa: E402


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    ds, _ = campaign(tmp_path_factory.mktemp("plots"), seed=12)
    return fit(ds, "sh", method="laplace", chains=2, draws=300, seed=1)


def _points(ax):
    """Every scatter point drawn (legend stand-ins are empty)."""
    pts = [np.asarray(c.get_offsets()) for c in ax.collections if isinstance(c, PathCollection)]
    return np.concatenate([p for p in pts if len(p)])


def _bands(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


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
    got = np.concatenate([_points(ax) for ax in axes])
    assert got.shape == want.shape
    assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0))
    for ax in axes:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    lines = [ln for ax in axes for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    bands = [b for ax in axes for b in _bands(ax)]
    assert len(lines) == len(bands) > 0
    for line, band in zip(lines, bands):
        x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        verts = band.get_paths()[0].vertices
        lo = np.interp(np.log(x), np.log(verts[:60, 0]), verts[:60, 1])
        assert np.all(y >= lo * (1 - 1e-9))
        assert _inside(band, x[1:-1], y[1:-1]).mean() > 0.9
    plt.close(fig)


def test_with_a_drop_size_per_impact_the_law_spans_each_liquid_and_beds_energies(tmp_path):
    # the lab case: every drop's own measured D (no two alike); one curve per bed, at the
    # bed's median D, over its energies (not one zero-length curve per drop)
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=5)
    rng = np.random.default_rng(0)
    ds["D"] = ds.D * np.exp(0.03 * rng.standard_normal(ds.sizes["impact"]))
    f = fit(ds, "sh", method="laplace", draws=200)
    fig = plots.crater_diameter(f)
    liquid, grain = ds.liquid.values.astype(str), ds.grain.values.astype(str)
    for ax in [a for a in fig.axes if a.axison]:
        mine = liquid == ax.get_title()
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        beds = sorted(set(grain[mine]))
        assert len(lines) == len(beds) == len(_bands(ax))
        for line, bed in zip(lines, beds):
            E = ds.E.values[mine & (grain == bed)]
            x = np.asarray(line.get_xdata())
            assert np.isclose(x.min(), E.min()) and np.isclose(x.max(), E.max())
    plt.close(fig)


def test_every_figure_gives_a_liquid_the_same_colour_and_a_bed_the_same_marker(result):
    style = plots.Style.of(result)
    a, b = plots.crater_diameter(result), plots.collapse(result)
    for fig in (a, b):
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend())
        labels = {t.get_text() for t in legend.get_texts()}
        assert set(style.colours) | set(style.markers) <= labels
    assert plots.Style.of(result) == style
    plt.close(a)
    plt.close(b)


def test_collapse_of_sh_puts_the_points_at_the_prefactor(result):
    fig = plots.collapse(result)
    ax = fig.axes[0]
    y = _points(ax)[:, 1]
    C = float(result.datatree.posterior["C"].median())
    # D_c / (D Pi^beta): scattered (5% noise) about C, no trend left in E
    assert abs(np.median(y) / C - 1) < 0.05
    x = _points(ax)[:, 0]
    assert abs(np.corrcoef(np.log(x), np.log(y))[0, 1]) < 0.3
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
    drawn = [c for c in points if len(c.get_offsets())]
    assert sum(len(c.get_offsets()) for c in drawn) == idx.size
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
    assert [t.get_text() for t in ax.get_yticklabels()] == [m["model"] for m in result.models]
    widths = sorted(p.get_width() for p in wx.patches)
    assert np.allclose(widths, sorted(m["weight"] for m in result.models))
    plt.close(fig)

    # where each law wins: the per-group differences add up to the total, one point each
    rival = result.models[1]
    fig = plots.elpd_by_group(result)
    for ax, key in zip(fig.axes, ("liquid", "grain")):
        parts = rival[f"by_{key}"]
        assert sum(p["elpd_diff"] for p in parts.values()) == pytest.approx(rival["elpd_diff"])
        assert sum(p["n"] for p in parts.values()) == ds.sizes["impact"]
        names = [t.get_text() for t in ax.get_yticklabels()]  # top down, sorted
        assert names == sorted(set(ds[key].values.astype(str)))
        x = ax.containers[0].lines[0].get_xdata()
        np.testing.assert_allclose(x, [parts[g]["elpd_diff"] for g in names])
    plt.close(fig)


def test_residue_draws_the_campaigns_residues_with_bands_and_e_star(result):
    fig = plots.residue(result)
    axes = [ax for ax in fig.axes if ax.axison]
    dt = result.datatree
    idx = dt["constant_data"]["Dg_impact"].values
    want = np.column_stack([dt["constant_data"]["E"].values[idx], dt["observed_data"]["Dg"].values])
    got = np.concatenate([_points(ax) for ax in axes])
    assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0))
    for ax in axes:
        curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
        marks = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
        assert len(curves) == len(_bands(ax)) == len(marks) > 0  # one E* per configuration
    plt.close(fig)


def test_residuals_are_small_and_drawn_against_every_input(result):
    fig = plots.residuals(result)
    axes = [ax for ax in fig.axes if ax.axison]
    blocks = [b for b in result.spec.blocks if b in ("Dc", "dc", "Dg")]
    assert len(axes) == len(blocks) * len(plots.INPUTS)
    for ax in axes:
        r = _points(ax)[:, 1]
        assert abs(np.mean(r)) < 0.02 and np.std(r) < 0.15  # the law fits its own simulation
    plt.close(fig)


def test_predictive_checks_draw_every_measured_size_and_the_labels(result):
    blocks = [b for b in result.spec.blocks if b in plots.CONTINUOUS]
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
    assert {b for b in result.spec.blocks if b in plots.CONTINUOUS} <= {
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
    n = sum(result.datatree["log_likelihood"][b].shape[-1] for b in result.spec.blocks)
    assert len(_points(ax)) == n
    legend = {t.get_text().split(" ")[0] for t in ax.get_legend().get_texts()}
    assert legend == set(result.spec.blocks)
    assert any(ln.get_linestyle() == "--" for ln in ax.get_lines())
    plt.close(fig)
