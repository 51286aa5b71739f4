import pytest  # noqa: E402

import crater_infer  # noqa: F401  (switches JAX to float64 before any test builds arrays)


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
