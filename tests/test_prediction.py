"""Prediction from fits: a conjugate closed form, coverage of new impacts, stacking over
laws, and the command line's contract and refusals."""

import csv
import json
import math

import numpy as np
import pytest
from scipy import stats

import crater_infer as ci
from crater_infer import fit, load_campaign
from crater_infer.campaign.simulate import simulate, write_campaign
from crater_infer.cli import main
from crater_infer.inference.findings import Diagnosis
from crater_infer.workflows.predict_table import one_impact

from .closed_forms import CONJUGATE_PRIORS, PRIORS, conjugate_posterior
from .helpers import DATA, campaign, sh_log_pi

LEVEL = 0.94
Z = stats.norm.ppf((1 + LEVEL) / 2)


def run(capsys, *argv):
    try:
        status = main(list(argv))
    except SystemExit as exit_:
        status = exit_.code
    out = capsys.readouterr()
    return status, out.out, out.err


def test_the_predictive_interval_of_a_conjugate_model_is_the_closed_form(tmp_path):
    # log D_c / D = ln C + beta ln Pi + noise of known sd: the posterior of (ln C, beta) is
    # Gaussian, and so is the predictive of a new log D_c (the Student-t of unknown
    # scatter with its degrees of freedom infinite): mean x'm, variance x'Sx + sigma^2
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=12)
    ds = ds.drop_vars("Dc_err")
    sigma = CONJUGATE_PRIORS["sigma_Dc"]["value"]
    m, _ = conjugate_posterior(ds, (math.log(1.8), 0.2), (0.3, 0.05), sigma)
    x = sh_log_pi(ds)
    X = np.column_stack([np.ones_like(x), x])
    P0 = np.diag(1 / np.array([0.3, 0.05]) ** 2)
    S = np.linalg.inv(P0 + X.T @ X / sigma**2)
    result = fit(ds, "sh", method="laplace", priors=CONJUGATE_PRIORS, draws=2000)
    new = one_impact(ci.get_liquid("ethanol"), ci.get_grain("glass-427um"), 2.4e-3, h=0.8)
    got = result.predict(new, level=LEVEL, draws=8000)
    row = got.summary.iloc[0]
    xn = np.array([1.0, float(sh_log_pi(new)[0])])
    mean = math.log(2.4e-3) + xn @ m
    sd_curve = math.sqrt(xn @ S @ xn)
    sd_new = math.sqrt(sd_curve**2 + sigma**2)
    # Monte Carlo error of a 97% quantile of 8000 draws: about 0.03 sd
    assert abs(math.log(row["Dc_median"]) - mean) < 0.05 * sd_new
    assert abs(math.log(row["Dc_low"]) - (mean - Z * sd_new)) < 0.1 * sd_new
    assert abs(math.log(row["Dc_high"]) - (mean + Z * sd_new)) < 0.1 * sd_new
    assert abs(row["Dc_log_mean"] - mean) < 0.05 * sd_new
    assert abs(row["Dc_log_sd"] - sd_new) < 0.05 * sd_new
    assert abs(math.log(row["Dc_curve_low"]) - (mean - Z * sd_curve)) < 0.1 * sd_curve
    assert abs(math.log(row["Dc_curve_high"]) - (mean + Z * sd_curve)) < 0.1 * sd_curve
    draws = got.draws
    assert draws["Dc"].shape == (8000, 1) and draws["Dc"].attrs["units"] == "m"
    assert "noiseless" in draws["Dc_curve"].attrs["meaning"]


FLAT = {  # wide enough to be flat where the likelihood lives: ln C and beta uniform,
    # ln sigma uniform (the Jeffreys prior 1/sigma)
    "C": {"dist": "lognormal", "loc": math.log(1.8), "scale": 50.0},
    "beta": {"dist": "normal", "loc": 0.2, "scale": 50.0},
    "sigma_Dc": {"dist": "lognormal", "loc": math.log(0.05), "scale": 50.0},
}


@pytest.mark.slow
def test_with_the_scatter_unknown_the_predictive_is_the_closed_form_student_t(tmp_path):
    # log D_c / D = ln C + beta ln Pi + N(0, sigma^2) with flat priors on ln C, beta and
    # ln sigma: the predictive of a new log D_c is Student-t with n - 2 degrees of freedom,
    # centre x'b and scale s sqrt(1 + x'(X'X)^-1 x) (b least squares, s^2 = RSS / (n - 2)).
    # Eight impacts: t_6's 97% quantile is 2.31 scales against the Gaussian's 1.88
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=12)
    ds = ds.drop_vars("Dc_err").isel(impact=np.linspace(0, ds.sizes["impact"] - 1, 8).astype(int))
    x, y = sh_log_pi(ds), np.log(ds.Dc.values / ds.D.values)
    X = np.column_stack([np.ones_like(x), x])
    b, rss, *_ = np.linalg.lstsq(X, y, rcond=None)
    dof = len(y) - 2
    s2 = float(rss[0]) / dof
    result = fit(ds, "sh", priors=FLAT, chains=4, draws=4000, mcse=None, seed=5)
    assert result.diagnostics.divergences == 0
    new = one_impact(ci.get_liquid("ethanol"), ci.get_grain("glass-427um"), 2.4e-3, h=0.8)
    row = result.predict(new, level=LEVEL, draws=16000).summary.iloc[0]
    xn = np.array([1.0, float(sh_log_pi(new)[0])])
    centre = math.log(2.4e-3) + xn @ b
    scale = math.sqrt(s2 * (1 + xn @ np.linalg.inv(X.T @ X) @ xn))
    t = stats.t.ppf((1 + LEVEL) / 2, dof)
    # Monte Carlo error of t_6's 97% quantile at an ESS of some thousands: about 0.05 scale
    assert abs(math.log(row["Dc_median"]) - centre) < 0.1 * scale
    assert abs(math.log(row["Dc_low"]) - (centre - t * scale)) < 0.15 * scale
    assert abs(math.log(row["Dc_high"]) - (centre + t * scale)) < 0.15 * scale
    # the check can fail: a Gaussian predictive of the same scale is 0.43 scales narrower
    assert math.log(row["Dc_high"] / row["Dc_low"]) > 2 * (Z + 0.25) * scale


def test_the_intervals_of_new_impacts_cover_them_at_their_level(tmp_path):
    # fitted on the small design, predicted at the 498 impacts of another (other liquids
    # and beds), simulated from the same truth with new noise: the share inside the 94%
    # intervals is binomial about 0.94 (sd 0.011), so 0.88 to 0.99 is over 4 sd either side
    ds, _ = campaign(tmp_path, keep=("Dc", "dc"), seed=4)
    result = fit(ds, "sh", method="laplace", draws=1000)
    impacts, _, _ = simulate("sh", design="zhao2015", seed=99)
    write_campaign(tmp_path / "new", impacts, None, {"title": "new"})
    new = load_campaign(tmp_path / "new")
    got = result.predict(new, level=LEVEL)
    for name in ("Dc", "dc"):
        y = new[name].values
        seen = np.isfinite(y)
        s = got.summary[seen]
        inside = (y[seen] >= s[f"{name}_low"]) & (y[seen] <= s[f"{name}_high"])
        assert seen.sum() > 100
        assert 0.88 <= inside.mean() <= 0.99, (name, inside.mean(), seen.sum())


@pytest.fixture(scope="module")
def two_fits(tmp_path_factory):
    """sh and quarter fitted (Laplace, D_c only) to a campaign simulated from sh, saved."""
    tmp = tmp_path_factory.mktemp("predict")
    campaign(tmp, keep=("Dc",), seed=21)
    fits = {}
    for law in ("sh", "quarter"):
        f = fit(tmp / "c", law, method="laplace", priors=PRIORS[law], draws=1000)
        f.save(tmp / f"{law}.nc")
        fits[law] = f
    return tmp, fits


def test_stacking_gives_the_winner_and_uses_weights_given(two_fits):
    tmp, fits = two_fits
    new = one_impact(ci.get_liquid("water"), ci.get_grain("glass-90um"), 3.1e-3, h=0.5)
    stacked = ci.predict(list(fits.values()), new)
    assert stacked.weights["sh"] > 0.95
    alone = fits["sh"].predict(new)
    sd = alone.summary["Dc_log_sd"].iloc[0]
    median = stacked.summary["Dc_median"].iloc[0]
    assert abs(math.log(median / alone.summary["Dc_median"].iloc[0])) < 0.1 * sd
    by_hand = ci.predict(fits, new, weights={"sh": 0, "quarter": 3.0})
    assert by_hand.weights == {"sh": 0.0, "quarter": 1.0}
    assert set(by_hand.draws.model.values) == {"quarter"}
    quarter = fits["quarter"].predict(new).summary["Dc_median"].iloc[0]
    assert abs(math.log(by_hand.summary["Dc_median"].iloc[0] / quarter)) < 0.1 * sd
    half = ci.predict(fits, new, weights={"sh": 1, "quarter": 1}, draws=1000)
    assert list(half.draws.model.values).count("sh") == 500


def test_the_command_line_predicts_one_impact_and_a_plan(two_fits, capsys):
    tmp, _ = two_fits
    fits = ["--fit", str(tmp / "sh.nc"), "--fit", str(tmp / "quarter.nc")]
    status, out, err = run(
        capsys, "predict", *fits, "--liquid", "water", "--grain", "glass-90um", "--D",
        "3.1mm", "--h", "50cm", "--json",
    )  # fmt: skip
    assert status == 0, err
    got = json.loads(out)
    assert got["level"] == LEVEL and set(got["weights"]) == {"sh", "quarter"}
    dc = got["impacts"][0]["Dc"]
    assert dc["unit"] == "mm" and dc["low"] < dc["median"] < dc["high"]
    assert 5 < dc["median"] < 20  # millimetres
    # a plan in cm and mm with a measured column (allowed, ignored, said once)
    plan = tmp / "plan.csv"
    plan.write_text(
        "liquid,grain,D [mm],h [cm],Dc [mm],note\n"
        "water,glass-90um,3.1,50,11.0,first\n"
        "ethanol,glass-427um,2.0,120,,second\n"
    )
    out_csv = tmp / "predictions.csv"
    status, out, err = run(
        capsys, "predict", *fits, "--impacts", str(plan), "--out", str(out_csv), "--level",
        "0.9",
    )  # fmt: skip
    assert status == 0, err
    assert out.count("measured columns") == 1
    with out_csv.open() as f:  # its first line names crater_infer, as a plan's does
        assert f.readline().startswith("# crater_infer")
        rows = list(csv.DictReader(f))
    assert [r["note"] for r in rows] == ["first", "second"]
    assert rows[0]["h [cm]"] == "50" and rows[0]["Dc [mm]"] == "11.0"
    for r in rows:
        assert float(r["Dc_low [mm]"]) < float(r["Dc_median [mm]"]) < float(r["Dc_high [mm]"])
    # an existing --out without --force: refused, the file kept
    before = out_csv.read_bytes()
    status, out, err = run(capsys, "predict", *fits, "--impacts", str(plan), "--out", str(out_csv))
    assert status == 2 and "--force" in err and len(err.strip().splitlines()) == 1
    assert out_csv.read_bytes() == before
    # with --force, the package's own predictions file is replaced by the new predictions
    argv = ["predict", *fits, "--impacts", str(plan), "--out", str(out_csv), "--force"]
    status, out, err = run(capsys, *argv, "--level", "0.5")
    assert status == 0, err
    with out_csv.open() as f:
        f.readline()
        again = list(csv.DictReader(f))
    assert float(again[0]["Dc_high [mm]"]) < float(rows[0]["Dc_high [mm]"])  # 50% inside 90%


def test_bad_predictions_are_refused_in_one_line(two_fits, tmp_path, capsys):
    tmp, _ = two_fits
    sh = ["--fit", str(tmp / "sh.nc")]
    impact = ["--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm", "--h", "50cm"]
    # a fit of another campaign
    campaign(tmp_path, keep=("Dc",), seed=5, name="other")
    fit(tmp_path / "other", "sh", method="laplace", draws=200).save(tmp_path / "other.nc")
    cases = [
        ([*sh, "--fit", str(tmp_path / "other.nc"), *impact], "cannot be stacked"),
        ([*sh, "--liquid", "unobtainium", "--grain", "glass-90um", "--D", "3mm", "--h", "1m"],
         "unobtainium"),
        ([*sh, *impact, "--level", "1.5"], "level"),
        ([*sh, *impact, "--weights", "spreading=1"], "spreading"),
        ([*sh, *impact, "--C", "1.7"], "posterior"),
        ([*sh, "--liquid", "water"], "--grain"),
        ([*sh, *impact, "--out", str(tmp_path / "x.csv")], "--impacts"),
        (["--impacts", str(tmp_path / "plan.csv"), *impact], "--fit"),
    ]  # fmt: skip
    for argv, says in cases:
        status, out, err = run(capsys, "predict", *argv)
        assert status == 2, (argv, err)
        assert says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_a_handful_of_labels_leaves_a_and_phi_c_to_their_priors_and_says_so(tmp_path):
    impacts, _, _ = simulate("sh", design="small", seed=3)
    impacts = impacts.drop(columns=[c for c in impacts.columns if c.startswith(("dc", "Dg"))])
    keep = np.random.default_rng(0).choice(len(impacts), 6, replace=False)
    labels = impacts["morphology"].copy()
    labels[:] = ""
    labels.iloc[keep] = impacts["morphology"].iloc[keep]
    impacts["morphology"] = labels
    write_campaign(tmp_path / "few", impacts, None, {"title": "six labels"})
    result = fit(tmp_path / "few", "sh", method="laplace")
    found = result.diagnostics.sensitivity
    assert set(found) == {"C", "beta", "sigma_Dc", "A", "phi_c", "sigma_Estar"}
    for name in ("A", "phi_c"):
        assert found[name]["diagnosis"] != Diagnosis.OK, found[name]
        said = result.diagnostics.sentences()
        assert any(w.startswith(f"prior sensitivity of {name}:") for w in said)
    for name in ("C", "beta"):  # 192 diameters pin the law down
        assert found[name]["diagnosis"] == Diagnosis.OK, found[name]
    assert "threshold 0.05" in next(w for w in result.diagnostics.sentences() if " A:" in w)
    # the sensitivity is the fit's: in --json, and again from the saved file
    result.save(tmp_path / "few.nc")
    assert ci.load_fit(tmp_path / "few.nc").diagnostics.sensitivity == found


@pytest.fixture(scope="module")
def lab_fit():
    """The lab campaign (its measured E* misfit: sigma_Estar is large), every observable."""
    return fit(DATA / "examples" / "lab-campaign", "sh", method="laplace", draws=2000)


def test_e_star_is_told_as_the_law_and_as_a_new_measurement(lab_fit, tmp_path, capsys):
    new = one_impact(ci.get_liquid("ethanol"), ci.get_grain("glass-215um"), 4.09e-3, h=0.4)
    got = lab_fit.predict(new, draws=4000)
    row = got.summary.iloc[0]
    log_curve = np.log(got.draws["Estar_curve"].values[:, 0])
    sigma = lab_fit.datatree["posterior"]["sigma_Estar"].values.ravel()
    # a new measurement: the law's spread and the scatter sigma_Estar, in quadrature
    expected = math.sqrt(log_curve.var() + np.mean(sigma**2))
    assert row["Estar_log_sd"] == pytest.approx(expected, rel=0.05)
    assert row["Estar_low"] < row["Estar_curve_low"] < row["Estar_curve_high"] < row["Estar_high"]
    assert row["Estar_median"] == pytest.approx(row["Estar_curve_median"], rel=0.05)
    # the campaign's own measured E* at this liquid, bed and size lies in the new
    # measurement's interval, not necessarily in the law's
    assert row["Estar_low"] < 6.23e-5 < row["Estar_high"]
    entry = got.to_dict()["impacts"][0]["Estar"]
    assert entry["unit"] == "J" and {"median", "low", "high", "curve_low", "curve_high"} <= set(
        entry
    )
    assert "new measurement" in got.draws["Estar"].attrs["meaning"]
    assert "noiseless" in got.draws["Estar_curve"].attrs["meaning"]
    path = tmp_path / "sh.nc"
    lab_fit.save(path)
    argv = ["predict", "--fit", str(path), "--liquid", "ethanol", "--grain", "glass-215um",
            "--D", "4.09mm", "--h", "40cm"]  # fmt: skip
    status, out, _ = run(capsys, *argv)
    assert status == 0
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("E*"))
    assert "(a new measurement); the law alone" in line


def test_p_below_e_star_in_the_report_is_the_predictions_own(lab_fit):
    from crater_infer.inference.prediction import predict_fit
    from crater_infer.workflows.report import _below_estar

    ds = ci.load_campaign(DATA / "examples" / "lab-campaign")
    below = _below_estar(lab_fit)
    above = predict_fit(lab_fit, ds, draws=2000).summary["p_above_Estar"].to_numpy()
    assert np.max(np.abs(below - (1 - above))) < 0.1  # Monte Carlo: 100 draws against 2000
    assert ((below > 0.05) & (below < 0.95)).any()  # sigma_Estar blurs the near ones


def test_the_columns_quantiles_are_numpys_to_the_bit():
    import warnings

    from crater_infer.inference.prediction import column_quantiles

    rng = np.random.default_rng(3)
    q = [0.03, 0.5, 0.97]
    for rows in (1, 2, 7, 400):
        a = rng.lognormal(size=(rows, 300))
        a[rng.random(a.shape) < 0.3] = np.nan  # residues above E* in some draws
        a[:, 4] = np.nan  # and in every draw
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            expected = np.nanquantile(a, q, axis=0)
        np.testing.assert_array_equal(column_quantiles(a, q), expected)
        full = np.nan_to_num(a, nan=2.0)  # no NaN: NumPy's own
        np.testing.assert_array_equal(column_quantiles(full, q), np.quantile(full, q, axis=0))


def test_the_mixture_quantiles_solve_the_mixtures_cdf():
    from scipy.optimize import brentq
    from scipy.special import ndtr, stdtr

    from crater_infer.inference.prediction import mixture_quantiles

    rng = np.random.default_rng(4)
    loc = rng.normal(0.0, 0.1, size=(300, 40))
    loc[rng.random(loc.shape) < 0.2] = np.nan  # draws above E*: none there
    sigma = rng.uniform(0.04, 0.08, size=(300, 1))
    q = [0.03, 0.5, 0.97]
    for nu, cdf in ((np.inf, ndtr), (4.0, lambda z: stdtr(4.0, z))):
        got, _ = mixture_quantiles(loc, sigma, np.full((300, 1), nu), q)
        for j in range(loc.shape[1]):
            keep = np.isfinite(loc[:, j])
            for i, p in enumerate(q):

                def gap(t, j=j, p=p, keep=keep):
                    return cdf((t - loc[keep, j]) / sigma[keep, 0]).mean() - p

                assert np.log(got[i, j]) == pytest.approx(brentq(gap, -3, 3, xtol=1e-14), abs=1e-6)


def test_the_intervals_monte_carlo_error_is_what_repeated_draws_show():
    from crater_infer.inference.prediction import mixture_quantiles

    rng = np.random.default_rng(5)
    S, repeats = 250, 400
    # every column a repeat: its own S posterior draws of the curve about one truth
    loc = rng.normal(0.0, 0.03, size=(S, repeats))
    out, _ = mixture_quantiles(loc, np.full((S, 1), 0.05), np.full((S, 1), np.inf), [0.03, 0.97])
    width = np.median(out[1] - out[0])
    # the spread of each endpoint over the repeats (the upper's, in mm, the larger)
    observed = max(np.std(out[0]), np.std(out[1])) / width
    said = [
        mixture_quantiles(
            loc[:, [j]], np.full((S, 1), 0.05), np.full((S, 1), np.inf), [0.03, 0.97]
        )[1]
        for j in range(40)
    ]
    # the estimate of one plan's draws, typically (its spread over plans ~10%): at 400
    # repeats the observed sd is known to about 4%
    assert 0.8 * observed < np.median(said) < 1.25 * observed


def test_a_prediction_takes_the_draws_its_intervals_need():
    from crater_infer.inference.prediction import PILOT, PRECISION, sized_draws

    assert sized_draws(PRECISION / 2, 2000) == PILOT  # enough at the pilot's
    assert sized_draws(2 * PRECISION, 2000) == int(np.ceil(PILOT * 4 * 1.2))
    assert sized_draws(10 * PRECISION, 2000) == 2000  # never more than the fit holds
