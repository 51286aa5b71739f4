"""Budgets from accuracy: NUTS stops at its Monte Carlo target; pointwise groups stay bounded."""

import numpy as np
import pytest

from crater_infer import fit
from crater_infer.comparison import loo_with_refits
from crater_infer.inference import build_problem, datatree, transforms
from crater_infer.inference.compiles import compiles

from .helpers import campaign


@pytest.mark.slow
def test_nuts_stops_once_the_monte_carlo_error_is_met_with_the_same_first_draws(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=5)
    full = fit(ds, "sh", chains=4, draws=1000, warmup=200, seed=3, mcse=None)
    # a loose target (MCSE below half the sd: ESS of 4) is met as soon as R-hat < 1.01
    early = fit(ds, "sh", chains=4, draws=1000, warmup=200, seed=3, mcse=0.5)
    drawn = early.datatree.posterior.sizes["draw"]
    assert drawn in (250, 500, 750)
    assert early.datatree.attrs["draws"] == drawn and early.datatree.attrs["max_draws"] == 1000
    assert early.diagnostics.max_r_hat < 1.01
    for k in ("C", "beta"):
        np.testing.assert_array_equal(
            early.datatree.posterior[k].values, full.datatree.posterior[k].values[:, :drawn]
        )
    # a target no budget meets draws them all, and says so through the reported error
    strict = fit(ds, "sh", chains=4, draws=1000, warmup=200, seed=3, mcse=0.001)
    assert strict.datatree.posterior.sizes["draw"] == 1000
    assert strict.diagnostics.max_mcse_over_sd > 0.001
    # the default meets its target: every parameter's MCSE below 2% of its sd
    default = fit(ds, "sh", seed=3)
    assert default.diagnostics.max_mcse_over_sd < 0.025
    assert default.datatree.posterior.sizes["draw"] <= 1000


@pytest.mark.slow
def test_a_fit_stopped_at_another_draw_count_compiles_nothing_new(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=6)
    fit(ds, "sh", chains=4, draws=1000, warmup=200, seed=1, mcse=None)
    with compiles() as count:
        early = fit(ds, "sh", chains=4, draws=1000, warmup=200, seed=2, mcse=0.5)
    assert early.datatree.posterior.sizes["draw"] < 1000
    assert count.count == 0, f"{count.count} compilations"


def test_predictive_draws_do_not_depend_on_the_chunking(tmp_path, monkeypatch):
    ds, _ = campaign(tmp_path, seed=8)
    kwargs = dict(method="laplace", chains=2, draws=60, seed=4, prior_draws=30)
    whole = fit(ds, "quarter", **kwargs).datatree
    monkeypatch.setattr(transforms, "CHUNK_VALUES", 7 * 200)  # a few draws per call
    parts = fit(ds, "quarter", **kwargs).datatree
    for group in ("log_likelihood", "posterior_predictive", "prior_predictive"):
        for name in whole[group].data_vars:
            np.testing.assert_array_equal(whole[group][name].values, parts[group][name].values)


def test_pointwise_groups_keep_every_kth_draw_beyond_their_budget(tmp_path, monkeypatch):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=9)
    n = int(ds.sizes["impact"])
    width = build_problem(ds, "sh").obs["Dc"].shape[0]  # padded
    monkeypatch.setattr(datatree, "POINTWISE_VALUES", 200 * width)  # k = 4 for 2 x 400 draws
    result = fit(ds, "sh", method="laplace", chains=2, draws=400, seed=1)
    dt = result.datatree
    k = dt.attrs["pointwise_thinning"]
    assert k == 4
    assert dt.posterior.sizes["draw"] == 400
    for group in ("log_likelihood", "posterior_predictive"):
        assert dt[group].sizes["draw"] == len(range(0, 400, k))
        np.testing.assert_array_equal(dt[group]["draw"].values, np.arange(0, 400, k))
        assert dt[group]["Dc"].shape[-1] == n
    # the kept draws are the posterior's: their log likelihood is recomputed exactly
    from crater_infer.inference import pointwise_log_likelihood

    kept = {v: np.asarray(dt.posterior[v].values)[:, ::k].reshape(-1) for v in result.transforms.z}
    again = pointwise_log_likelihood(result, kept)["Dc"]
    np.testing.assert_allclose(
        again, dt.log_likelihood["Dc"].values.reshape(-1, n), rtol=1e-12, atol=1e-12
    )
    assert np.isfinite(loo_with_refits(result).elpd_loo)
