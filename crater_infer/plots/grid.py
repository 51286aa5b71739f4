"""The grid of panels every many-panel figure is drawn on (one per liquid, bed, constant
or pair of them)."""

from dataclasses import dataclass


def panels(n, most_columns, size, *, sharex=True, sharey=True, margin=(1.8, 0.6), fixed=False):
    """A grid of ``n`` panels of ``size`` inches each, at most ``most_columns`` wide, with
    ``margin`` inches (width, height) for the legends and titles around them.

    ``fixed``: the panels at fixed places (:class:`Fixed`, the figure's legend and title
    placed by :func:`finish`) in place of a constrained layout, which lays out a figure of
    many log axes again at every drawing (about 0.9 s of a 15-panel figure's 3 s)."""
    import matplotlib.pyplot as plt

    rows = -(-n // min(most_columns, n))
    cols = -(-n // rows)  # as few spare panels as the rows allow: 4 panels as 2 x 2, not 3 + 1
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(size[0] * cols + margin[0], size[1] * rows + margin[1]),
        sharex=sharex,
        sharey=sharey,
        squeeze=False,
        constrained_layout=not fixed,
    )
    if fixed:
        grid = Fixed(rows, cols, size, sharey, spare=rows * cols > n)
        fig._crater_grid = grid  # type: ignore[attr-defined]  # read by finish()
        grid.apply(fig, legend=margin[0])
    return fig, axes


@dataclass
class Fixed:
    """A grid's margins in inches: room for tick labels and axis labels on the left and
    below, for each panel's title (and an upper panel's tick labels above spare panels)
    between rows, for the figure's title above and its legend on the right."""

    rows: int
    cols: int
    size: tuple
    sharey: bool
    spare: bool
    LEFT = 0.8
    BOTTOM = 0.6
    TOP = 0.6
    GAP = 0.1  # between the panels and the legend

    def apply(self, fig, legend):
        across = 0.15 if self.sharey else 0.6
        down = 0.3 + (0.35 if self.spare else 0.0)
        width = self.LEFT + self.cols * self.size[0] + (self.cols - 1) * across + legend
        height = self.BOTTOM + self.rows * self.size[1] + (self.rows - 1) * down + self.TOP
        fig.set_size_inches(width, height)
        fig.subplots_adjust(
            left=self.LEFT / width,
            right=1 - legend / width,
            bottom=self.BOTTOM / height,
            top=1 - self.TOP / height,
            wspace=across / self.size[0],
            hspace=down / self.size[1],
        )
        self.legend_width = legend


def finish(fig, legend=None, title=None, fontsize=10) -> None:
    """A fixed grid's title at its top and ``legend`` (a figure legend) beside its panels,
    the figure widened where the legend needs more room than was kept for it."""
    grid = getattr(fig, "_crater_grid", None)
    if grid is None:  # a constrained layout places them
        if title is not None:
            fig.suptitle(title, fontsize=fontsize)
        return
    if legend is not None:
        from matplotlib.backends.backend_agg import RendererAgg

        width, height = fig.get_size_inches()
        renderer = RendererAgg(width * fig.dpi, height * fig.dpi, fig.dpi)
        need = legend.get_window_extent(renderer).width / fig.dpi + 2 * Fixed.GAP
        if need > grid.legend_width:
            grid.apply(fig, legend=need)
        width, height = fig.get_size_inches()
        x = 1 - (grid.legend_width - Fixed.GAP) / width
        legend.set_bbox_to_anchor((x, 1 - Fixed.TOP / height), transform=fig.transFigure)
    if title is not None:
        height = fig.get_size_inches()[1]
        fig.suptitle(title, fontsize=fontsize, y=1 - 0.08 / height, va="top")


def label_panels(axes, n, xlabel, ylabel=None):
    """x labels on the bottom row, y labels (if any) on the first column; the spare panels
    of the grid hidden."""
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    rows, cols = axes.shape
    for c in range(cols):  # the lowest panel drawn in each column
        r = max(r for r in range(rows) if r * cols + c < n) if c < n else 0
        axes[r, c].set_xlabel(xlabel)
        axes[r, c].xaxis.set_tick_params(labelbottom=True)
    if ylabel is not None:
        for ax in axes[:, 0]:
            ax.set_ylabel(ylabel)
