"""The options as two records (crater_infer.base.options: Sampling, how a fit draws; Model,
what it fits): built once by the command line or the caller, the same on every command
that fits, handed whole to the fits, saved in a fit's file and restored from it."""

import pytest

import crater_infer as ci
from crater_infer.base.options import (
    CALIBRATION,
    DEFAULTS,
    FIELDS,
    MODEL_FIELDS,
    Model,
    Sampling,
    model_of,
    sampling_of,
)
from crater_infer.cli import build_parser
from crater_infer.cli.options import model, sampling

FITTING = ("fit", "compare", "calibrate", "fit-many", "report", "design")
GIVEN = [
    "--method", "laplace", "--chains", "3", "--draws", "120", "--warmup", "50",
    "--mcse", "0.05", "--target-accept", "0.93", "--svi-steps", "300", "--seed", "7",
]  # fmt: skip
WANTED = Sampling(
    method="laplace",
    chains=3,
    draws=120,
    warmup=50,
    mcse=0.05,
    target_accept=0.93,
    seed=7,
    svi_steps=300,
)
POSITIONAL = {
    "fit": ["c"],
    "compare": ["c"],
    "calibrate": ["--out", "o"],
    "fit-many": ["c", "--model", "sh"],
    "report": ["c"],
    "design": ["c"],
}


@pytest.mark.parametrize("command", FITTING)
def test_every_command_that_fits_takes_the_same_sampling_options(command):
    args = build_parser().parse_args([command, *POSITIONAL[command], *GIVEN])
    assert sampling(args) == WANTED


def test_each_commands_defaults_are_the_records():
    for command in FITTING:
        args = build_parser().parse_args([command, *POSITIONAL[command]])
        assert sampling(args) == (CALIBRATION if command == "calibrate" else DEFAULTS), command


def test_keyword_shortcuts_change_the_record_and_unknown_ones_are_refused():
    assert sampling_of(chains=2, seed=3) == Sampling(chains=2, seed=3)
    assert sampling_of(Sampling(draws=50), chains=2) == Sampling(draws=50, chains=2)
    assert sampling_of(mcse=None).mcse is None  # NUTS draws them all
    with pytest.raises(TypeError, match="unknown sampling option 'chain'; the options are"):
        sampling_of(chain=2)
    assert set(FIELDS) >= {"method", "chains", "draws", "warmup", "mcse", "target_accept"}


def test_every_field_but_progress_has_a_flag_and_a_file_attribute():
    assert set(FIELDS) - {"progress"} == {k.lstrip("-").replace("-", "_") for k in GIVEN[::2]}
    record = Sampling(method="svi", draws=50, svi_steps=300, seed=4)  # mcse: NUTS's alone
    assert Sampling.from_attrs(record.to_attrs(50, mcmc=False)) == record
    stopped = Sampling(draws=1000, mcse=0.05, target_accept=0.9)
    attrs = stopped.to_attrs(250, mcmc=True)  # NUTS stopped early: 250 of 1,000 draws
    assert attrs["draws"] == 250 and Sampling.from_attrs(attrs) == stopped


def test_a_fits_record_is_saved_and_restored(dc_fit):
    folder, result, path = dc_fit  # laplace, 1000 draws
    assert result.sampling == Sampling(method="laplace", draws=1000)
    assert ci.load_fit(path).sampling == result.sampling


def test_fit_and_compare_take_a_record_whole(dc_fit):
    folder, _, _ = dc_fit
    record = Sampling(method="laplace", chains=2, draws=200, target_accept=0.93, seed=5)
    one = ci.fit(folder, "sh", sampling=record, sensitivity=False)
    assert one.sampling == record
    assert ci.fit(folder, "sh", sampling=record, seed=6, sensitivity=False).seed == 6
    result = ci.compare(folder, ["sh", "quarter"], sampling=record, criteria=("loo",))
    assert {f.sampling for f in result.fits.values()} == {record}
    with pytest.raises(TypeError, match="unknown sampling option"):
        ci.compare(folder, ["sh"], sampling=record, chain=2)


MODEL_GIVEN = {
    "fit": ["--model", "quarter", "--likelihood", "student", "--pool", "session:Dc,liquid",
            "--eiv", "--observables", "Dc,Dg"],
    "compare": ["--likelihood", "student", "--pool", "liquid", "--observables", "Dc"],
    "calibrate": ["--model", "quarter", "--pool", "session:Dc", "--observables", "Dc"],
    "report": ["--likelihood", "student", "--pool", "session:Dc", "--observables", "Dc,Dg"],
    "fit-many": ["--pool", "grain", "--observables", "Dc"],
}  # fmt: skip
MODEL_WANTED = {
    "fit": Model("quarter", "student", ("session:Dc", "liquid"), True, ("Dc", "Dg")),
    "compare": Model("sh", "student", ("liquid",), observables=("Dc",)),
    "calibrate": Model("quarter", pool=("session:Dc",), observables=("Dc",)),
    "report": Model("sh", "student", ("session:Dc",), observables=("Dc", "Dg")),
    "fit-many": Model("sh", pool=("grain",), observables=("Dc",)),
}


@pytest.mark.parametrize("command", sorted(MODEL_GIVEN))
def test_the_command_line_builds_the_model_record_once(command):
    args = build_parser().parse_args([command, *POSITIONAL[command], *MODEL_GIVEN[command]])
    assert model(args) == MODEL_WANTED[command]
    if command in ("compare", "report"):  # each law in the one record
        assert model(args, "quarter") == MODEL_WANTED[command].but(law="quarter")


def test_model_shortcuts_replace_the_records_fields_given_and_unknown_ones_are_refused():
    robust = Model("quarter", likelihood="student", pool=["liquid"])
    assert robust.pool == ("liquid",)  # sequences as tuples: equal records compare equal
    assert model_of("quarter", likelihood="student", pool=("liquid",)) == robust
    assert model_of(robust, likelihood=None, eiv=None) is robust  # None: not given
    assert model_of(robust, eiv=True) == Model("quarter", "student", ("liquid",), True)
    assert model_of(None) == Model()
    with pytest.raises(TypeError, match="unknown model option 'pools'; the options are"):
        model_of("sh", pools=("liquid",))
    with pytest.raises(TypeError, match="a law's name or a Model record"):
        model_of(3)
    assert set(MODEL_FIELDS) == {"law", "likelihood", "pool", "eiv", "observables", "priors"}


def test_a_fits_model_is_saved_and_restored_and_refits_the_same(dc_fit):
    folder, result, path = dc_fit
    assert result.model == Model("sh", observables=("Dc",), priors=result.priors)
    loaded = ci.load_fit(path)
    assert loaded.model == result.model
    again = ci.fit(folder, loaded.model, sampling=loaded.sampling, sensitivity=False)
    assert again.priors == result.priors and again.model == result.model
    for k in ("mean", "sd"):
        assert again.parameters["beta"][k] == result.parameters["beta"][k]  # the same draws


def test_fit_compare_and_calibrate_take_a_model_record_whole(dc_fit):
    folder, _, _ = dc_fit
    fast = Sampling(method="laplace", draws=200)
    student = Model("quarter", likelihood="student", observables=("Dc",))
    one = ci.fit(folder, student, sampling=fast, sensitivity=False)
    assert one.spec.likelihood == "student" and one.spec.law == "quarter"
    assert ci.fit(folder, student, likelihood="lognormal", sampling=fast).spec.likelihood == (
        "lognormal"
    )  # a shortcut given replaces the record's
    result = ci.compare(folder, [student, Model("sh", likelihood="student")], sampling=fast,
                        criteria=("loo",))  # fmt: skip
    assert {f.spec.likelihood for f in result.fits.values()} == {"student"}
    assert set(result.fits) == {"quarter", "sh"}
    with pytest.raises(ci.InputError, match="name each model once"):
        ci.compare(folder, [student, "quarter"], sampling=fast)
    with pytest.raises(ci.InputError, match="without likelihood, eiv or priors"):
        ci.calibrate(student, 20, sampling=fast)


@pytest.mark.parametrize("command", ["compare", "report"])
def test_model_options_beside_saved_fits_are_refused(command, tmp_path, capsys):
    from .helpers import run_cli

    out = tmp_path / "out"
    argv = [command, "--fits", str(tmp_path / "a.nc"), "--pool", "session", "--out", str(out)]
    status, _, err = run_cli(capsys, argv)
    assert status == 2 and "--pool is for the fits" in err and "keep the model" in err, err
    assert "Traceback" not in err and not out.exists()
    argv = [command, "--fits", str(tmp_path / "a.nc"), "--models", "sh", "--out", str(out)]
    status, _, err = run_cli(capsys, argv)
    assert status == 2 and "--models names the laws" in err and not out.exists(), err
