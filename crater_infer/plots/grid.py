"""The grid of panels every many-panel figure is drawn on (one per liquid, bed, constant
or pair of them)."""


def panels(n, most_columns, size, *, sharex=True, sharey=True, margin=(1.8, 0.6)):
    """A grid of ``n`` panels of ``size`` inches each, at most ``most_columns`` wide, with
    ``margin`` inches (width, height) for the legends and titles around them."""
    import matplotlib.pyplot as plt

    cols = min(most_columns, n)
    rows = -(-n // cols)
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
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    if ylabel is not None:
        for ax in axes[:, 0]:
            ax.set_ylabel(ylabel)
