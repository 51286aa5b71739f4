import os
import shutil
import tempfile

import pytest

import crater_infer  # noqa: F401  (switches JAX to float64 before any test builds arrays)

_CACHE = []


def pytest_configure(config):
    """The compiled-program cache of a test session: a temporary folder of its own (never
    the user's), shared by the session's processes (the command-line tests' too)."""
    if "CRATER_INFER_TEST_CACHE" in os.environ:  # a folder kept between sessions, if asked
        folder = os.environ["CRATER_INFER_TEST_CACHE"]
    elif "PYTEST_XDIST_WORKER" in os.environ:  # a worker process: its controller's folder
        folder = os.environ["CRATER_INFER_JAX_CACHE"]
    else:
        folder = tempfile.mkdtemp(prefix="crater-infer-test-cache-")
        _CACHE.append(folder)
    os.environ["CRATER_INFER_JAX_CACHE"] = folder
    _own_folders()
    # the suite's many small reports draw in their own process (a drawing process each
    # would cost its imports); tests/test_figure_stream.py draws beside the fits
    os.environ.setdefault("CRATER_INFER_FIGURES_BESIDE", "0")
    # the session's workers share the cores already: each samples and predicts on one
    # (tests/test_parallel.py, test_compile_once.py and test_hostile_resources.py run the
    # two-core paths themselves)
    if (getattr(config.option, "numprocesses", None) or 0) != 0:
        os.environ.setdefault("CRATER_INFER_CORES", "1")


FOLDERS = {  # what matplotlib, Jupyter and IPython would otherwise write under HOME
    "MPLCONFIGDIR": "matplotlib",
    "JUPYTER_CONFIG_DIR": "jupyter-config",
    "JUPYTER_DATA_DIR": "jupyter-data",
    "JUPYTER_RUNTIME_DIR": "jupyter-runtime",
    "IPYTHONDIR": "ipython",
}


def _own_folders() -> None:
    """matplotlib's, Jupyter's and IPython's folders in a temporary folder of the session
    (its workers' and kernels' too), so a test run writes nothing under HOME."""
    if "PYTEST_XDIST_WORKER" in os.environ and "MPLCONFIGDIR" in os.environ:
        return  # a worker: its controller's folders
    root = tempfile.mkdtemp(prefix="crater-infer-test-home-")
    _CACHE.append(root)
    for variable, name in FOLDERS.items():
        os.environ[variable] = os.path.join(root, name)
        os.makedirs(os.environ[variable])


def pytest_unconfigure(config):
    for folder in _CACHE:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session")
def dc_fit(tmp_path_factory):
    """A campaign simulated from sh (the small design, D_c only), its Laplace fit of sh,
    and that fit saved: (folder, fit, fit file). Tests that only read it share it."""
    from crater_infer import fit

    from .helpers import campaign

    tmp = tmp_path_factory.mktemp("dc_fit")
    campaign(tmp, keep=("Dc",), seed=21)
    result = fit(tmp / "c", "sh", method="laplace", draws=1000)
    result.save(tmp / "sh.nc")
    return tmp / "c", result, tmp / "sh.nc"


def pytest_collection_modifyitems(config, items):
    """The slow tests first (stable: each group keeps its order), so that the workers of a
    pytest-xdist session end on short tests and finish together, not one long test last."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
