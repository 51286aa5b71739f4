"""The package's one progress bar: tqdm's text bar where one is asked for, else nothing."""


class _NoBar:
    """A bar that draws nothing (no progress asked for)."""

    def update(self, n=1):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def progress_bar(show: bool, total: int, desc: str, unit: str = "it", leave: bool = True):
    """A bar of ``total`` steps (``update(n)``, ``close()``, or used as a context manager)
    where ``show``; one that draws nothing otherwise (tqdm is then not imported)."""
    if not show:
        return _NoBar()
    from tqdm.auto import tqdm  # imported quietly with the package (config)

    return tqdm(total=total, desc=desc, unit=unit, leave=leave)
