"""The sampling options as one record (crater_infer.base.options.Sampling): built once by
the command line or the caller, the same on every command that fits, handed whole to the
fits, saved in a fit's file and restored from it."""

import pytest

import crater_infer as ci
from crater_infer.base.options import CALIBRATION, DEFAULTS, FIELDS, Sampling, sampling_of
from crater_infer.cli import build_parser
from crater_infer.cli.options import sampling

FITTING = ("fit", "compare", "calibrate", "fit-many", "report", "design")
GIVEN = [
    "--method", "laplace", "--chains", "3", "--draws", "120", "--warmup", "50",
    "--mcse", "0.05", "--target-accept", "0.93", "--seed", "7",
]  # fmt: skip
WANTED = Sampling(
    method="laplace", chains=3, draws=120, warmup=50, mcse=0.05, target_accept=0.93, seed=7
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
