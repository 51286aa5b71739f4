"""A fit file is checked on load, and a user's observable cannot silently take a law's
constant: what a fit reads is what it says it is."""

import shutil

import jax.numpy as jnp
import netCDF4
import numpy as np
import pytest

import crater_infer as ci
from crater_infer.base.paths import data_dir
from crater_infer.cli import main

PREDICT = ["--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm", "--h", "20cm"]


def _tamper(src, dst, attrs=None, posterior=None):
    shutil.copy(src, dst)
    with netCDF4.Dataset(dst, "a") as nc:
        for k, v in (attrs or {}).items():
            nc.setncattr(k, v)
        for k, f in (posterior or {}).items():
            var = nc.groups["posterior"].variables[k]
            var[:] = f(np.asarray(var[:]))
    return dst


CASES = [
    ({"posterior": {"C": lambda v: np.full_like(v, np.nan)}}, "posterior 'C' holds NaN"),
    ({"posterior": {"sigma_Dc": lambda v: -v}}, "'sigma_Dc' has draws outside its prior"),
    ({"posterior": {"beta": lambda v: v * np.inf}}, "posterior 'beta' holds NaN or infinite"),
    ({"attrs": {"priors": "{not json"}}, "attribute 'priors' is not JSON"),
    ({"attrs": {"priors": '{"C": {"dist": "magic"}}'}}, "unknown dist"),
    ({"attrs": {"observables": "Dc,Vz"}}, "attribute 'observables' names 'Vz'"),
    ({"attrs": {"seed": "<script>"}}, "attribute 'seed' is '<script>', not a whole number"),
    ({"attrs": {"chains": "-4"}}, "attribute 'chains'"),
    ({"attrs": {"method": "magic"}}, "attribute 'method' is 'magic'"),
    ({"attrs": {"likelihood": "cauchy"}}, "attribute 'likelihood'"),
    ({"attrs": {"pool": "operator;rm -rf"}}, "attribute 'pool'"),
]


@pytest.mark.parametrize("how, words", CASES, ids=[w for _, w in CASES])
def test_a_tampered_fit_file_is_refused_in_one_line(dc_fit, tmp_path, capsys, how, words):
    _, _, path = dc_fit
    bad = _tamper(path, tmp_path / "bad.nc", **how)
    for argv in (["predict", "--fit", bad, *PREDICT], ["compare", "--fits", bad, path]):
        status = main([str(a) for a in argv])
        err = capsys.readouterr().err
        assert status == 2, err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert str(bad) in err and words in err, err
    with pytest.raises(ci.InputError, match="bad.nc"):
        ci.load_fit(bad)


def test_an_untampered_fit_file_loads(dc_fit):
    _, result, path = dc_fit
    loaded = ci.load_fit(path)
    assert loaded.parameters["C"]["mean"] == pytest.approx(result.parameters["C"]["mean"])


KAPPA = {"prior": {"dist": "lognormal", "loc": -2.0, "scale": 0.5}, "default": 0.13}
SHADOW = {"prior": {"dist": "lognormal", "loc": 0.0, "scale": 0.5}, "default": 1.0}


def test_an_observable_may_not_shadow_a_laws_parameter():
    def log_volume(p, x, log_Dc):
        return jnp.log(p["C"]) + 3 * log_Dc

    with pytest.raises(ci.InputError, match="'Vc'.*'C' is also a parameter of the law 'sh'"):
        ci.register_observable("Vc", log_volume, {"C": SHADOW}, unit="mm^3")
    with pytest.raises(
        ci.InputError, match="'Vc'.*'phi_c' (is also a parameter|is taken by the package)"
    ):
        ci.register_observable("Vc", log_volume, {"phi_c": SHADOW}, unit="mm^3")
    assert "Vc" not in ci.physics.OBSERVABLES


def test_a_law_registered_after_an_observable_may_not_shadow_it(tmp_path):
    from .helpers import campaign

    ci.register_observable(
        "Vk",
        lambda p, x, log_Dc: jnp.log(p["kappa_k"]) + 3 * log_Dc,
        {"kappa_k": KAPPA},
        unit="mm^3",
    )
    try:
        ci.register_law(
            "toy-k",
            lambda p, x: jnp.log(p["kappa_k"] * x.D**0.8),
            {"kappa_k": SHADOW},
        )
        ds, _ = campaign(tmp_path, keep=("Dc",))
        ds["Vk"] = ds["Dc"] ** 3 * 0.13
        with pytest.raises(
            ci.InputError, match="'Vk'.*'kappa_k' is also a parameter of the law 'toy-k'"
        ):
            ci.fit(ds, "toy-k", method="laplace", draws=100)
    finally:
        ci.unregister_law("toy-k")
        ci.unregister_observable("Vk")


def test_a_laws_file_registering_one_name_twice_is_refused(tmp_path, capsys):
    folder = tmp_path / "c"
    shutil.copytree(data_dir() / "quarter-demo", folder)
    (folder / "laws.py").write_text(
        "import jax.numpy as jnp, crater_infer as ci\n"
        "K = {'prior': {'dist': 'lognormal', 'loc': -2.0, 'scale': 0.5}, 'default': 0.13}\n"
        "for _ in range(2):\n"
        "    ci.register_observable('Vtwice', lambda p, x, l: jnp.log(p['kv2']) + 3 * l,"
        " {'kv2': K}, unit='mm^3')\n"
    )
    with open(folder / "campaign.toml", "a") as fh:
        fh.write('\n[laws]\nfile = "laws.py"\n')
    status = main(["validate", str(folder)])
    err = capsys.readouterr().err
    try:
        assert status == 2 and "'Vtwice' is registered twice" in err, err
        assert "laws.py, line 4" in err
    finally:
        if "Vtwice" in ci.physics.OBSERVABLES:
            ci.unregister_observable("Vtwice")
    status = main(["validate", str(folder)])  # the same file again: the same refusal
    assert status == 2
    if "Vtwice" in ci.physics.OBSERVABLES:
        ci.unregister_observable("Vtwice")


@pytest.mark.parametrize("kind", ["fifo", "device", "dangling", "folder"])
def test_a_fit_that_is_not_a_regular_file_is_named_as_what_it_is(tmp_path, capsys, kind):
    import os

    from .helpers import run_cli

    path = tmp_path / "f.nc"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")
    elif kind == "dangling":
        path.symlink_to(tmp_path / "gone.nc")
    else:
        path.mkdir()
    said = {"fifo": "not a regular file", "device": "not a regular file",
            "dangling": "a link to nothing", "folder": "a folder"}[kind]  # fmt: skip
    argv = ["predict", "--fit", str(path), "--liquid", "water", "--grain", "glass-90um"]
    status, _, err = run_cli(capsys, [*argv, "--D", "3mm", "--h", "0.1m"])
    assert status == 2 and said in err and len(err.splitlines()) == 1, err
