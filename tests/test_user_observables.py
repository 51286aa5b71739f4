"""A user's own observable, defined here alone: registered and checked, read from a CSV in
any unit, simulated, fitted, predicted, checked and compared like a shipped one."""

import json

import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

import crater_infer as ci
from crater_infer import physics as ph
from crater_infer.campaign import schema
from crater_infer.cli import main

# the crater's volume, a bowl: V = kappa D_c^3 (kappa about pi/24 for a paraboloid whose
# depth is a fifth of its diameter)
KAPPA = {"prior": {"dist": "lognormal", "loc": -2.0, "scale": 0.5}, "default": 0.13}


def log_volume(p, x, log_Dc):
    return jnp.log(p["kappa"]) + 3 * log_Dc


@pytest.fixture
def volume():
    o = ci.register_observable(
        "Vc", log_volume, {"kappa": KAPPA}, unit="mm^3", reference="this test",
        meaning="the crater volume", plausible=(1e-15, 1e-4),
    )  # fmt: skip
    yield o
    ci.unregister_observable("Vc")


def test_a_registered_observable_is_a_record_the_schema_reads(volume):
    assert ph.OBSERVABLES["Vc"] is volume and "Vc" in ph.sizes()
    assert volume.params == ("kappa", "sigma_Vc") and volume.si_unit == "m ** 3"
    assert schema.MEANINGS["Vc"] == "the crater volume"
    assert schema.implausible("Vc", 1.0).startswith("implausible for Vc")
    ci.unregister_observable("Vc")
    assert "Vc" not in ph.OBSERVABLES and "Vc" not in schema.IMPACT_COLUMNS
    assert ph.sizes() == ph.SIZES
    ci.register_observable("Vc", log_volume, {"kappa": KAPPA}, unit="mm^3")  # for the fixture


def test_bad_observables_are_refused_naming_the_observable():
    def bad(log_value, name="Vbad", params=None, **kw):
        return ci.register_observable(name, log_value, params or {"kappa": KAPPA}, **kw)

    with pytest.raises(ci.InputError, match="'Vbad'.*log_value is nan"):
        bad(lambda p, x, log_Dc: jnp.log(-p["kappa"]) + log_Dc, unit="mm^3")
    with pytest.raises(ci.InputError, match="'Vbad'.*shape"):
        bad(lambda p, x, log_Dc: jnp.sum(log_Dc) * p["kappa"], unit="mm^3")
    with pytest.raises(ci.InputError, match="'Vbad'.*does not depend on 'kappa'"):
        bad(lambda p, x, log_Dc: 3 * log_Dc + 0 * p["kappa"], unit="mm^3")
    with pytest.raises(ci.InputError, match="'Vbad'.*jax.numpy"):
        bad(lambda p, x, log_Dc: np.log(np.asarray(log_Dc)) * p["kappa"], unit="mm^3")
    with pytest.raises(ci.InputError, match="not a unit pint knows"):
        bad(log_volume, unit="furlongs^3 per")
    with pytest.raises(ci.InputError, match="shipped with crater_infer"):
        bad(log_volume, name="Dc", unit="mm")
    with pytest.raises(ci.InputError, match="a column or name the package uses"):
        bad(log_volume, name="rho", unit="mm")
    with pytest.raises(ci.InputError, match="taken by the package"):
        bad(log_volume, params={"alpha": KAPPA}, unit="mm^3")
    assert "Vbad" not in ph.OBSERVABLES and "Vbad" not in schema.IMPACT_COLUMNS


@pytest.mark.slow
def test_an_observable_of_the_users_goes_end_to_end(volume, tmp_path, capsys):
    # simulated with it (after every shipped draw: the shipped columns are as without it)
    truth_kappa = 0.13
    folder = ci.simulate_campaign(tmp_path / "vol", "sh", design="small", seed=3)
    ci.unregister_observable("Vc")
    plain = ci.simulate_campaign(tmp_path / "plain", "sh", design="small", seed=3)
    ci.register_observable("Vc", log_volume, {"kappa": KAPPA}, unit="mm^3")
    a, b = ci.load_campaign(folder), ci.load_campaign(plain)
    assert np.array_equal(a.Dc.values, b.Dc.values) and "Vc" not in b
    # the column in another unit of volume, microlitres (1 ul = 1 mm^3), with errors
    table = pd.read_csv(folder / "impacts.csv")
    v = table.pop("Vc [m ** 3]")
    table["Vc [ul]"] = v * 1e9
    table["Vc_err [ul]"] = 0.02 * v * 1e9
    table.to_csv(folder / "impacts.csv", index=False)
    ds = ci.load_campaign(folder)
    assert np.allclose(ds.Vc.values, v.values, rtol=1e-12) and ds.Vc.attrs["units"] == "m ** 3"
    fit = ci.fit(folder, "sh", method="laplace", observables=("Dc", "Vc"), draws=1000)
    assert fit.spec.observables == ("Dc", "Vc")
    k = fit.parameters["kappa"]
    assert abs(k["mean"] - truth_kappa) < 4 * k["sd"], k  # the truth at a 99.99% level
    assert "sigma_Vc" in fit.parameters
    dt = fit.datatree
    for group in ("observed_data", "posterior_predictive", "prior_predictive", "log_likelihood"):
        assert "Vc" in dt[group], group
    assert not any("Vc" in w for w in fit.diagnostics.sentences())  # the true law: no misfit
    # predicted at a new impact, in its own unit
    new = ci.load_campaign(folder).isel(impact=[0, 5])
    pred = fit.predict(new)
    s = pred.summary
    assert (s["Vc_low"] < s["Vc_median"]).all() and (s["Vc_median"] < s["Vc_high"]).all()
    assert pred.draws["Vc"].attrs["units"] == "m ** 3"
    # compared per observable, drawn and reported
    result = ci.compare(folder, ["sh", "quarter"], method="laplace", observables=("Dc", "Vc"))
    assert "Vc" in result.models[0].per_observable
    from crater_infer import plots

    fig = plots.predictive(fit)
    assert "Vc" in " ".join(ax.get_title() for ax in fig.axes)
    out = tmp_path / "report.html"
    ci.write_report(fits=result.fits, out=out, say=lambda _: None)
    assert "Vc" in out.read_text()
    # and from the command line, a table of D_c and the volume only: fit --json, predict
    keep = [c for c in table.columns if not c.startswith(("dc", "Dg", "morphology"))]
    table[keep].to_csv(tmp_path / "volumes.csv", index=False)
    argv = ["fit", str(tmp_path / "volumes.csv"), "--method", "laplace", "--draws", "200"]
    assert main([*argv, "--json", "--out", str(tmp_path / "v.nc")]) == 0
    got = json.loads(capsys.readouterr().out)
    assert "kappa" in got["parameters"] and got["observables"] == ["Dc", "Vc"]
    argv = ["predict", "--fit", str(tmp_path / "v.nc"), "--liquid", "water"]
    assert main([*argv, "--grain", "glass-90um", "--D", "3mm", "--h", "20cm"]) == 0
    assert "Vc " in capsys.readouterr().out


LAWS_PY = """
import jax.numpy as jnp
import crater_infer as ci

ci.register_observable(
    "Vc",
    lambda p, x, log_Dc: jnp.log(p["kappa"]) + 3 * log_Dc,
    {"kappa": {"prior": {"dist": "lognormal", "loc": -2.0, "scale": 0.5}, "default": 0.13}},
    unit="mm^3",
)
"""


def test_a_campaigns_laws_file_may_register_observables(tmp_path):
    folder = tmp_path / "own"
    ci.simulate_campaign(folder, "sh", design="small", seed=2)
    (folder / "laws.py").write_text(LAWS_PY)
    toml = (folder / "campaign.toml").read_text()
    (folder / "campaign.toml").write_text('[laws]\nfile = "laws.py"\n\n' + toml)
    try:
        ci.load_laws(folder)
        assert ph.OBSERVABLES["Vc"].origin.endswith("laws.py")
        ci.load_laws(folder)  # loading the same file again replaces it quietly
    finally:
        ci.unregister_observable("Vc")
