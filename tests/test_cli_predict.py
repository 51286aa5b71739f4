"""``crater-infer predict``: the JSON contract, paper values, bad input."""

import json
import math
import subprocess
import sys

import pytest

from crater_infer.cli import main

WATER_31MM = ("predict", "--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm")
KEYS = {"Dc", "dc", "Dg", "Estar", "regime", "f", "We", "Re", "Fr_inv", "E", "U"}


def run(capsys, *argv):
    try:
        status = main(list(argv))
    except SystemExit as exit_:  # argparse's own usage errors
        status = exit_.code
    out = capsys.readouterr()
    return status, out.out, out.err


def test_predict_json_matches_paper_formulas(capsys):
    status, out, _ = run(
        capsys,
        *WATER_31MM,
        "--E",
        "6e-5J",
        "--json",
    )
    assert status == 0
    got = json.loads(out)
    assert KEYS <= set(got)
    rho, sigma, eta, D, E = 998.2, 0.07274, 1.002e-3, 3.1e-3, 6e-5
    U = math.sqrt(2 * E / (rho * math.pi * D**3 / 6))
    Dc = 1.74 * (rho * 9.81) ** -0.17 * D**0.32 * E**0.17
    assert got["E"] == pytest.approx(E)
    assert got["U"] == pytest.approx(U, rel=1e-12)
    assert got["Dc"] == pytest.approx(Dc, rel=1e-12)
    assert got["dc"] == pytest.approx(0.2 * Dc, rel=1e-12)
    assert got["f"] == pytest.approx(D**2 / Dc**2, rel=1e-12)
    assert got["We"] == pytest.approx(rho * U**2 * D / sigma, rel=1e-12)
    assert got["Re"] == pytest.approx(rho * U * D / eta, rel=1e-12)
    assert got["Fr_inv"] == pytest.approx(9.81 * D / (2 * U**2), rel=1e-12)
    assert got["Estar"] == pytest.approx(5.16e-5, rel=1e-2)
    assert got["regime"] == "above-Estar" and got["Dg"] is None


def test_predict_marble_regime_from_height(capsys):
    status, out, _ = run(
        capsys,
        *WATER_31MM,
        "--h",
        "2cm",
        "--json",
    )
    got = json.loads(out)
    assert status == 0 and got["regime"] == "marble"
    assert got["E"] < got["Estar"] and got["Dg"] > 0
    assert got["U"] == pytest.approx(math.sqrt(2 * 9.81 * 0.02), rel=3e-3)  # drag: -0.15%


def test_predict_constants_from_command_line(capsys):
    _, out, _ = run(
        capsys,
        "predict",
        "--liquid",
        "methanol",
        "--grain",
        "glass-215um",
        "--D",
        "2mm",
        "--U",
        "3m/s",
        "--model",
        "quarter",
        "--K",
        "0.9",
        "--json",
    )
    got = json.loads(out)
    assert got["Dc"] == pytest.approx(0.9 * (got["E"] / (2520 * 9.81)) ** 0.25, rel=1e-12)


def test_predict_human_readable(capsys):
    status, out, _ = run(
        capsys,
        *WATER_31MM,
        "--E",
        "1e-5J",
    )
    assert status == 0 and "Dc" in out and "marble" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["--liquid", "watr", "--grain", "glass-90um", "--D", "3mm", "--h", "1m"],
            "unknown liquid 'watr' (did you mean water",
        ),
        (
            ["--liquid", "water", "--grain", "glass-91um", "--D", "3mm", "--h", "1m"],
            "unknown grain 'glass-91um'",
        ),
        (
            ["--liquid", "water", "--grain", "glass-90um", "--D=-3mm", "--h", "1m"],
            "D must be a positive",
        ),
        (
            ["--liquid", "water", "--grain", "glass-90um", "--D", "3J", "--h", "1m"],
            "J is not a unit of length",
        ),
        (
            ["--liquid", "water", "--grain", "glass-90um", "--D", "3mm", "--h", "2s"],
            "not a unit of length",
        ),
        (
            ["--liquid", "water", "--grain", "glass-90um", "--D", "3mm", "--E", "lots"],
            "cannot read 'lots'",
        ),
        (
            ["--liquid", "water", "--grain", "glass-90um", "--D", "3mm", "--E", "1J", "--h", "1m"],
            "not allowed with",
        ),
        (
            [
                "--liquid",
                "water",
                "--grain",
                "glass-90um",
                "--D",
                "3mm",
                "--h",
                "1m",
                "--model",
                "sh2",
            ],
            "unknown law 'sh2'",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv, message):
    status, _, err = run(capsys, "predict", *argv)
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_console_script_no_traceback():
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "crater_infer.cli",
            "predict",
            "--liquid",
            "water",
            "--grain",
            "glass-90um",
            "--D",
            "3.1mm",
            "--h",
            "5kg",
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "not a unit of length" in p.stderr
