"""Imports put off until first use (crater_infer.base.deferred): each still works when used."""

import subprocess
import sys

import pytest

from crater_infer.base import deferred

RUN = (
    "import sys, numpy as np; import crater_infer, numpyro;"
    "print(type(sys.modules[{name!r}]).__name__);"
    "{use};"
    "print(type(sys.modules[{name!r}]).__name__)"
)
USES = {
    "scipy.fft": "import scipy.fft; assert np.allclose(scipy.fft.rfft(np.ones(4)), [4, 0, 0])",
    "scipy.sparse.linalg": (
        "import scipy.sparse, scipy.sparse.linalg as la;"
        "assert np.allclose(la.spsolve(scipy.sparse.eye(3, format='csr'), np.ones(3)), 1)"
    ),
}


@pytest.mark.parametrize("name", deferred.DEFERRED)
def test_a_deferred_module_loads_at_its_first_use(name):
    """NumPyro (and JAX's sparse arrays) import it without running it; the first use of a
    name loads it whole, as an ordinary module."""
    code = RUN.format(name=name, use=USES[name])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["_LazyModule", "module"]


def test_numpyros_autocorrelation_still_uses_scipys_fft():
    import numpy as np
    from numpyro.diagnostics import autocorrelation

    x = np.random.default_rng(0).normal(size=64)
    centred = x - x.mean()
    expected = np.correlate(centred, centred, "full")[63:] / (centred @ centred)
    np.testing.assert_allclose(autocorrelation(x), expected, atol=1e-12)


def test_nothing_already_imported_is_deferred(monkeypatch):
    monkeypatch.setattr(sys, "meta_path", list(sys.meta_path))
    deferred.defer_imports(["json"])  # imported long ago
    assert not any(isinstance(f, deferred._Finder) for f in sys.meta_path)
