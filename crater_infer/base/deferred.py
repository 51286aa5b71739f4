"""Imports put off until first use, for modules that other libraries import and rarely call.

NumPyro's ``diagnostics`` imports ``scipy.fft`` at module level for its autocorrelation,
which the package never calls (its chain statistics are ``inference/chain_stats.py``);
that import brings SciPy's special functions and linear algebra with it, 0.2-0.3 s of
every command that fits. Here ``scipy.fft`` is loaded by the standard library's
``importlib.util.LazyLoader``: ``import scipy.fft`` gives the module at once and runs its
code at the first use of one of its names, for any caller, so nothing changes but when the
cost is paid. Nothing is deferred where the module was imported already, or cannot be
found (NumPyro then uses NumPy's FFT, as it does without SciPy).
"""

import importlib.abc
import importlib.machinery
import importlib.util
import sys

DEFERRED = ("scipy.fft", "scipy.sparse.linalg")


class _Finder(importlib.abc.MetaPathFinder):
    """Finds the deferred modules as the import system would, with a lazy loader; it
    leaves ``sys.meta_path`` once it has found each of them."""

    def __init__(self, names):
        self.names = set(names)

    def find_spec(self, name, path, target=None):
        if name not in self.names:
            return None
        self.names.discard(name)
        if not self.names and self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = importlib.util.LazyLoader(spec.loader)
        return spec


def defer_imports(names=DEFERRED) -> None:
    """Defer the modules ``names`` (not imported yet) to their first use."""
    names = [n for n in names if n not in sys.modules]
    if names and not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder(names))
