"""Partially pooled fits: NUTS's sheared coordinates keep the posterior and lose the funnel."""

import numpy as np
import pytest

import crater_infer as ci
from crater_infer.inference.coordinates import Shear
from crater_infer.inference.problem import build_problem
from crater_infer.inference.transforms import model_transforms

from .helpers import own_lab


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """Three sessions of the own-materials campaign, with no session effect."""
    folder, truth = own_lab(tmp_path_factory.mktemp("sessions"))
    return folder, truth


def test_the_shear_is_a_bijection_with_unit_jacobian_and_the_models_potential(sessions):
    folder, _ = sessions
    problem = build_problem([folder], "sh", pool=("session",))
    info = model_transforms(problem)
    shear = Shear.of(info)
    assert shear is not None
    rng = np.random.default_rng(0)
    u = rng.normal(0, 0.5, (5, info.unravel_size))
    v = shear.to_sampler(u)
    np.testing.assert_allclose(shear.to_model(v), u, rtol=0, atol=1e-13)
    for row in v:
        assert np.linalg.det(shear.jacobian(row)) == pytest.approx(1.0, abs=1e-12)
    # the Jacobian is the map's own derivative (central differences)
    h, row = 1e-6, v[0]
    numeric = np.stack(
        [
            (shear.to_model(row + h * e) - shear.to_model(row - h * e)) / (2 * h)
            for e in np.eye(row.size)
        ],
        axis=1,
    )
    np.testing.assert_allclose(shear.jacobian(row), numeric, atol=1e-8)


def test_no_shear_without_pooling(sessions):
    folder, _ = sessions
    info = model_transforms(build_problem([folder], "sh"))
    assert Shear.of(info) is None


@pytest.mark.slow
def test_a_pooled_fit_of_three_sessions_mixes_at_default_settings(sessions):
    folder, truth = sessions
    result = ci.fit(folder, "sh", pool=("session",), sensitivity=False)
    d = result.diagnostics
    steps = float(np.mean(result.datatree["sample_stats"]["n_steps"].values))
    # in the model's own coordinates: 13 divergences, 135 leapfrog steps an iteration,
    # tau's bulk ESS 268; sheared, 0-1 divergences and about 20 steps on every seed tried
    assert d.divergences <= 10 and steps < 60, (d.divergences, steps)
    assert d.max_r_hat < 1.05 and d.min_ess_bulk > 150
    C = result.datatree.posterior["C"].values
    assert np.quantile(C, 0.0001) < truth["C"] < np.quantile(C, 0.9999)
