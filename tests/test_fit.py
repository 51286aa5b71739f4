"""Fitting: exact references, recovery, diagnostics, the command and its output."""

import json
import math

import numpy as np
import pytest
import xarray as xr

from crater_infer import InputError, fit, load_fit
from crater_infer import physics as ph
from crater_infer.base.atomic import atomic_path
from crater_infer.cli import main
from crater_infer.inference.findings import Kind

from .closed_forms import CONJUGATE_PRIORS, conjugate_posterior
from .helpers import DATA, campaign

PAPER = {"C": 1.74, "beta": 0.17, "alpha": 0.20, "C1": 1.1, "C2": 1.55, "A": 1.19, "phi_c": 0.55}


@pytest.mark.slow
def test_nuts_matches_the_conjugate_closed_form(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=11)
    ds = ds.drop_vars("Dc_err")
    m, s = conjugate_posterior(ds, (math.log(1.8), 0.2), (0.3, 0.05), 0.05)
    result = fit(ds, "sh", priors=CONJUGATE_PRIORS, seed=3)
    post = result.datatree.posterior
    got_mean = [float(np.log(post.C).mean()), float(post.beta.mean())]
    got_sd = [float(np.log(post.C).std()), float(post.beta.std())]
    # tolerance 0.1 posterior sd; Monte Carlo error at ESS > 2000 is about 0.02 sd
    for i in range(2):
        assert abs(got_mean[i] - m[i]) < 0.1 * s[i]
        assert abs(got_sd[i] - s[i]) < 0.1 * s[i]
    assert result.diagnostics.divergences == 0
    # the measured trap: the exponent's tiny sd must not cost ~100 leapfrog steps per draw
    assert result.diagnostics.mean_leapfrog_steps < 15


def test_laplace_matches_the_conjugate_closed_form(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=12)
    ds = ds.drop_vars("Dc_err")
    m, s = conjugate_posterior(ds, (math.log(1.8), 0.2), (0.3, 0.05), 0.05)
    result = fit(ds, "sh", method="laplace", priors=CONJUGATE_PRIORS, draws=2000)
    post = result.datatree.posterior
    assert abs(float(np.log(post.C).mean()) - m[0]) < 0.1 * s[0]
    assert abs(float(post.beta.mean()) - m[1]) < 0.1 * s[1]
    assert abs(float(post.beta.std()) - s[1]) < 0.1 * s[1]


@pytest.mark.slow
def test_zhao2015_design_recovers_the_paper_constants_with_clean_diagnostics():
    result = fit(DATA / "zhao2015-design", "sh", seed=0)
    for name, truth in PAPER.items():
        p = result.parameters[name]
        # within 4 posterior sds: a 99.99% level (one 94% interval on one seed fails on 6%
        # of CPUs, whose floating point differs)
        assert abs(p["mean"] - truth) < 4 * p["sd"], (name, p)
    d = result.diagnostics
    # clean on every CPU: no failed check, no divergence, R-hat well below where chains
    # disagree (1.01 is the early stop's gate, 1.02 five of its sampling sds above)
    assert d.ok and d.divergences == 0 and d.max_r_hat < 1.02, d.sentences()
    assert result.spec.observables == ("Dc", "dc", "Dg", "morphology", "Estar")


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, law", [("quarter-demo", "quarter"), ("spreading-demo", "spreading")]
)
def test_shipped_rival_campaigns_fit_cleanly(name, law):
    result = fit(DATA / name, law, seed=0)
    d = result.diagnostics
    assert d.divergences == 0 and d.max_r_hat < 1.02, d
    stored = json.loads(result.datatree.attrs["priors"])  # priors are stored with the result
    assert list(stored) == result.spec.parameter_names()
    # every constant within 4.5 posterior sd of the truth the campaign was simulated from
    # (false-failure rate 7e-6 per constant, 1e-4 for the 14 of both campaigns)
    truth = json.loads(result.problem.ds.attrs["truth"])["params"]
    for name in (*ph.get_law(law).params, "alpha", "C1", "C2", "A", "phi_c"):
        p = result.parameters[name]
        assert abs(p["mean"] - truth[name]) < 4.5 * p["sd"], (name, p, truth[name])


@pytest.mark.slow
def test_intervals_cover_the_truth_at_the_expected_rate(tmp_path):
    """3 laws x 3 seeds, NUTS, 94% HDIs of every parameter (6, 5 and 5 per fit).

    Expected inside: 94% of 48 = 45.1; asserting at least 35 fails by chance with
    probability 5e-7 (binomial; the intervals of one fit are correlated, so more, still
    below 1e-4), and catches intervals half as wide as they should be (65% coverage).
    """
    inside = total = 0
    for law in ("sh", "quarter", "spreading"):
        for seed in range(3):
            ds, truth = campaign(
                tmp_path, law=law, seed=100 + seed, keep=("Dc", "morphology"), name=f"{law}{seed}"
            )
            # the draws alone: no predictive draws or pointwise checks (this test reads neither)
            result = fit(ds, law, chains=2, draws=300, warmup=200, seed=seed, pointwise=False)
            values = {**truth["params"], **{k: truth["noise"][k] for k in truth["noise"]}}
            for name, p in result.parameters.items():
                inside += p["hdi_low"] <= values[name] <= p["hdi_high"]
                total += 1
    assert total == 48
    assert inside >= 35, f"{inside} of {total} intervals hold the truth"


def test_dc_only_fit_reports_only_the_diameter_law(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    result = fit(ds, "sh", method="laplace", draws=200)
    assert set(result.parameters) == {"C", "beta", "sigma_Dc"}
    assert set(result.datatree.log_likelihood.data_vars) == {"Dc"}


def test_fit_json_contract_and_saved_datatree(tmp_path, capsys):
    ds_path = tmp_path / "c"
    campaign(tmp_path, keep=("Dc", "dc"))
    out = tmp_path / "fit.nc"
    status = main(
        [
            "fit",
            str(ds_path),
            "--model",
            "sh",
            "--method",
            "laplace",
            "--draws",
            "200",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert status == 0
    got = json.loads(capsys.readouterr().out)
    assert {
        "model",
        "method",
        "seed",
        "observables",
        "parameters",
        "diagnostics",
        "runtime_s",
    } <= set(got)
    assert (
        got["model"] == "sh" and got["method"] == "laplace" and got["observables"] == ["Dc", "dc"]
    )
    for p in got["parameters"].values():
        assert {"mean", "sd", "hdi_low", "hdi_high", "r_hat", "ess_bulk", "mcse_mean"} <= set(p)
    assert {"divergences", "max_r_hat", "min_ess_bulk", "warnings"} <= set(got["diagnostics"])
    assert {"total", "compile", "sampling"} <= set(got["runtime_s"])
    beta = got["parameters"]["beta"]
    assert abs(beta["mean"] - 0.17) < 4 * beta["sd"]  # the truth at a 99.99% level
    dt = load_fit(out).datatree
    for group in (
        "posterior",
        "log_likelihood",
        "prior",
        "prior_predictive",
        "posterior_predictive",
        "observed_data",
        "constant_data",
    ):
        assert group in dt.children, group
    assert dt.attrs["model"] == "sh" and dt.attrs["method"] == "laplace"
    assert json.loads(dt.attrs["priors"])["beta"]["low"] == pytest.approx(1 / 7)
    assert set(dt.log_likelihood.data_vars) == {"Dc", "dc"}


def test_fit_never_overwrites_without_force(tmp_path, capsys):
    campaign(tmp_path, keep=("Dc",))
    out = tmp_path / "fit.nc"
    out.write_text("an earlier result")
    status = main(["fit", str(tmp_path / "c"), "--method", "laplace", "--out", str(out)])
    assert status == 2 and "exists" in capsys.readouterr().err
    assert out.read_text() == "an earlier result"
    argv = ["fit", str(tmp_path / "c"), "--method", "laplace", "--out", str(out), "--force"]
    assert main(argv) == 2 and "not written by crater-infer" in capsys.readouterr().err
    assert out.read_text() == "an earlier result"  # --force never replaces a user's file
    out.unlink()
    assert main(argv[:-1]) == 0
    assert (
        main(
            [
                "fit",
                str(tmp_path / "c"),
                "--method",
                "laplace",
                "--draws",
                "100",
                "--out",
                str(out),
                "--force",
            ]
        )
        == 0
    )
    assert isinstance(load_fit(out).datatree, xr.DataTree)


def test_interrupted_write_leaves_nothing(tmp_path):
    target = tmp_path / "fit.nc"
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--model", "sh9"], "unknown law 'sh9'"),
        (["--chains", "0"], "--chains: 0 is below 1"),
    ],
)
def test_fit_bad_options(tmp_path, capsys, argv, message):
    campaign(tmp_path, keep=("Dc",))
    assert main(["fit", str(tmp_path / "c"), "--method", "laplace", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_a_failing_fit_says_so_with_what_to_try(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    result = fit(ds, "sh", chains=2, draws=20, warmup=10)
    text = " ".join(result.diagnostics.sentences())
    assert "run more draws" in text
    assert "WARNING" in result.table()


@pytest.mark.slow
def test_errors_in_variables_recovers_through_latent_heights(tmp_path):
    ds, truth = campaign(tmp_path, keep=("Dc",), noise={"h_rel": 0.1}, seed=5)
    result = fit(ds, "sh", eiv=True, chains=2, draws=500, warmup=300)
    p = result.parameters["beta"]
    assert abs(p["mean"] - 0.17) < 4 * p["sd"]  # the truth at a 99.99% level
    assert "E_true" in result.datatree.posterior and result.diagnostics.divergences == 0


def test_student_t_likelihood_resists_outliers(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=6)
    Dc = ds.Dc.values.copy()
    Dc[::12] *= 1.6  # 8% gross outliers
    ds["Dc"] = ("impact", Dc)
    robust = fit(ds, "sh", method="laplace", likelihood="student", draws=500)
    plain = fit(ds, "sh", method="laplace", draws=500)
    err = lambda r: abs(r.parameters["C"]["mean"] - 1.74) / r.parameters["C"]["sd"]
    assert err(robust) < 4  # the truth at a 99.99% level
    assert err(robust) < err(plain)


def test_partial_pooling_by_liquid(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=7)
    result = fit(ds, "sh", method="laplace", pool=("liquid",), draws=300)
    post = result.datatree.posterior
    assert "tau_liquid" in result.parameters
    assert list(post.z_liquid.coords["liquid"].values) == sorted(set(ds.liquid.values))


def test_pooled_fits_report_the_constant_of_each_group(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=2)
    result = fit(ds, "sh", method="laplace", draws=300, pool=("grain",))
    post = result.datatree.posterior
    assert post["C_grain"].dims == ("chain", "draw", "grain")
    for g in ("glass-427um", "glass-90um"):
        p = result.parameters[f"C_grain[{g}]"]
        by_hand = post["C"] * np.exp(post["tau_grain"] * post["z_grain"].sel(grain=g))
        assert p["mean"] == pytest.approx(float(by_hand.mean()), rel=1e-12)
    assert "C_grain[glass-90um]" in result.table()


def test_warnings_beyond_the_sampler(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=3)
    # a prior whose upper bound sits below the truth (beta = 0.17): the posterior piles on it
    tight = {"beta": {"dist": "uniform", "low": 0.1, "high": 0.16}}
    text = " ".join(
        fit(ds, "sh", method="laplace", draws=300, priors=tight).diagnostics.sentences()
    )
    assert "piles against its prior's upper bound 0.16" in text
    conflict = {"beta": {"dist": "normal", "loc": 0.25, "scale": 0.01}}
    text = " ".join(
        fit(ds, "sh", method="laplace", draws=300, priors=conflict).diagnostics.sentences()
    )
    assert "prior-data conflict for beta" in text
    few = ds.isel(impact=slice(0, 4))
    text = " ".join(fit(few, "sh", method="laplace", draws=300).diagnostics.sentences())
    assert "3 parameters from 4 observations" in text


def test_the_fit_file_carries_what_plotting_needs(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",))
    const = fit(ds, "sh", method="laplace", draws=100).datatree.constant_data
    assert const["impact_liquid"].values.tolist() == ds.liquid.values.tolist()
    assert const["rho"].attrs["units"] == "kg/m^3" and const["E"].attrs["units"] == "J"
    assert np.allclose(const["Pi"], ds.E / (ds.rho * 9.81 * ds.D**4), rtol=1e-12)


def test_a_law_that_misfits_is_told_by_its_residual_trends():
    # quarter-demo is simulated from the 1/4-power law, which has no viscosity in it;
    # sh's D^(1-4 beta) cannot follow it across liquids, and its residuals show it
    def misfits(law):
        result = fit(DATA / "quarter-demo", law, method="laplace", draws=300, observables=("Dc",))
        return [w for w in result.diagnostics.sentences() if w.startswith("misfit")]

    assert misfits("quarter") == []
    found = misfits("sh")
    assert found and "residuals of Dc trend with the viscosity" in found[0]


def test_messages_name_python_arguments_from_python_and_flags_from_the_command_line():
    from crater_infer.base.options import command_line, option

    assert option("target_accept", 0.95) == "target_accept=0.95"
    assert option("method", "nuts") == 'method="nuts"'
    with command_line():
        assert option("target_accept", 0.95) == "--target-accept 0.95"
        assert option("method", "nuts") == "--method nuts"
    assert option("chains", 4) == "chains=4"  # outside the block again


def test_a_laplace_fit_says_how_to_confirm_it_in_the_users_own_words(tmp_path, capsys):
    from crater_infer import cli

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=8)
    f = fit(ds, "sh", method="laplace", draws=50)
    assert any('method="nuts"' in w for w in f.diagnostics.sentences())
    assert not any("--method" in w for w in f.diagnostics.sentences())
    out = tmp_path / "f.nc"
    status = cli.main(
        [
            "fit",
            str(tmp_path / "c"),
            "--model",
            "sh",
            "--method",
            "laplace",
            "--draws",
            "50",
            "--out",
            str(out),
        ]
    )
    said = capsys.readouterr()
    text = said.out + said.err
    assert status == 0 and "--method nuts" in text and 'method="nuts"' not in text


@pytest.mark.slow
def test_errors_in_variables_takes_drop_sizes_from_imaging_errors(tmp_path):
    # drops measured to 4% (D_err): without eiv the size error leaks into the craters'
    # scatter (the true 5% is excluded); with it each drop's true size is latent and the
    # scatter is the true 5%. (At 7-10%, and at 5% on some CPUs, the size error's share of
    # the scatter nears the craters' own, the posterior of sigma_Dc reaches zero and NUTS
    # meets a funnel there: divergences (205 of 600 at 5% on one machine) and R-hat 1.2-1.9
    # on some seeds, which the fit's diagnostics report.)
    ds, _ = campaign(tmp_path, keep=("Dc",), noise={"D_rel": 0.04}, seed=5)
    assert np.allclose(ds.D_err.values / ds.D.values, 0.04)
    plain = fit(ds, "sh", method="laplace", draws=300)
    assert plain.parameters["sigma_Dc"]["hdi_low"] > 0.05
    result = fit(ds, "sh", eiv=True, chains=2, draws=300, warmup=200, pointwise=False)
    # the truth within 4 posterior sds (a 99.99% level: one 94% interval on one seed is
    # missed on some machines, XLA's floating point differing between CPUs)
    for name, truth in (("sigma_Dc", 0.05), ("beta", 0.17)):
        s = result.parameters[name]
        assert abs(s["mean"] - truth) <= 4 * s["sd"], (name, s)
    post = result.datatree.posterior
    assert post["D_true"].sizes["eiv_size"] == ds.sizes["impact"]
    assert result.diagnostics.divergences == 0
    # NUTS's metric from a point in the bulk (the joint posterior has no mode: its search
    # ended at sigma_Dc = 2e-4) and a terminal velocity with a continuous slope in D: 15
    # leapfrog steps an iteration here, against the 1,023 (the tree's limit) of either alone
    assert result.diagnostics.mean_leapfrog_steps < 100
    laplace = fit(ds, "sh", eiv=True, method="laplace", draws=300, pointwise=False)
    assert laplace.parameters["sigma_Dc"]["mean"] > 0.03


def test_one_slipped_decimal_point_is_named_by_row_and_the_student_fit_sees_past_it(tmp_path):
    from .helpers import slipped

    folder = slipped(tmp_path, 7, "Dc [mm]", "112.0")  # 11.20 for the 8.9 mm crater
    plain = fit(folder, "sh", method="laplace", observables=("Dc",), draws=500)
    named = [w for w in plain.diagnostics.sentences() if w.startswith("misfit:")]
    assert len(named) == 1 and f"{folder / 'impacts.csv'}, row 7: Dc 112 mm" in named[0]
    assert 'likelihood="student"' in named[0]  # from Python; --likelihood from the command line
    assert plain.parameters["sigma_Dc"]["mean"] > 0.15  # the slip inflates the scatter
    said = " ".join(plain.diagnostics.sentences())
    assert "gives D_err on 104 rows and h_err on 104 rows, unused" in said and "eiv=True" in said
    changes = next(w for w in plain.diagnostics.sentences() if "changes here" in w)
    assert changes.startswith('what likelihood="student" changes here (a Laplace fit of it): C ')
    assert "beta " in changes and "sigma_Dc " in changes
    # the same findings, read by kind: the row and observable of the value, the advice
    d = plain.diagnostics
    (wild,) = d.of(Kind.WILD_VALUE)
    assert (wild.row, wild.observable, str(wild)) == (7, "Dc", named[0])
    assert [str(f) for f in d.of(Kind.ROBUST_ALTERNATIVE)] == [changes]
    assert len(d.of(Kind.UNUSED_ERRORS)) == 1 and d.ok
    robust = fit(
        folder, "sh", method="laplace", observables=("Dc",), likelihood="student", draws=500
    )
    beta = robust.parameters["beta"]
    assert abs(beta["mean"] - 0.165) < 4 * beta["sd"]  # the campaign's truth, at 99.99%
    assert robust.parameters["sigma_Dc"]["mean"] < 0.08


def _sessions(tmp_path, levels, name="sessions", seed=30):
    """A campaign of sessions whose crater prefactors differ by the factors ``levels``."""
    import pandas as pd

    from crater_infer.campaign.simulate import simulate, write_campaign

    parts = []
    for k, (session, level) in enumerate(levels.items()):
        impacts, _, _ = simulate("sh", {"C": 1.74 * level}, design="small", seed=seed + k)
        parts.append(impacts[["liquid", "grain", "D", "h", "Dc", "Dc_err"]].assign(session=session))
    write_campaign(tmp_path / name, pd.concat(parts, ignore_index=True), None, {"title": name})
    return tmp_path / name


def test_partial_pooling_by_a_lab_column_recovers_the_sessions_levels(tmp_path):
    folder = _sessions(tmp_path, {"s1": 1.12, "s2": 1.0, "s3": 0.9})
    text = (folder / "impacts.csv").read_text().replace("session", "operator")
    (folder / "impacts.csv").write_text(text)  # a label of the lab's own, not one we know
    result = fit(folder, "sh", method="laplace", pool=("operator",), draws=2000)
    post = result.datatree["posterior"]
    assert list(post["C_operator"].coords["operator"].values) == ["s1", "s2", "s3"]
    assert "C_operator[s1]" in result.parameters and "tau_operator" in result.parameters
    log_ratio = np.log(
        post["C_operator"].sel(operator="s1") / post["C_operator"].sel(operator="s3")
    )
    # the known difference within 4 sds (99.99%), and told apart from none
    m, s = float(log_ratio.mean()), float(log_ratio.std())
    assert abs(m - math.log(1.12 / 0.9)) < 4 * s and m > 4 * s


def test_two_campaigns_fitted_together_each_with_its_own_level(tmp_path, capsys):
    from crater_infer.cli import main

    a = _sessions(tmp_path, {"s1": 1.0}, name="labA", seed=40)
    b = _sessions(tmp_path, {"s1": 1.15}, name="labB", seed=41)
    out = tmp_path / "both.nc"
    argv = ["fit", str(a), str(b), "--pool", "campaign", "--method", "laplace", "--out",
            str(out), "--json"]  # fmt: skip
    assert main(argv) == 0
    found = json.loads(capsys.readouterr().out)["parameters"]
    ratio = found["C_campaign[labB]"]["mean"] / found["C_campaign[labA]"]["mean"]
    assert ratio == pytest.approx(1.15, rel=0.05)
    again = load_fit(out).ensure_problem()  # the file names both campaigns
    assert sorted(set(again.problem.ds.campaign.values)) == ["labA", "labB"]
    with pytest.raises(InputError, match="no column 'bed_batch'"):
        fit(a, "sh", method="laplace", pool=("bed_batch",))


def test_a_comparison_says_a_slip_first_and_compares_past_it_with_student_fits(tmp_path):
    from crater_infer import compare

    from .helpers import slipped

    folder = slipped(tmp_path, 7, "Dc [mm]", "112.0")
    common = dict(method="laplace", observables=("Dc",), criteria=("loo",))
    plain = compare(folder, ["sh", "quarter"], **common)
    assert plain.verdict.startswith("every law leaves row 7 (Dc) unexplained (a typo?): correct")
    assert 'likelihood="student"' in plain.verdict
    robust = compare(folder, ["sh", "quarter"], likelihood="student", **common)
    assert all(f.spec.likelihood == "student" for f in robust.fits.values())
    assert "the Student-t likelihood of these fits lets it pull the constants little" in (
        robust.verdict
    )
    assert "sh is the clear winner" in robust.verdict  # the lab campaign's truth


def test_the_mode_search_says_how_it_ended():
    from crater_infer.inference import mode

    def bowl(x, h):  # a quadratic: its minimum at 1 in every coordinate
        return float(((x - 1) ** 2).sum()), 2 * (x - 1), 2 * np.eye(x.size)

    def nowhere(x, h):  # no finite value anywhere
        return np.inf, np.full(x.size, np.nan), np.full((x.size, x.size), np.nan)

    def tilted(x, h):  # always lower further out: the iterations run out
        return float(-x.sum()), -np.ones(x.size), 1e-3 * np.eye(x.size)

    found = mode.find_mode(bowl, np.zeros(3))
    assert found.outcome == mode.CONVERGED and np.allclose(found.x, 1)
    assert mode.find_mode(nowhere, np.zeros(3)).outcome == mode.NOT_FINITE
    assert mode.find_mode(tilted, np.zeros(2), max_iter=5).outcome == mode.OUT_OF_ITERATIONS


def test_the_morphology_likelihood_is_the_bernoulli_of_its_logits():
    # one log_ndtr a label (models.crater.Probit) in place of Bernoulli(logits = log Phi(z)
    # - log Phi(-z)): the same log probability, to 1e-12, from deep below E* to far above
    import jax.numpy as jnp
    import numpyro.distributions as dist
    from jax.scipy.special import log_ndtr

    from crater_infer.models.crater import Probit

    z = jnp.concatenate([jnp.linspace(-30, 30, 601), jnp.array([-1e-9, 0.0, 1e-9])])
    logits = log_ndtr(z) - log_ndtr(-z)
    for y in (0, 1):
        label = jnp.full(z.shape, y)
        ours = np.asarray(Probit(z).log_prob(label))
        theirs = np.asarray(dist.Bernoulli(logits=logits).log_prob(label))
        np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)
