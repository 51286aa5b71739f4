"""The comparison's figures: each law's elpd and its differences, and the differences per
liquid and bed."""

import textwrap

import numpy as np

from .style import in_own_settings


@in_own_settings
def comparison(result):
    """Each model's elpd_loo difference to the best with the standard error of the
    difference (each model's own elpd_loo ± se in its label), and the stacking weights (a
    :class:`crater_infer.Comparison`)."""
    import matplotlib.pyplot as plt

    models = [m for m in result.models if m.elpd_loo is not None]
    names = [m.model for m in models]
    y = np.arange(len(models))[::-1]
    fig, (ax, wx) = plt.subplots(
        1,
        2,
        figsize=(8, 0.6 * len(models) + 1.6),
        sharey=True,
        gridspec_kw={"width_ratios": (3, 1)},
        constrained_layout=True,
    )
    best = models[0].elpd_loo
    diff = np.array([m.elpd_loo - best for m in models])
    dse = np.array([m.dse or 0.0 for m in models])
    # what decides is the difference and its own error (the rows' se, 100 nats and more on
    # a large campaign, share most of their error); each row's elpd ± se is in its label
    ax.errorbar(diff, y, xerr=dse, fmt="s", color="k", ms=5, capsize=3)
    ax.axvline(0, color="0.3", lw=0.8, ls=":")
    labels = [f"{m.model}\n(elpd {m.elpd_loo:.1f} ± {m.se:.1f})" for m in models]
    ax.set(
        yticks=y,
        yticklabels=labels,
        xlabel=f"elpd_loo − elpd_loo({names[0]}) [nats]; bars: ± se of the difference",
    )
    ax.margins(x=0.1)
    weights = [m.weight or 0.0 for m in models]
    wx.barh(y, weights, color="0.5")
    wx.set(xlim=(0, 1), xlabel="stacking weight")
    fig.suptitle(textwrap.fill(result.verdict, 110), fontsize=8)
    return fig


@in_own_settings
def elpd_by_group(result):
    """Where each law wins: every model's elpd_loo minus the best model's per observation of
    each liquid and of each bed (the group's sum over its count, so a large group does not
    look worse for its size), with the standard error of that mean (a
    :class:`crater_infer.Comparison`). Right of zero, that model predicts the group better."""
    import matplotlib.pyplot as plt

    rivals = [m for m in result.models[1:] if m.by_liquid]
    if not rivals:
        raise ValueError("a comparison of at least two models, with per-group differences")
    keys = [k for k in ("liquid", "grain") if getattr(rivals[0], f"by_{k}") is not None]
    groups = {k: sorted(getattr(rivals[0], f"by_{k}")) for k in keys}
    height = 0.32 * max(len(g) for g in groups.values()) * max(1, len(rivals) / 2) + 1.8
    fig, axes = plt.subplots(
        1, len(keys), figsize=(5 * len(keys) + 1, height), squeeze=False, constrained_layout=True
    )
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"][::-1]  # not the liquids' colours
    offsets = np.linspace(0.15, -0.15, len(rivals)) if len(rivals) > 1 else [0.0]
    for ax, key in zip(axes[0], keys):
        y = np.arange(len(groups[key]))[::-1]
        for i, m in enumerate(rivals):
            part = getattr(m, f"by_{key}")
            n = np.array([part[g]["n"] for g in groups[key]], dtype=float)
            diff = np.array([part[g]["elpd_diff"] for g in groups[key]]) / n
            dse = np.array([part[g]["dse"] for g in groups[key]]) / n
            ax.errorbar(
                diff,
                y + offsets[i],
                xerr=dse,
                fmt="o",
                ms=4,
                capsize=2,
                color=cycle[i % len(cycle)],
                label=m.model,
            )
        ax.axvline(0, color="0.3", lw=0.8, ls=":")
        for edge in y[:-1] - 0.5:  # a rule between groups
            ax.axhline(edge, color="0.9", lw=0.6, zorder=0)
        ax.set(
            yticks=y,
            yticklabels=[f"{g} ({getattr(rivals[0], f'by_{key}')[g]['n']})" for g in groups[key]],
            ylim=(-0.5, len(y) - 0.5),
            xlabel=f"elpd difference to {result.best} per observation [nats]",
            title=f"per {'bed' if key == 'grain' else key}",
        )
        ax.margins(x=0.08)
    axes[0, -1].legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1))
    fig.suptitle(
        f"Each model against {result.best}, group by group, per observation (the group's count"
        " in brackets; right of 0: that model predicts the group better)",
        fontsize=9,
    )
    return fig
