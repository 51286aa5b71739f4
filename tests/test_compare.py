"""Model comparison: exact references, the true law first, undecidable data, refusals."""

import dataclasses
import json
import math

import numpy as np
import pytest

from crater_infer import fit
from crater_infer.cli import main
from crater_infer.comparison import ComparisonError, check_comparable, compare, logo
from crater_infer.inference.findings import Finding, Kind

from .closed_forms import PRIORS, exact
from .helpers import campaign


@pytest.mark.slow
def test_loo_evidence_and_bayes_factor_match_closed_forms(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=21)
    ds = ds.drop_vars("Dc_err")
    fits = {
        law: fit(ds, law, priors=PRIORS[law], chains=4, draws=1000, seed=1)
        for law in ("sh", "quarter")
    }
    result = compare(None, fits=fits)
    rows = {m.model: m for m in result.models}
    for law in ("sh", "quarter"):
        log_z, elpd = exact(ds, law)
        assert abs(rows[law].elpd_loo - elpd) < 0.5, (law, rows[law].elpd_loo, elpd)
        assert abs(rows[law].log_evidence - log_z) < 0.2, (law, rows[law].log_evidence, log_z)
        # the stated error is honest: the truth lies within a few of them (or 0.05 nat)
        assert abs(rows[law].log_evidence - log_z) < max(4 * rows[law].log_evidence_err, 0.05)
    log_bf = exact(ds, "sh")[0] - exact(ds, "quarter")[0]
    got = result.bayes_factors["sh/quarter"]
    assert got.log_bf == pytest.approx(log_bf, abs=0.3) and got.log_bf > 0
    assert result.best == "sh"


@pytest.mark.slow
def test_nuts_refits_at_the_fits_step_size_give_the_exact_held_out_density(tmp_path):
    from crater_infer.comparison.loo import heldout

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=21)
    ds = ds.drop_vars("Dc_err")
    f = fit(ds, "sh", priors=PRIORS["sh"], chains=4, draws=1000, seed=1)
    step = f.datatree.sample_stats["step_size"].values
    assert np.all(step > 0) and np.all(step == step[:, :1])  # one adapted size per chain
    _, elpd_i = exact(ds, "sh", pointwise=True)
    y = np.log(ds.Dc.values)
    for i in (int(np.argmin(y)), int(np.argmax(y))):  # the most influential points
        keep = np.ones(y.size, dtype=bool)
        keep[i] = False
        got = heldout(f, {"Dc": keep}, seed=i)["Dc"][0]
        assert got == pytest.approx(elpd_i[i], abs=0.02), (i, got, elpd_i[i])


@pytest.mark.slow
@pytest.mark.parametrize("truth", ["sh", "quarter", "spreading"])
def test_the_true_law_ranks_first_by_a_clear_margin(tmp_path, truth):
    ds, _ = campaign(tmp_path, law=truth, keep=("Dc",), seed=31)
    result = compare(
        ds,
        ("sh", "quarter", "spreading"),
        criteria=("loo", "evidence"),
        chains=2,
        draws=500,
        warmup=300,
    )
    assert result.best == truth
    runner = result.models[1]
    assert -runner.elpd_diff > 2 * runner.dse
    assert result.models[0].weight > 0.9
    assert "clear winner" in result.verdict
    bf = result.bayes_factors[f"{truth}/{runner.model}"]
    assert bf.log_bf > 3 * bf.err


@pytest.mark.slow
def test_a_narrow_single_liquid_campaign_cannot_decide(tmp_path):
    ds, _ = campaign(tmp_path, design="narrow", keep=("Dc",), seed=41)
    result = compare(
        ds, ("sh", "quarter", "spreading"), criteria=("loo",), chains=2, draws=500, warmup=300
    )
    assert "cannot tell" in result.verdict


def test_fits_of_different_campaigns_are_refused(tmp_path):
    a, _ = campaign(tmp_path, keep=("Dc",), seed=1, name="a")
    b, _ = campaign(tmp_path, keep=("Dc",), seed=2, name="b")
    fits = {
        "sh": fit(a, "sh", method="laplace", draws=100),
        "quarter": fit(b, "quarter", method="laplace", draws=100),
    }
    with pytest.raises(ComparisonError, match="different observations"):
        check_comparable(fits)
    with pytest.raises(ComparisonError, match="different observations"):
        compare(None, fits=fits)


def test_fits_of_different_observables_are_refused(tmp_path):
    a, _ = campaign(tmp_path, keep=("Dc", "dc"), seed=1)
    fits = {
        "sh": fit(a, "sh", method="laplace", draws=100),
        "quarter": fit(a, "quarter", method="laplace", draws=100, observables=("Dc",)),
    }
    with pytest.raises(ComparisonError):
        compare(None, fits=fits)


def test_high_pareto_k_points_are_refit_exactly(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=8)
    Dc = ds.Dc.values.copy()
    Dc[5] *= 4.0  # one gross outlier
    ds["Dc"] = ("impact", Dc)
    f = fit(ds, "sh", method="laplace", draws=1000, chains=2)
    result = compare(
        None,
        fits={"sh": f, "quarter": fit(ds, "quarter", method="laplace", draws=1000, chains=2)},
        criteria=("loo",),
    )
    sh = next(m for m in result.models if m.model == "sh")
    assert sh.n_high_k >= 1 and sh.n_refit == sh.n_high_k - sh.n_bounded >= 1
    assert any("exact refits" in n for n in result.notes)


def test_leave_one_liquid_out_shares_one_compilation(tmp_path):
    import jax.monitoring

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=9)
    f = fit(ds, "sh", method="laplace", draws=500, chains=2)
    first = logo(f, "liquid")  # compiles
    events = []
    listener = lambda e, s, **k: events.append(e) if "backend_compile" in e else None
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        again = logo(f, "grain")
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert set(first["per_group"]) == set(ds.liquid.values)
    assert set(again["per_group"]) == set(ds.grain.values)
    assert events == [], f"refits compiled again: {events}"


def test_compare_cli_json_contract(tmp_path, capsys):
    campaign(tmp_path, keep=("Dc",), seed=10)
    out = tmp_path / "cmp"
    status = main(
        [
            "compare",
            str(tmp_path / "c"),
            "--models",
            "sh,quarter",
            "--method",
            "laplace",
            "--draws",
            "300",
            "--chains",
            "2",
            "--criteria",
            "loo,evidence",
            "--group",
            "liquid",
            "--json",
            "--out",
            str(out),
        ]
    )
    assert status == 0
    got = json.loads(capsys.readouterr().out)
    assert {"observables", "models", "bayes_factors", "best", "verdict"} <= set(got)
    for m in got["models"]:
        assert {
            "model",
            "elpd_loo",
            "se",
            "elpd_diff",
            "dse",
            "weight",
            "pareto_k_max",
            "n_high_k",
            "elpd_logo",
            "logo_se",
            "log_evidence",
            "log_evidence_err",
        } <= set(m)
    assert got["best"] == "sh" and "sh/quarter" in got["bayes_factors"]
    assert {"log_bf", "err"} <= set(got["bayes_factors"]["sh/quarter"])
    assert (out / "comparison.json").is_file() and (out / "fit-sh.nc").is_file()


def test_compare_cli_bad_input(tmp_path, capsys):
    campaign(tmp_path, keep=("Dc",), seed=10)
    assert main(["compare", str(tmp_path / "c"), "--models", "sh,sh"]) == 2
    assert "name each model once" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "c"), "--criteria", "waic"]) == 2
    assert "unknown criterion" in capsys.readouterr().err


def test_loo_of_observations_certain_at_every_draw():
    from crater_infer.comparison.loo import psis_loo

    rng = np.random.default_rng(0)
    joint = rng.normal(-1.0, 0.2, (2, 400, 6))
    joint[..., 2] = 0.0  # a morphology label with probability 1 at every draw
    joint[..., 4] = -1e-9 * rng.random((2, 400))  # ... or 1 to within 1e-9
    loo, elpd_i, k = psis_loo(joint)
    assert elpd_i[2] == 0.0 and k[2] == 0.0
    assert elpd_i[4] == pytest.approx(-5e-10, abs=1e-10) and k[4] == 0.0
    assert np.all(np.isfinite(elpd_i)) and np.all(k[[0, 1, 3, 5]] < 0.7)


def test_a_failed_fit_is_marked_and_no_verdict_rests_on_it(tmp_path):
    ds, _ = campaign(tmp_path, "quarter", keep=("Dc",), seed=5)
    sound = fit(ds, "sh", method="laplace", draws=400)
    # 2 x 20 draws with no warmup cannot reach 400 effective draws: the fit fails its checks
    failed = fit(ds, "quarter", chains=2, draws=20, warmup=0, seed=1)
    assert not failed.diagnostics.ok and failed.diagnostics.failures
    result = compare(fits={"sh": sound, "quarter": failed}, criteria=("loo",))
    assert [m.model for m in result.models] == ["sh", "quarter"]  # the failed one last
    assert result.best == "sh" and result.models[1].fit_ok is False
    assert result.models[1].weight == 0.0 and result.models[1].weight_pseudo_bma == 0.0
    assert result.models[0].weight == pytest.approx(1.0)
    assert any("no stacking or pseudo-BMA weight" in n for n in result.notes)
    assert "Not judged: quarter" in result.verdict and "clear winner" not in result.verdict
    assert any("quarter: FIT FAILED" in n for n in result.notes)
    assert "FIT FAILED" in result.table()


def test_laplace_evidence_says_how_it_was_estimated(tmp_path):
    ds, _ = campaign(tmp_path, "sh", keep=("Dc",), seed=6)
    result = compare(ds, ["sh", "quarter"], method="laplace", draws=400)
    bf = result.bayes_factors["sh/quarter"]
    assert bf.method == "laplace"
    assert "by the Laplace approximation" in result.verdict and "nan" not in result.verdict


def test_fit_exits_3_when_its_diagnostics_fail(tmp_path, capsys):
    campaign(tmp_path, keep=("Dc",))
    argv = ["fit", str(tmp_path / "c"), "--chains", "2", "--draws", "20", "--warmup", "0"]
    assert main([*argv, "--json"]) == 3
    got = json.loads(capsys.readouterr().out)
    assert got["diagnostics"]["ok"] is False and got["diagnostics"]["failures"]


def test_compare_on_the_crater_diameter_alone_from_the_command_line(tmp_path, capsys):
    campaign(tmp_path, "quarter", seed=8)  # every observable measured
    argv = ["compare", str(tmp_path / "c"), "--models", "sh,quarter", "--method", "laplace"]
    assert (
        main([*argv, "--observables", "Dc", "--criteria", "loo", "--draws", "300", "--json"]) == 0
    )
    got = json.loads(capsys.readouterr().out)
    assert got["observables"] == ["Dc"] and got["best"] == "quarter"


@pytest.mark.slow
def _row(model, elpd_diff, dse, weight, misfits=(), prior_checks=()):
    """A comparison row of a verdict's test: only what a verdict reads is set."""
    from crater_infer.comparison import ModelRow

    return ModelRow(
        model, 0.0, 0.0, 0.0, 0, 0, 0, {}, [], True, list(misfits), list(prior_checks),
        elpd_diff=elpd_diff, dse=dse, weight=weight,
    )  # fmt: skip


def test_a_verdict_never_crowns_a_law_that_misfits(tmp_path):
    import jax.numpy as jnp

    import crater_infer as ci
    from crater_infer.comparison.verdict import verdict
    from crater_infer.inference.diagnostics import misfit_checks

    # M-open: the truth has a viscous term that none of the compared laws has
    def log_dc(p, x):
        log_pi = jnp.log(x.E) - jnp.log(x.rho * 9.81) - 4 * jnp.log(x.D)
        return (
            jnp.log(p["C"]) + jnp.log(x.D) + p["beta"] * log_pi - p["kv"] * jnp.log1p(x.eta / 1e-3)
        )

    ci.register_law(
        "truth-viscous",
        log_dc,
        {
            "C": {"prior": {"dist": "lognormal", "loc": 0.59, "scale": 0.5}, "default": 1.74},
            "beta": {"prior": {"dist": "uniform", "low": 0.143, "high": 0.25}, "default": 0.17},
            "kv": {"prior": {"dist": "normal", "loc": 0.0, "scale": 0.5}, "default": 0.4},
        },
    )
    try:
        ds = campaign(tmp_path, law="truth-viscous", keep=("Dc",), seed=5)[0]
    finally:
        ci.unregister_law("truth-viscous")
    result = compare(ds, ["sh", "quarter"], method="laplace", criteria=("loo",))
    assert "clear winner" not in result.verdict
    assert "misfits" in result.verdict and "trend with" in result.verdict, result.verdict
    assert "04-add-your-own-law" in result.verdict
    # each row carries its fit's misfit and prior checks
    for row in result.models:
        assert row.misfits == misfit_checks(result.fits[row.model].datatree, ("Dc",))
        assert isinstance(row.prior_checks, list)
    # a law that fits keeps its verdict; every law misfitting is said first
    rows = [_row("a", 0.0, 0.0, 1.0), _row("b", -50.0, 5.0, 0.0)]
    assert "clear winner" in verdict(rows, {}, ["Dc"])
    trend = Finding(
        Kind.TREND,
        "misfit: the residuals of Dc trend with the viscosity (Spearman -0.86, p = 1e-27): x",
        observable="Dc",
    )
    for r in rows:
        r.misfits = [trend]
    text = verdict(rows, {}, ["Dc"])
    assert text.startswith("every law compared misfits") and "viscosity" in text


def test_a_comparison_row_is_a_record_whose_json_holds_what_was_computed():
    from crater_infer.base.atomic import jsonable
    from crater_infer.comparison import ModelRow

    row = ModelRow("sh", 10.0, 1.0, 0.4, 0, 0, 0, {}, [], True, [], [])
    assert row.elpd_loo == 10.0 and row.log_evidence is None
    assert "weight" not in row.to_dict()  # what was not computed is absent, not null
    row.set({"log_evidence": -3.0, "log_evidence_err": float("nan")})
    row.weight = 1.0
    assert row.to_dict()["weight"] == 1.0 and list(row.to_dict())[:2] == ["model", "elpd_loo"]
    assert json.loads(json.dumps(jsonable(row)))["log_evidence_err"] is None  # strict JSON
    with pytest.raises(KeyError, match="no 'elpd_typo'"):
        row.set({"elpd_typo": 1.0})
    with pytest.raises(TypeError):  # a record, not a mapping: a renamed field fails loudly
        row["elpd_loo"]


def test_the_verdict_names_per_observable_where_every_law_misfits_or_conflicts():
    from crater_infer.base.options import command_line
    from crater_infer.comparison.verdict import verdict

    def conflict(name):
        return Finding(
            Kind.SENSITIVE_TO_BOTH,
            f"prior sensitivity of {name}: its posterior moves with its prior and with the "
            "data (the prior and the data may disagree, or the data pin it down only in part)",
            parameter=name,
        )

    def slip(law):
        return Finding(
            Kind.WILD_VALUE,
            f"misfit: lab/impacts.csv, row 7: Dc 112 mm where the {law} law expects 8.85 mm "
            "(94%: 5.53 mm to 14.2 mm), 10.0 sd away: a typo, or an impact unlike the others?",
            observable="Dc",
            row=7,
        )

    rows = [
        _row("a", 0.0, 0.0, 1.0, [slip("a")], [conflict("sigma_Estar"), conflict("alpha")]),
        _row("b", -50.0, 5.0, 0.0, [slip("b")], [conflict("sigma_Estar")]),
    ]
    text = verdict(rows, {}, ["Dc", "dc", "morphology", "Estar"])
    assert (
        "morphology, Estar: under every law the prior and the data disagree on sigma_Estar" in text
    )
    assert "alpha" not in text  # one law's conflict is that law's, not the observable's
    assert text.startswith("every law leaves row 7 (Dc) unexplained (a typo?): correct it")
    assert "a is the clear winner" in text  # the law's own verdict: a typo is not a misfit
    assert text.endswith('(observables="Dc,dc").')
    with command_line():
        assert verdict(rows, {}, ["Dc", "dc", "Estar"]).endswith("(--observables Dc,dc).")
    rows = [_row("a", 0.0, 0.0, 1.0, [], rows[0].prior_checks), _row("b", -50.0, 5.0, 0.0)]
    assert "Where the laws" not in verdict(rows, {}, ["Dc", "Estar"])  # b has no conflict


def test_a_bayes_factor_is_a_record_whose_json_is_compare_jsons():
    from crater_infer.comparison import BayesFactor, ModelRow

    def row(name, z, err, method):
        return ModelRow(
            name, 0.0, 0.0, 0.0, 0, 0, 0, {}, [], True, [], [], log_evidence=z,
            log_evidence_err=err, evidence_reliable=True, evidence_method=method,
        )  # fmt: skip

    factor = BayesFactor.of(row("sh", 0.0, 0.3, "bridge"), row("quarter", -5.0, 0.4, "bridge"))
    assert factor.key == "sh/quarter" and factor.log_bf == 5.0  # an evidence of 0 is one
    assert factor.to_dict() == {"log_bf": 5.0, "err": 0.5, "reliable": True, "method": "bridge"}
    laplace = BayesFactor.of(row("sh", 1.0, math.nan, "laplace"), row("k", 0.0, 0.1, "bridge"))
    assert laplace.method == "laplace" and math.isnan(laplace.err)
    with pytest.raises(TypeError):  # a record, not a mapping: a renamed field fails loudly
        laplace["method"]


def test_k_max_is_the_largest_k_psis_could_fit(tmp_path, monkeypatch):
    # a k PSIS cannot fit (NaN) is counted among the high ones; k_max stays the largest
    # number, shown, where it once became "-" for the whole law
    from crater_infer.comparison import loo as loo_module
    from crater_infer.comparison.records import Comparison, ModelRow

    psis = loo_module.psis_loo

    def one_unfitted(joint):
        loo, elpd_i, k = psis(joint)
        k = k.copy()
        k[0] = np.nan
        return loo, elpd_i, k

    monkeypatch.setattr(loo_module, "psis_loo", one_unfitted)
    ds, _ = campaign(tmp_path, "sh", keep=("Dc",), seed=6)
    result = compare(ds, ["sh"], method="laplace", draws=400, criteria=("loo",))
    row = result.models[0]
    assert math.isfinite(row.pareto_k_max) and row.pareto_k_max > 0
    assert row.n_high_k >= 1
    line = next(ln for ln in result.table().splitlines() if ln.startswith("sh "))
    assert f"{row.pareto_k_max:.2f}" in line
    fields = dataclasses.asdict(row)
    unfitted = Comparison(["Dc"], [ModelRow(**{**fields, "pareto_k_max": math.inf})], {}, "sh", "")
    line = next(ln for ln in unfitted.table().splitlines() if ln.startswith("sh "))
    assert " inf " in line


def test_psis_runs_once_per_fit_for_the_comparison_and_its_figures(tmp_path, monkeypatch):
    from crater_infer import plots
    from crater_infer.comparison import loo as loo_module

    calls = []
    real = loo_module.psis_loo

    def counted(joint):
        calls.append(joint.shape)
        return real(joint)

    monkeypatch.setattr(loo_module, "psis_loo", counted)
    ds, _ = campaign(tmp_path, "sh", keep=("Dc",), seed=6)
    result = compare(ds, ["sh", "quarter"], method="laplace", draws=300, criteria=("loo",))
    assert len(calls) == 2  # one per law
    k_before = result.fits["sh"].extra["psis"][2].copy()
    plots.pareto_k(result.fits["sh"])
    assert len(calls) == 2  # the figure reads the comparison's
    np.testing.assert_array_equal(result.fits["sh"].extra["psis"][2], k_before)


def test_psis_loo_equals_arviz_loo():
    """The comparison's PSIS-LOO (its weights and elpd for every observation at once) is
    ArviZ's, field for field."""
    import warnings

    import arviz_base
    import arviz_stats

    from crater_infer.comparison.loo import psis_loo

    rng = np.random.default_rng(2)
    joint = -0.5 * (rng.normal(size=(4, 500, 1)) - rng.normal(size=(1, 1, 60))) ** 2
    joint[..., 3] *= 40  # an influential observation: a high k
    ours, elpd_i, k = psis_loo(joint)
    dt = arviz_base.from_dict(
        {"posterior": {"_": np.zeros(joint.shape[:2])}, "log_likelihood": {"y": joint}}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = arviz_stats.loo(dt, var_name="y", pointwise=True)
    np.testing.assert_allclose(k, theirs.pareto_k.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(elpd_i, theirs.elpd_i.values, rtol=1e-12, atol=1e-12)
    for field in ("elpd", "se", "p"):
        assert getattr(ours, field) == pytest.approx(getattr(theirs, field), rel=1e-12)
    for field in ("n_samples", "n_data_points", "scale", "warning", "good_k"):
        assert getattr(ours, field) == getattr(theirs, field)
    assert ours.warning  # the influential one
    assert ours.log_weights.dims == theirs.log_weights.dims
    np.testing.assert_allclose(ours.log_weights.values, theirs.log_weights.values, atol=1e-10)
