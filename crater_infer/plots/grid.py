"""The grid of panels every many-panel figure is drawn on (one per liquid, bed, constant
or pair of them)."""


def panels(n, most_columns, size, *, sharex=True, sharey=True, margin=(1.8, 0.6)):
    """A grid of ``n`` panels of ``size`` inches each, at most ``most_columns`` wide, with
    ``margin`` inches (width, height) for the legends and titles around them."""
    import matplotlib.pyplot as plt

    rows = -(-n // min(most_columns, n))
    cols = -(-n // rows)  # as few spare panels as the rows allow: 4 panels as 2 x 2, not 3 + 1
    return plt.subplots(
        rows,
        cols,
        figsize=(size[0] * cols + margin[0], size[1] * rows + margin[1]),
        sharex=sharex,
        sharey=sharey,
        squeeze=False,
        constrained_layout=True,
    )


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
