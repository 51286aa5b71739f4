"""What every figure shares: the campaign's impacts and measurements as arrays, posterior
draws, one style per campaign, readable log axes."""

import contextlib
import warnings
from dataclasses import dataclass

import numpy as np

from .. import physics as ph

BAND = (0.03, 0.97)  # the posterior interval drawn as a band


CURVE_DRAWS = 200  # posterior draws a band is computed from


MARKERS = ("o", "s", "^", "D", "v", ">", "*", "<", "h", "p")  # distinct at print size
BED_COLOUR = "0.35"  # a bed's marker in a legend: filled, as the points are

MM = 1e3  # every length of a figure is in millimetres


_BACKEND_READY: list = []


def own_settings(plain_text=False):
    """A context in matplotlib's own defaults, whatever a ``matplotlibrc`` in the working
    directory, ``$MATPLOTLIBRC`` or ``MPLCONFIGDIR`` says: the package's figures are drawn
    and saved in its settings (a folder one works in must not make a figure run LaTeX).
    ``plain_text``: no text parsed as mathematics (see :func:`in_own_settings`)."""
    import matplotlib

    if not _BACKEND_READY:  # the session's backend set up outside: a notebook's inline
        import matplotlib.pyplot as plt  # backend, set up inside, would be undone on exit

        plt.close(plt.figure())
        _BACKEND_READY.append(True)
    keep = ("backend", "backend_fallback", "interactive")  # the session's
    rc = {k: v for k, v in matplotlib.rcParamsDefault.items() if k not in keep}
    if plain_text:
        rc["text.parse_math"] = False
    return matplotlib.rc_context(rc)


def in_own_settings(draw):
    """``draw`` (a function returning a figure of a fit, a comparison or fits, its first
    argument) run in :func:`own_settings`. A lab's name holding ``$`` (a liquid
    ``gly$\\frac{a}$cerol``) is drawn as written, never as mathematics: the figure is drawn
    with no text parsed, then the package's own mathematics ($D_c$, 10^2 on a log axis)
    parsed again, and tick labels naming the lab's things escaped."""
    import functools

    @functools.wraps(draw)
    def drawn(*args, **kwargs):
        names = [n for n in _user_names(args[0] if args else None) if "$" in n]
        with own_settings(plain_text=bool(names)):
            fig = draw(*args, **kwargs)
        if names and hasattr(fig, "findobj"):
            _names_as_written(fig, names)
        return fig

    return drawn


def _names_as_written(fig, names) -> None:
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        if not any(n in t.get_text() for n in names):
            t.set_parse_math(True)  # the package's own text, mathematics included

    def escaped(text):
        for n in names:
            text = text.replace(n, n.replace("$", r"\$"))
        return text

    for ax in fig.axes:  # tick labels are written at drawing, from their formatter
        for axis in (ax.xaxis, ax.yaxis):
            formatter = axis.get_major_formatter()
            if getattr(formatter, "seq", None) is not None:
                formatter.seq = [escaped(str(x)) for x in formatter.seq]


def _user_names(obj) -> set[str]:
    """The names a lab gave (liquids, beds, labels, laws) that a figure of ``obj`` (a fit,
    a comparison, fits) may draw."""
    out: set[str] = set()
    fits = obj if isinstance(obj, (dict, list, tuple)) else getattr(obj, "fits", None)
    if isinstance(fits, (list, tuple)):
        fits = dict(enumerate(fits))
    for f in [*(fits.values() if isinstance(fits, dict) else ()), obj]:
        spec = getattr(f, "spec", None)
        if spec is not None:
            out.add(str(spec.law))
        dt = getattr(f, "datatree", None)
        if dt is None or "constant_data" not in dt.children:
            continue
        const = dt["constant_data"]
        for var in [*const.data_vars.values(), *const.coords.values()]:
            if var.dtype.kind in "OUS":
                out.update(str(v) for v in np.unique(var.values.astype(str)))
    if isinstance(fits, dict):
        out.update(k for k in fits if isinstance(k, str))
    return out


def energy_unit(E) -> tuple[float, str]:
    """(factor, unit) of the energies of a figure, chosen by their range: µJ for a campaign
    of drops (below 10 mJ), mJ below 10 J, J above."""
    top = float(np.nanmax(E))
    if top < 1e-2:
        return 1e6, "µJ"
    if top < 10:
        return 1e3, "mJ"
    return 1.0, "J"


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

    def handles(self, liquids=True) -> list:
        """Legend entries: a filled circle in each liquid's colour, each bed's marker filled
        in grey (the points are filled: the marker is what tells the beds apart)."""
        from matplotlib.lines import Line2D

        def dot(marker, colour, label):
            return Line2D([], [], ls="", marker=marker, ms=6, color=colour, label=label)

        out = [dot("o", c, n) for n, c in self.colours.items()] if liquids else []
        return out + [dot(m, BED_COLOUR, n) for n, m in self.markers.items()]

    def scatter(self, ax, x, y, liquids, grains) -> None:
        """The points (x, y), one collection per liquid and bed in its colour and marker."""
        for liq, bed in sorted(set(zip(liquids, grains))):
            keep = (liquids == liq) & (grains == bed)
            ax.scatter(
                x[keep],
                y[keep],
                s=20,
                color=self.colours[liq],
                marker=self.markers[bed],
                edgecolors="white",
                linewidths=0.3,
                zorder=3,
            )

    def legend(self, where, extra=(), liquids=True) -> None:
        """Legend beside an axes, or on the right of a figure of many panels: the liquids'
        colours, the beds' markers, then ``extra`` entries (what the lines and bands are)."""
        kw = dict(handles=[*self.handles(liquids), *extra], fontsize=8, frameon=False)
        if hasattr(where, "_crater_grid"):  # a fixed grid: placed by grid.finish
            from .grid import finish

            finish(where, where.legend(loc="upper left", borderaxespad=0, **kw))
        elif hasattr(where, "legends"):  # a figure (its panels keep their own room)
            where.legend(loc="outside right upper", **kw)
        else:
            where.legend(loc="upper left", bbox_to_anchor=(1.02, 1), **kw)


def continuous_observables(fit) -> list:
    """The fit's positive observables (the sizes and E*; a user's observable
    read from a file where it is no longer registered is one too)."""
    return [
        b
        for b in fit.spec.observables
        if getattr(ph.OBSERVABLES.get(b), "family", ph.observables.POSITIVE)
        == ph.observables.POSITIVE
    ]


def size_observables(fit) -> list:
    """The fit's positive sizes measured per impact (every continuous block but E*)."""
    return [b for b in continuous_observables(fit) if b != "Estar"]


def impacts(fit):
    """The campaign's impacts (constant_data) as arrays, and each impact's labels."""
    const = fit.datatree["constant_data"]
    x = ph.Impact(*(np.asarray(const[k].values, dtype=float) for k in ph.impact.FIELDS))
    return x, const["impact_liquid"].values.astype(str), const["impact_grain"].values.astype(str)


def observed(fit, block):
    """(impact index, observed values) of one observation block."""
    dt = fit.datatree
    idx = np.asarray(dt["constant_data"][f"{block}_impact"].values, dtype=int)
    return idx, np.asarray(dt["observed_data"][block].values, dtype=float)


def posterior_draws(fit, names, n=CURVE_DRAWS):
    """``n`` posterior draws (evenly spaced over all chains) of the named parameters."""
    post = fit.datatree["posterior"]
    flat = {k: np.asarray(post[k].values).reshape(-1) for k in names}
    pick = np.linspace(0, len(next(iter(flat.values()))) - 1, min(n, len(flat[names[0]])))
    return {k: v[pick.astype(int)] for k, v in flat.items()}


def tidy_log(ax):
    """Readable log axes: on an axis spanning under two decades the 2s and 5s are labelled
    too (and the 3s under one decade), in plain numbers (0.002, 0.005, 0.01); wider ones label
    powers of ten only, with unlabelled minor ticks at the 2s and 5s."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if axis.get_scale() != "log":
            continue
        if hi / lo < 100:
            subs = (2.0, 3.0, 5.0) if hi / lo < 10 else (2.0, 5.0)
            axis.set_minor_locator(LogLocator(subs=subs))
            axis.set_minor_formatter(plain)
            axis.set_major_formatter(plain)
        else:  # minor ticks at the 2s and 5s only: a figure of many panels draws fast
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
            axis.set_minor_formatter(NullFormatter())


@contextlib.contextmanager
def limits_once(axes):
    """Autoscaling held while a grid of panels is drawn, then done once: each band or
    scatter added to a panel otherwise rescales the panel and every panel sharing its axes
    (matplotlib keeps the limits current at every collection). The data limits are the
    same, so the panels' limits are those autoscaling gives."""
    axes = list(axes)
    for ax in axes:
        ax.set_autoscale_on(False)
    yield
    for ax in axes:
        ax.set_autoscale_on(True)
    for ax in axes:
        ax.autoscale_view()


def figure_axes(ax, plt):
    if ax is None:
        fig, ax = plt.subplots(figsize=(8.5, 4.5), constrained_layout=True)
        return fig, ax
    return ax.figure, ax


@contextlib.contextmanager
def quiet_arviz():
    """ArviZ's own deprecation notices (of pandas and xarray calls inside it) are not the
    user's to act on: silenced while it draws."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=FutureWarning, module="arviz_(plots|stats)")
        yield
