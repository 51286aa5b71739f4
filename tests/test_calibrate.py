"""Calibration and batches: SBC passes where the model is right and fails where it is not;
batch fits are the one-by-one fits; a batch survives a worker that dies."""

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from crater_infer import cli, fit
from crater_infer.errors import InputError
from crater_infer.workflows.batch import _fit_task, fit_many, run_batch
from crater_infer.workflows.calibrate import calibrate

from .helpers import campaign

SBC = dict(observables=("Dc",), workers=0, chains=2, draws=300)


@pytest.mark.slow
def test_sbc_of_sh_passes_and_the_miscalibrated_settings_fail():
    right = calibrate("sh", 30, method="nuts", **SBC)
    assert set(right.summary["parameters"]) == {"C", "beta", "sigma_Dc"}
    # the verdict passes a calibrated model 95% of the time: on another CPU's floating point
    # it may not; asserted instead at a 99.99% level: each rank ECDF within 0.43 of the
    # uniform one (Dvoretzky-Kiefer-Wolfowitz-Massart: exceeded with probability
    # 2 exp(-2 n 0.43^2) = 3e-5 a parameter at n = 30), and each 90% interval's coverage
    # within 0.22 of 0.9 (4 binomial sds)
    for p in right.summary["parameters"].values():
        assert p["ecdf_excursion"] < 0.43, right.table()
        assert abs(p["coverage"]["0.9"] - 0.9) < 0.22
    ranks = right.dataset["rank"].values
    assert ranks.shape == (30, 3) and ranks.min() >= 0 and ranks.max() <= 99

    noisy = calibrate("sh", 30, method="laplace", noise_scale=1.5, **SBC)  # scatters more
    assert not noisy.summary["parameters"]["sigma_Dc"]["passed"]
    narrow = calibrate("sh", 30, method="laplace", prior_scale=4.0, **SBC)  # 4x narrower
    assert not narrow.passed


def test_calibrate_command_writes_its_report_and_refuses_an_existing_folder(tmp_path, capsys):
    out = tmp_path / "sbc"
    argv = ["calibrate", "--model", "sh", "--n", "10", "--method", "laplace", "--observables", "Dc"]
    argv += ["--workers", "0", "--draws", "200", "--out", str(out), "--json"]
    status = cli.main(argv)
    summary = json.loads(capsys.readouterr().out)
    assert status in (0, 3)  # ten simulations pass or fail by chance: both are reported
    assert summary["n_ok"] == 10 and set(summary["parameters"]) == {"C", "beta", "sigma_Dc"}
    assert sorted(p.name for p in out.iterdir()) == [
        ".crater-infer",
        "coverage.png",
        "ecdf.png",
        "sbc.nc",
        "summary.json",
    ]
    assert cli.main(argv) == 2 and "exists" in capsys.readouterr().err
    assert cli.main([*argv[:-3], "--prior-scale", "-1", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def _campaigns(tmp_path, n=3):
    return [campaign(tmp_path, keep=("Dc",), seed=30 + k, name=f"c{k}")[0] for k in range(n)]


def test_batch_fits_are_the_one_by_one_fits(tmp_path):
    _campaigns(tmp_path)
    paths = [tmp_path / f"c{k}" for k in range(3)]
    kw = dict(method="laplace", chains=2, draws=200, seed=3)
    batch = fit_many(paths, "sh", out=tmp_path / "fits", **kw)
    assert [Path(r["campaign"]).name for r in batch["campaigns"]] == ["c0", "c1", "c2"]
    for path, row in zip(paths, batch["campaigns"]):
        alone = fit(path, "sh", **kw)
        for name, p in alone.parameters.items():
            assert row["parameters"][name]["mean"] == p["mean"]
            assert row["parameters"][name]["sd"] == p["sd"]
    assert sorted(p.name for p in (tmp_path / "fits").iterdir()) == [
        ".crater-infer",  # the manifest: what --force may replace
        "c0.nc",
        "c1.nc",
        "c2.nc",
        "summary.json",
    ]
    # padded wider (as a batch pads each campaign to its largest), the posterior is the same:
    # to rounding, which the mode's central differences of values (sums of other lengths)
    # lift to about 1e-9 sd
    wide = fit(paths[0], "sh", widths={"impact": 300, "Dc": 300}, **kw)
    alone = fit(paths[0], "sh", **kw)
    assert wide.problem.obs["Dc"].shape[0] > alone.problem.obs["Dc"].shape[0]
    for name, p in alone.parameters.items():
        assert abs(wide.parameters[name]["mean"] - p["mean"]) < 1e-7 * p["sd"], name


def test_fit_many_refuses_a_bad_campaign_before_fitting_any(tmp_path, capsys):
    _campaigns(tmp_path, 1)
    bad = tmp_path / "bad.csv"
    bad.write_text("liquid,grain,D [mm],h [cm],Dc [mm]\nwatr,glass-90um,3.1,5,7.6\n")
    status = cli.main(
        ["fit-many", str(tmp_path / "c0"), str(bad), "--model", "sh", "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err
    assert status == 2 and "watr" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def _dies_once(task):
    """A fit whose worker is killed the first time it runs it (a marker file says so)."""
    marker = Path(task[3]).with_suffix(".died")
    if task[0].endswith("c1") and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return _fit_task(task)


@pytest.mark.slow
def test_a_worker_killed_mid_batch_loses_nothing_and_the_retry_is_recorded(tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests
    _campaigns(tmp_path)
    kw = dict(method="laplace", chains=2, draws=200, seed=3)
    tasks = [(str(tmp_path / f"c{k}"), "sh", kw, str(tmp_path / f"c{k}.nc")) for k in range(3)]
    batch = run_batch(_dies_once, tasks, workers=2)
    assert batch.workers == 2
    assert (tmp_path / "c1.died").exists()  # the worker was killed while fitting c1
    assert [r["task"] for r in batch.retried] == [1] and batch.retried[0]["times"] >= 1
    alone = [_fit_task((c, m, k, None)) for c, m, k, _ in tasks]  # here, one by one
    for got, want in zip(batch.results, alone):
        assert got["campaign"] == want["campaign"]
        np.testing.assert_array_equal(
            [v["mean"] for v in got["parameters"].values()],
            [v["mean"] for v in want["parameters"].values()],
        )


def test_a_fit_without_pointwise_groups_keeps_the_draws_and_refuses_a_comparison(tmp_path):
    # what calibration's fits keep: the same draws, no log likelihood or predictive groups
    ds, _ = campaign(tmp_path, keep=("Dc",))
    kw = dict(method="laplace", draws=200, seed=1)
    full, lean = fit(ds, "sh", **kw), fit(ds, "sh", pointwise=False, **kw)
    assert "log_likelihood" in full.datatree.children
    for group in ("log_likelihood", "posterior_predictive", "prior", "prior_predictive"):
        assert group not in lean.datatree.children
    for name in full.parameters:
        assert lean.parameters[name]["mean"] == full.parameters[name]["mean"]
    from crater_infer.comparison.loo import loo_with_refits

    with pytest.raises(InputError, match="pointwise=False"):
        loo_with_refits(lean)


@pytest.mark.slow
def test_sbc_of_a_pooled_model_draws_each_groups_level_and_ranks_it(tmp_path, capsys):
    # three sessions of the lab campaign, a D_c scale pooled by session: each simulation
    # draws tau and the sessions' scales from their population, simulates with them, and
    # ranks them beside the constants; the fitted scales follow the drawn ones
    from .helpers import own_lab

    folder, _ = own_lab(tmp_path)
    out = tmp_path / "sbc"
    argv = ["calibrate", "--design", str(folder), "--observables", "Dc", "--pool", "session:Dc"]
    argv += ["--n", "10", "--workers", "0", "--chains", "2", "--draws", "300"]
    status = cli.main([*argv, "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert status in (0, 3) and summary["n_ok"] == 10
    levels = [f"scale_Dc_session[s{k}]" for k in (1, 2, 3)]
    assert set(summary["parameters"]) == {"C", "beta", "sigma_Dc", "tau_scale_Dc_session", *levels}
    import xarray as xr

    ds = xr.open_dataset(out / "sbc.nc")
    truth = ds["truth"].sel(parameter=levels).values.ravel()
    mean = ds["mean"].sel(parameter=levels).values.ravel()
    assert np.ptp(truth) > 0.02 and np.corrcoef(truth, mean)[0, 1] > 0.5
    ds.close()


def test_sbc_of_a_pooled_prefactor_with_e_star_observed_is_refused(tmp_path):
    from .helpers import DATA

    with pytest.raises(InputError, match="pooled prefactor with E"):
        calibrate("sh", 10, design=DATA / "examples" / "lab-campaign", pool=("session",))
