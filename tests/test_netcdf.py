"""A fit's NetCDF written without importing Dask, and read back the same."""

import sys

import numpy as np
import xarray as xr

from crater_infer.base import netcdf


def _refuse(get=None, collection=None):
    raise AssertionError("xarray asked Dask for its scheduler")


def test_netcdf_is_written_without_asking_dask_and_reads_back_the_same(tmp_path, monkeypatch):
    import importlib

    for name in netcdf.MODULES:  # xarray's private function, where the package expects it
        module = importlib.import_module(name)
        assert hasattr(module, "get_dask_scheduler"), f"{name} moved get_dask_scheduler"
        monkeypatch.setattr(module, "get_dask_scheduler", _refuse)
    monkeypatch.delitem(sys.modules, "dask", raising=False)
    tree = xr.DataTree.from_dict(
        {"posterior": xr.Dataset({"C": (("chain", "draw"), np.arange(6.0).reshape(2, 3))})}
    )
    netcdf.to_netcdf(tree, tmp_path / "f.nc")
    back = xr.open_datatree(tmp_path / "f.nc")
    assert back.identical(tree)
    for name in netcdf.MODULES:  # put back as it was
        assert importlib.import_module(name).get_dask_scheduler is _refuse
