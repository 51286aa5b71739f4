"""A law is one record: a toy law defined here alone works through every command."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import crater_infer as ci
from crater_infer import physics as ph
from crater_infer.cli import build_parser, main

from .helpers import DATA, campaign_with_laws

TOY = "sh-viscous"


def toy_log_dc(p, x):
    """S-H with a viscous correction: D_c = C D Pi^beta (1 + eta / 1 mPa s)^(-kv)."""
    log_pi = jnp.log(x.E) - jnp.log(x.rho * ph.G) - 4 * jnp.log(x.D)
    return jnp.log(p["C"]) + jnp.log(x.D) + p["beta"] * log_pi - p["kv"] * jnp.log1p(x.eta / 1e-3)


TOY_PARAMS = {
    "C": {"prior": {"dist": "lognormal", "loc": math.log(1.8), "scale": 0.5}, "default": 1.74},
    "beta": {"prior": {"dist": "uniform", "low": 1 / 7, "high": 1 / 4}, "default": 0.17},
    "kv": {"prior": {"dist": "normal", "loc": 0.0, "scale": 0.2}, "default": 0.05},
}


@pytest.fixture
def toy():
    law = ci.register_law(TOY, toy_log_dc, TOY_PARAMS, prefactor="C", reference="this test")
    yield law
    ci.unregister_law(TOY)


def test_registered_law_is_listed_with_its_record(toy):
    assert TOY in ci.LAWS and ci.LAWS[TOY] is toy
    assert toy.params["kv"].prior["dist"] == "normal" and toy.params["kv"].default == 0.05
    assert toy.prefactor == "C" and toy.origin == "python"
    # ln D_c is the law's log_diameter (dc is the depth)
    assert toy.log_diameter is toy_log_dc


def test_predict_python_and_command_line(toy, capsys):
    water, glass = ci.get_liquid("water"), ci.get_grain("glass-90um")
    out = ci.predict_impact(water, glass, 3.1e-3, E=6e-5, law=TOY, params={"kv": 0.1})
    pi = 6e-5 / (water.rho * 9.81 * 3.1e-3**4)
    expected = 1.74 * 3.1e-3 * pi**0.17 * (1 + water.eta / 1e-3) ** -0.1
    assert out["Dc"] == pytest.approx(expected, rel=1e-12)
    assert out["params"]["kv"] == 0.1 and out["Estar"] is not None

    assert "--kv" in build_parser().format_help() or "--kv" in _predict_help()
    status = main(
        ["predict", "--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm"]
        + ["--E", "6e-5J", "--model", TOY, "--kv", "0.1", "--json"]
    )
    got = json.loads(capsys.readouterr().out)
    assert status == 0 and got["Dc"] == pytest.approx(expected, rel=1e-12)


def _predict_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices["predict"].format_help()


def test_predict_help_lists_the_new_parameter(toy):
    assert "--kv" in _predict_help()


def test_simulate_fit_and_compare_the_toy_law(toy, tmp_path):
    impacts, _, truth = ci.simulate(TOY, {"kv": 0.3}, design="small", seed=4)
    assert truth["params"]["kv"] == 0.3 and truth["params"]["C"] == 1.74 and truth["law"] == TOY
    folder = ci.simulate_campaign(tmp_path / "toy", TOY, {"kv": 0.3}, design="small", seed=4)
    ds = ci.load_campaign(folder)
    result = ci.fit(ds, TOY, method="laplace", draws=500, observables=("Dc",))
    kv = result.parameters["kv"]
    assert abs(kv["mean"] - 0.3) < 4 * kv["sd"]  # the truth at a 99.99% level
    assert json.loads(result.datatree.attrs["priors"])["kv"]["dist"] == "normal"
    pooled = ci.fit(ds, TOY, method="laplace", draws=200, observables=("Dc",), pool=("grain",))
    assert "z_grain" in pooled.datatree.posterior
    comparison = ci.compare(
        ds, [TOY, "sh"], method="laplace", criteria=("loo",), observables=("Dc",), draws=500
    )
    assert comparison.best == TOY  # the truth, with a viscous correction sh lacks
    assert {m.model for m in comparison.models} == {TOY, "sh"}


def _bad(log_dc, params=None, **kw):
    return ci.register_law("bad-law", log_dc, params or TOY_PARAMS, **kw)


def test_bad_user_laws_are_refused_before_any_sampling():
    with pytest.raises(ci.InputError, match="'bad-law'.*log_diameter is nan"):
        _bad(lambda p, x: jnp.log(p["C"] - 2.0) + p["beta"] * p["kv"] * x.D)
    with pytest.raises(ci.InputError, match="'bad-law'.*shape"):
        _bad(lambda p, x: jnp.sum(toy_log_dc(p, x)))
    with pytest.raises(ci.InputError, match="'bad-law'.*cannot be evaluated and differentiated"):
        _bad(lambda p, x: np.log(np.asarray(toy_log_dc(p, x))))
    with pytest.raises(ci.InputError, match="does not depend on 'kv'"):
        _bad(lambda p, x: jnp.log(p["C"]) + p["beta"] * jnp.log(x.E) + 0 * p["kv"])
    with pytest.raises(ci.InputError, match="prefactor 'K' is not one of its parameters"):
        _bad(toy_log_dc, prefactor="K")
    with pytest.raises(ci.InputError, match="taken by the package"):
        _bad(toy_log_dc, {"sigma_Dc": TOY_PARAMS["kv"]})
    with pytest.raises(ci.InputError, match="prior for 'kv'"):
        _bad(toy_log_dc, {**TOY_PARAMS, "kv": {"prior": {"dist": "normal"}, "default": 0}})
    assert "bad-law" not in ci.LAWS


def test_an_existing_name_is_refused_unless_replaced(toy):
    with pytest.raises(ci.InputError, match="a law called 'sh' exists"):
        ci.register_law("sh", toy_log_dc, TOY_PARAMS)
    with pytest.raises(ci.InputError, match=f"a law called '{TOY}' exists"):
        ci.register_law(TOY, toy_log_dc, TOY_PARAMS)
    again = ci.register_law(TOY, toy_log_dc, TOY_PARAMS, replace=True)
    assert ci.LAWS[TOY] is again


def test_a_campaigns_own_law_fits_from_the_command_line(tmp_path, capsys):
    folder = campaign_with_laws(tmp_path)
    try:
        argv = ["fit", str(folder), "--model", "campaign-viscous", "--method", "laplace"]
        status = main([*argv, "--draws", "200", "--json"])
        out, err = capsys.readouterr()
        assert status == 0, err
        assert "running the campaign's code" in err and "laws.py" in err
        got = json.loads(out)
        assert got["model"] == "campaign-viscous" and "kv" in got["parameters"]
        # loading the same campaign again in the same process replaces its laws quietly
        assert main([*argv, "--draws", "100"]) == 0
    finally:
        ci.LAWS.pop("campaign-viscous", None)


def test_a_campaign_law_is_named_in_python_until_loaded(tmp_path):
    folder = campaign_with_laws(tmp_path)
    with pytest.raises(ci.InputError, match="load them first with crater_infer.load_laws"):
        ci.fit(folder, "campaign-viscous", method="laplace")
    try:
        assert ci.load_laws(folder) == ["campaign-viscous"]
    finally:
        ci.LAWS.pop("campaign-viscous", None)


def test_a_failing_laws_file_names_its_line(tmp_path, capsys):
    folder = campaign_with_laws(tmp_path, "x = 1\nraise RuntimeError('no such constant')\n")
    status = main(["fit", str(folder), "--method", "laplace"])
    err = capsys.readouterr().err
    assert status == 2 and "laws.py, line 2" in err and "no such constant" in err
    assert "Traceback" not in err


def test_saved_fits_compare_from_their_files(tmp_path, capsys):
    ci.simulate_campaign(tmp_path / "c", "quarter", design="small", seed=3)
    files = []
    for law in ("quarter", "sh"):
        out = tmp_path / f"{law}.nc"
        argv = ["fit", str(tmp_path / "c"), "--model", law, "--method", "laplace"]
        assert main([*argv, "--draws", "400", "--out", str(out)]) == 0
        files.append(str(out))
    capsys.readouterr()
    status = main(["compare", "--fits", *files, "--criteria", "loo", "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    got = json.loads(out)
    assert got["best"] == "quarter" and {m["model"] for m in got["models"]} == {"quarter", "sh"}

    # in Python too, from load_fit; the same numbers as from the files on the command line
    again = ci.compare([ci.load_fit(f) for f in files], criteria=("loo",))
    assert [m.elpd_loo for m in again.models] == pytest.approx(
        [m["elpd_loo"] for m in got["models"]], rel=1e-9
    )

    # fits of other observations are refused
    ci.simulate_campaign(tmp_path / "d", "quarter", design="small", seed=4)
    other = tmp_path / "other.nc"
    argv = ["fit", str(tmp_path / "d"), "--model", "sh", "--method", "laplace"]
    assert main([*argv, "--draws", "100", "--out", str(other)]) == 0
    capsys.readouterr()
    status = main(["compare", "--fits", files[0], str(other)])
    assert status == 2 and "different observations" in capsys.readouterr().err


def test_compare_needs_a_campaign_or_fits(capsys):
    assert main(["compare"]) == 2
    assert "give a campaign" in capsys.readouterr().err
    assert main(["compare", str(DATA / "quarter-demo"), "--fits", "a.nc"]) == 2
