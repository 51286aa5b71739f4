"""The figure of a design plan: every candidate impact's score, the plan's marked."""

from .grid import label_panels, panels
from .style import in_own_settings


@in_own_settings
def design_scores(p):
    """A design plan's figure (:func:`crater_infer.workflows.design.plan`): each
    candidate's single-impact score over E and D, a panel per bed and liquid, the planned
    impacts circled (numbered in the order chosen)."""
    c = p.candidates
    pairs = list(dict.fromkeys(zip(c.grain, c.liquid)))
    fig, axes = panels(len(pairs), 4, (3.3, 2.8), margin=(1, 0))
    vmax = float(c.score.max()) or 1.0
    for ax, (g, liq) in zip(axes.flat, pairs):
        sub = c[(c.grain == g) & (c.liquid == liq)]
        art = ax.scatter(sub.E, sub.D * 1e3, c=sub.score, s=18, cmap="viridis", vmin=0, vmax=vmax)
        mine = p.impacts[(p.impacts.grain == g) & (p.impacts.liquid == liq)]
        ax.scatter(mine.E, mine.D * 1e3, s=90, facecolors="none", edgecolors="r", lw=1.2)
        ax.set(xscale="log", title=f"{liq} on {g}")
        ax.title.set_fontsize(8)
    label_panels(axes, len(pairs), "impact energy E [J]", "drop diameter D [mm]")
    what = (
        "expected log Bayes factor [nats]"
        if p.goal == "discriminate"
        else (f"expected reduction of the sd of {p.param}")
    )
    fig.colorbar(art, ax=axes, label=what, shrink=0.8)
    fig.suptitle(
        f"{p.goal}: one impact's score (colour); red rings: the plan of {len(p.impacts)}",
        fontsize=9,
    )
    return fig
