"""NetCDF written without importing Dask.

xarray asks Dask which scheduler is active before it writes a file (``get_dask_scheduler``
in ``xarray.backends.locks``, also bound in ``xarray.backends.writers``), importing Dask
and distributed when they are installed: about 0.4 s of a fit's command. The answer
matters only for Dask arrays, and none exists unless Dask has been imported, so until
then the question is answered "none" while the file is written. Known to hold for xarray
2026.12 (the function is private: a test fails loudly if an upgrade moves it, and the
write then takes xarray's own path).
"""

import sys
from typing import Any

MODULES = ("xarray.backends.locks", "xarray.backends.writers")


def to_netcdf(data, path) -> None:
    """``data.to_netcdf(path)`` (a Dataset or DataTree), Dask imported only if it already is."""
    import importlib

    if "dask" in sys.modules:
        data.to_netcdf(path)
        return
    modules: list[Any] = [importlib.import_module(m) for m in MODULES]
    held = [(m, m.get_dask_scheduler) for m in modules if hasattr(m, "get_dask_scheduler")]
    for module, _ in held:
        module.get_dask_scheduler = _no_scheduler
    try:
        data.to_netcdf(path)
    finally:
        for module, real in held:
            module.get_dask_scheduler = real


def _no_scheduler(get=None, collection=None):
    return None
