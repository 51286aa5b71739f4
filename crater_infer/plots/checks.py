"""The checks of a fit: prior and posterior predictive, the morphology labels, LOO-PIT, Pareto
k, residuals against every input, pair plots and prior sensitivity."""

import warnings

import numpy as np

from .. import physics as ph
from ..inference.findings import Diagnosis
from .style import (
    BAND,
    Style,
    continuous_observables,
    impacts,
    in_own_settings,
    observed,
    quiet_arviz,
    size_observables,
    tidy_log,
)

INPUTS = (  # (field, label, scale, factor to the unit of the label)
    ("E", "E [µJ]", "log", 1e6),
    ("D", "D [mm]", "linear", 1e3),
    ("eta", "η [mPa s]", "log", 1e3),
    ("sigma", "σ [mN/m]", "linear", 1e3),
    ("d_grain", "$d_g$ [µm]", "log", 1e6),
)
FEW = 8  # an input with this many distinct values or fewer gets a tick at each


@in_own_settings
def residuals(fit):
    """Each observable's residuals, ln(observed) minus the mean of ln(posterior predictive),
    against every input (E, D, η, σ, d_grain): where a law fails shows up here first."""
    import matplotlib.pyplot as plt

    observables = size_observables(fit)
    style = Style.of(fit)
    x, liquid, grain = impacts(fit)
    dt = fit.datatree
    fig, axes = plt.subplots(
        len(observables),
        len(INPUTS),
        figsize=(2.6 * len(INPUTS) + 1.8, 2.2 * len(observables) + 0.6),
        sharey="row",
        squeeze=False,
        constrained_layout=True,
    )
    for row, b in zip(axes, observables):
        idx, y = observed(fit, b)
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
            _input_axis(ax, v, scale)
            ax.set_xlabel(label)
        row[0].set_ylabel(f"ln {b} residual")
    fig.suptitle(f"{fit.spec.law}: residuals against the inputs", fontsize=9)
    style.legend(fig)
    return fig


LABEL_GAP = 0.15  # ticked values closer than this fraction of the span: the second unlabelled
# (a panel is about 2 inches wide: "1.19" beside "1" or "72.7" beside "68.5" overprinted)


def _input_axis(ax, values, scale):
    """An input's axis: log only where the values span a factor 3 or more; a tick at each
    value where there are few (the beds' grain sizes, the liquids' viscosities), plain
    numbers, never overprinted."""
    from matplotlib.ticker import FixedLocator, MaxNLocator, NullLocator

    distinct = np.unique(np.round(values, 6))
    log = scale == "log" and distinct.max() / distinct.min() >= 3
    ax.set_xscale("log" if log else "linear")
    if distinct.size <= FEW:
        ticks = [distinct[0]]
        span = np.log(distinct.max() / distinct.min()) if log else np.ptp(distinct)
        for v in distinct[1:]:  # skip a value too close to the last ticked one to read
            gap = np.log(v / ticks[-1]) if log else v - ticks[-1]
            if gap > LABEL_GAP * span:
                ticks.append(v)
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticks(ticks, [f"{t:.3g}" for t in ticks], rotation=45 if len(ticks) > 4 else 0)
    else:
        if not log:
            ax.xaxis.set_major_locator(MaxNLocator(4))
        tidy_log(ax)


CONTINUOUS = ph.continuous()  # the shipped blocks checked as distributions (in logs)


def _log_predictive(fit, group):
    """A DataTree of ln(predictive draws) and ln(observations) of the continuous blocks."""
    import arviz_base

    dt = fit.datatree
    observables = continuous_observables(fit)
    pred = {b: np.log(np.asarray(dt[group][b].values, dtype=float)) for b in observables}
    obs = {b: np.log(np.asarray(dt["observed_data"][b].values, dtype=float)) for b in observables}
    dims = {b: [f"{b}_obs"] for b in observables}
    return arviz_base.from_dict({group: pred, "observed_data": obs}, dims=dims), observables


@in_own_settings
def predictive(fit, group="posterior_predictive", num_samples=50):
    """Predictive check of each measured size (ln D_c, ln d_c, ln D_g, ln E*, natural logs
    of the values in m, E* in J): the cumulative distribution of the observations (black)
    against ``num_samples`` predictive replicates (blue; ArviZ's ``plot_ppc_dist``), as an
    ECDF for every observable alike (a density of three measured E* would be invented);
    ``group="prior_predictive"`` for the prior predictive check, the campaign drawn too."""
    import arviz_plots as azp

    dt, observables = _log_predictive(fit, group)
    if not observables:
        raise ValueError("this fit measured no sizes (only morphology labels)")
    with quiet_arviz():
        pc = azp.plot_ppc_dist(
            dt,
            var_names=observables,
            group=group,
            kind="ecdf",
            num_samples=num_samples,
            backend="matplotlib",
            visuals={"observed_dist": {"color": "black"}, "remove_axis": False},
        )
    fig = pc.get_viz("figure")
    for ax in fig.axes:
        ax.spines["left"].set_visible(True)
        ax.tick_params(axis="y", left=True, labelleft=True)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(f"ln({ax.get_title()} / {'J' if ax.get_title() == 'Estar' else 'm'})")
    fig.axes[0].set_ylabel("cumulative fraction")
    fig.suptitle(
        f"{fit.spec.law}: {group.replace('_', ' ')} check; black: the campaign, "
        f"blue: {num_samples} replicates",
        fontsize=9,
        y=1.04,  # above the panels' titles (ArviZ's figure has no constrained layout)
    )
    return fig


@in_own_settings
def morphology_check(fit, group="posterior_predictive"):
    """The fraction of labelled impacts above E*, overall and on each bed: its predictive
    94% interval and median (grey) against the campaign's fraction (black)."""
    import matplotlib.pyplot as plt

    if "morphology" not in fit.spec.observables:
        raise ValueError("this fit has no morphology labels")
    dt = fit.datatree
    _, _, grain = impacts(fit)
    idx, above = observed(fit, "morphology")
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
        xlim=(-0.03, 1.03),  # a fraction of 0 or 1 drawn whole
        xlabel="fraction of labelled impacts above E* (asymmetric or splash)",
        title=f"{fit.spec.law}: {group.replace('_', ' ')} (grey, 94%) and campaign (black)",
    )
    ax.title.set_fontsize(9)
    return fig


@in_own_settings
def loo_pit(fit, method="pot_c"):
    """LOO-PIT of each measured size as ArviZ draws it (``plot_loo_pit``): the Δ-ECDF of the
    leave-one-out probability integral transforms, near zero where the law's predictive
    distributions are calibrated. ArviZ 1.x tests uniformity with the POT-C test (valid for
    the dependent LOO-PIT values) instead of the simultaneous envelope of ArviZ 0.x: each
    panel says the test's p-value, points that drive a departure are highlighted.
    ``method="envelope"`` draws the envelope instead (it assumes independent values)."""
    import arviz_plots as azp
    import xarray as xr
    from arviz_base import convert_to_datatree
    from arviz_stats import loo_pit as pit_values

    from ..comparison.loo import psis_weights

    observables = continuous_observables(fit)
    weights, k = psis_weights(fit, observables)  # the comparison's PSIS, not computed again
    with quiet_arviz(), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Method 'envelope'", category=UserWarning)
        # plot_loo_pit's two steps, handed the kept weights
        pit = pit_values(
            fit.datatree,
            var_names=observables,
            log_weights=xr.Dataset(weights),
            pareto_k=xr.Dataset(k),
            pareto_pit=method in ("pot_c", "piet_c"),
        )
        pc = azp.plot_ecdf_pit(
            convert_to_datatree(pit, group="loo_pit"),
            var_names=observables,
            group="loo_pit",
            sample_dims=pit.dims,
            method=method,
            backend="matplotlib",
            visuals={"ylabel": {}, "remove_axis": False, "xlabel": {"text": "LOO-PIT"}},
        )
    fig = pc.get_viz("figure")
    for ax in fig.axes:  # ArviZ's "p=0.47(α=0.01)" sits on the panel's top edge
        for text in [t for t in ax.texts if t.get_text().startswith("p=")]:
            p = text.get_text().split("(")[0].removeprefix("p=")
            text.set(
                text=f"uniformity (POT-C) p = {p}",
                x=0.02,
                y=0.04,
                transform=ax.transAxes,
                va="bottom",
                ha="left",
                fontsize=8,
            )
    what = "p < 0.01 flags a departure" if method != "envelope" else "94% envelope"
    fig.suptitle(
        f"{fit.spec.law}: LOO-PIT Δ-ECDF of each observable (calibrated: near 0; {what})",
        fontsize=9,
        y=1.03,
    )
    return fig


@in_own_settings
def pair(fit, var_names=None):
    """Pairwise posterior draws of the constants (ArviZ's ``plot_pair``), e.g. how A and
    φc trade off; by default the law's constants, then A, φc, α, C1, C2 (six at most)."""
    import arviz_plots as azp

    if var_names is None:  # the law's constants and the jamming pair (at most 6 in all)
        posterior = fit.datatree["posterior"]
        extra = [n for n in ("A", "phi_c", "alpha", "C1", "C2") if n in posterior]
        var_names = [*ph.get_law(fit.spec.law).param_names, *extra][:6]
    with quiet_arviz():
        side = 1.7 * len(var_names) + 0.6  # panels that print at their size
        pc = azp.plot_pair(
            fit.datatree,
            var_names=list(var_names),
            backend="matplotlib",
            figure_kwargs={"figsize": (side, side)},
        )
    fig = pc.get_viz("figure")
    shown = [ax for ax in fig.axes if ax.axison]
    columns = sorted({round(ax.get_position().x0, 3) for ax in shown})
    rows = sorted({round(ax.get_position().y0, 3) for ax in shown}, reverse=True)
    for ax in shown:
        ax.xaxis.label.set_fontsize(11)
        ax.yaxis.label.set_fontsize(11)
        ax.tick_params(labelsize=8)
        col = columns.index(round(ax.get_position().x0, 3))
        row = rows.index(round(ax.get_position().y0, 3))
        if col == row:  # a marginal: its density's scale says nothing; no y axis
            ax.set_yticks([])
            ax.set_ylabel("")
        elif col > 0:  # the row's constant is read off the first column
            ax.tick_params(axis="y", labelleft=False)
    top = max(ax.get_position().y1 for ax in shown)
    fig.suptitle(  # just above the first panel (ArviZ leaves room above the diagonal)
        f"{fit.spec.law}: posterior draws of each pair of constants (how they trade off)",
        fontsize=10,
        y=top + 0.03,
        va="bottom",
    )
    return fig


@in_own_settings
def pareto_k(fit):
    """PSIS-LOO's Pareto k of every observation, observable by observable, with the
    threshold above which ``compare`` refits exactly (the joint LOO of all observables)."""
    import matplotlib.pyplot as plt

    from ..comparison.loo import MAX_REFITS, psis_of

    observables = list(fit.spec.observables)
    loo, _, k = psis_of(fit)  # the comparison's, where it ran
    fig, ax = plt.subplots(figsize=(8, 3.2), constrained_layout=True)
    start = 0
    for b in observables:
        n = fit.datatree["log_likelihood"][b].shape[-1]
        ax.scatter(np.arange(start, start + n), k[start : start + n], s=8, label=f"{b} ({n})")
        start += n
    good = float(loo.good_k)
    ax.axhline(good, color="0.3", lw=0.8, ls="--")
    ax.text(
        0.01,
        good,
        f" k = {good:.2f}: compare refits the highest ({MAX_REFITS} at most)",
        va="bottom",
        fontsize=7,
        transform=ax.get_yaxis_transform(),
    )
    finite = k[np.isfinite(k)]
    top = max(finite.max(initial=good), good) + 0.25  # the label inside the axes
    ax.set_ylim(min(finite.min(initial=0), 0) - 0.05, top)
    ax.set(
        xlabel="observation (by observable)",
        ylabel="Pareto k",
        title=f"{fit.spec.law}: PSIS-LOO Pareto k ({int((k > good).sum())} above {good:.2f})",
    )
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1))
    return fig


@in_own_settings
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
    found = fit.diagnostics.sensitivity
    if var_names is None:
        flagged = [n for n, s in found.items() if s["diagnosis"] != Diagnosis.OK]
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
    with quiet_arviz(), warnings.catch_warnings():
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
