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
    compiled_model = model_transforms(problem)
    shear = Shear.of(compiled_model)
    assert shear is not None
    rng = np.random.default_rng(0)
    u = rng.normal(0, 0.5, (5, compiled_model.unravel_size))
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
    compiled_model = model_transforms(build_problem([folder], "sh"))
    assert Shear.of(compiled_model) is None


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


def test_pool_entries_from_the_command_line():
    from crater_infer.cli.options import pool_entries
    from crater_infer.models.crater import split_pool

    assert pool_entries("session,liquid") == ("session", "liquid")
    assert pool_entries("session:Dc,Dg,liquid") == ("session:Dc,Dg", "liquid")
    assert split_pool(("session:Dc,Dg", "liquid")) == (("liquid",), (("session", ("Dc", "Dg")),))


def test_a_scale_of_an_observable_the_fit_does_not_measure_is_refused(sessions):
    folder, _ = sessions
    with pytest.raises(ci.InputError, match="Dg"):
        build_problem([folder], "sh", pool=("session:Dg",), observables=("Dc",))
    with pytest.raises(ci.InputError, match="no column 'shift'"):
        build_problem([folder], "sh", pool=("shift:Dc",))


@pytest.fixture(scope="module")
def drifted(tmp_path_factory):
    """Session s2 measures D_c 10% large (a camera recalibrated); its fit pooling the
    D_c scale by session, saved."""
    tmp = tmp_path_factory.mktemp("drift")
    folder, _ = own_lab(tmp, drift={"s2": 1.10}, name="drift")
    # at target_accept 0.95, as the fit advises where it diverges: with three sessions the
    # spread's upper tail (tau 0.1 to 0.3, its median 0.07) narrows the sessions' offsets
    # to a neck that NUTS at the default 0.85 enters on some seeds (23 divergences on one
    # seed in 12 here, 0 to 2 on the others; at 0.95, 0 or 1 on each of 8)
    result = ci.fit(folder, "sh", pool=("session:Dc",), sensitivity=False, target_accept=0.95)
    result.save(tmp / "drift.nc")
    return folder, result, tmp / "drift.nc"


@pytest.mark.slow
def test_a_pooled_measurement_scale_recovers_one_sessions_drift(drifted):
    _, result, _ = drifted
    post = result.datatree.posterior
    scale = post["scale_Dc_session"]
    ratio = np.log(scale.sel(session="s2") / scale.sel(session="s1")).values.ravel()
    # the drift within 4 posterior sds, and s2 told apart from s1 (about 7 sds)
    assert abs(ratio.mean() - np.log(1.10)) <= 4 * ratio.std()
    assert np.quantile(ratio, 0.03) > 0
    d = result.diagnostics
    assert d.divergences <= 10 and d.max_r_hat < 1.05
    assert {"tau_scale_Dc_session", "scale_Dc_session[s2]"} <= set(result.parameters)


@pytest.mark.slow
def test_a_saved_scale_pooled_fit_predicts_with_the_groups_scale(drifted):
    folder, result, path = drifted
    from crater_infer.workflows.predict_table import one_impact

    loaded = ci.load_fit(path)
    assert loaded.spec.scales == (("session", ("Dc",)),)
    oil = ci.get_liquid("tap-water", {"tap-water": {"rho": 998.0, "sigma": 0.072, "eta": 1e-3}})
    bed = ci.get_grain("glass-90um")
    new = one_impact(oil, bed, 3e-3, h=0.3)
    plain = loaded.predict(new)
    assert any("new session" in n for n in plain.notes)
    s2 = loaded.predict(new.assign_coords(session=("impact", ["s2"])))
    s1 = loaded.predict(new.assign_coords(session=("impact", ["s1"])))
    # the law's curve is the group's truth; a new measurement by s2 carries its scale
    assert float(s2.summary["Dc_curve_median"][0]) == pytest.approx(
        float(s1.summary["Dc_curve_median"][0]), rel=1e-12
    )
    assert float(s2.summary["Dc_median"][0]) > float(s1.summary["Dc_median"][0])
    loaded.ensure_problem()  # the rebuilt model holds the scale too
    assert loaded.problem.spec.scales == (("session", ("Dc",)),)


def test_a_report_of_pooled_fits_is_written(sessions, tmp_path, capsys):
    # every figure of the report, the sensitivity one among them, on fits pooled by session
    from .helpers import run_cli

    folder, _ = sessions
    fits = []
    for law in ("sh", "quarter"):
        path = tmp_path / f"{law}.nc"
        ci.fit(folder, law, method="laplace", draws=400, pool=("session",)).save(path)
        fits.append(str(path))
    status, _, err = run_cli(capsys, ["report", "--fits", *fits, "--out", str(tmp_path / "r.html")])
    assert status == 0, err
    text = (tmp_path / "r.html").read_text()
    assert "<td>C_session[s2]</td>" in text and "<td>tau_session</td>" in text
