"""The command line's edges: huge numbers refused by the parser, a print in a laws file
keeping --json on standard output, plain signs on an ASCII terminal, a report on campaigns
without crater diameters, a worker loading a campaign's own law."""

import json
import os
import re
import shutil
import subprocess
import sys

import pytest

import crater_infer as ci

from .helpers import DATA, campaign, one_line, run_cli

_run, _one_line = run_cli, one_line


# the command line's small edges


@pytest.mark.parametrize(
    "argv, words",
    [
        (["fit", DATA / "quarter-demo", "--seed", str(2**63)], ["--seed", "largest allowed"]),
        (["design", DATA / "quarter-demo", "--seed", str(2**64), "--out", "p.csv"], ["--seed"]),
        (["fit", DATA / "quarter-demo", "--draws", "1000000000"], ["--draws", "100000"]),
    ],
)
def test_huge_numbers_are_refused_by_the_parser(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    status, _, err = _run(capsys, argv)
    assert status == 2
    _one_line(err, *words)


@pytest.mark.slow
def test_a_print_in_a_laws_file_keeps_json_on_stdout(tmp_path, capsys):
    from .helpers import LAWS_PY, campaign_with_laws

    folder = campaign_with_laws(tmp_path, "print('hello from the lab')\n" + LAWS_PY)
    try:
        argv = ["fit", folder, "--model", "campaign-viscous", "--method", "laplace", "--json"]
        status, out, err = _run(capsys, argv)
        assert status in (0, 3), err
        assert json.loads(out)["model"] == "campaign-viscous"
        assert "hello from the lab" in err
    finally:
        ci.LAWS.pop("campaign-viscous", None)


@pytest.mark.slow
def test_an_ascii_terminal_gets_plain_signs(tmp_path):
    cs = [
        str(campaign(tmp_path, keep=("Dc",), seed=k, name=f"c{k}")[0].attrs["path"])
        for k in range(2)
    ]
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "crater_infer.cli",
            "fit-many",
            *cs,
            "--model",
            "sh",
            "--method",
            "laplace",
        ],
        env={**os.environ, "PYTHONIOENCODING": "ascii"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode in (0, 3), run.stderr
    assert "+-" in run.stdout and "2 fits in" in run.stdout


@pytest.mark.slow
def test_report_on_campaigns_without_crater_diameters(tmp_path, capsys):
    for keep in (("morphology",), ("Dg",)):
        name = "only-" + keep[0]
        folder = campaign(tmp_path, keep=keep, name=name)[0].attrs["path"]
        out = tmp_path / f"{name}.html"
        argv = ["report", folder, "--models", "sh,quarter", "--method", "laplace", "--out", out]
        status, _, err = _run(capsys, argv)
        assert status == 0, err
        page = out.read_text()
        assert 'id="crater diameter"' not in page and "Which law" in page
        if keep == ("Dg",):
            assert 'id="residue"' in page


def test_a_worker_loads_a_campaigns_own_law_from_its_file(tmp_path):
    from crater_infer.workflows.batch import _fit_task

    from .helpers import campaign_with_laws

    folder = campaign_with_laws(tmp_path)
    twin = tmp_path / "twin"
    shutil.copytree(folder, twin)  # another session of the lab, with its copy of laws.py
    try:
        ci.LAWS.pop("campaign-viscous", None)  # a fresh worker has never seen the law
        row = _fit_task((str(folder), "campaign-viscous", {"method": "laplace"}, None))
        assert "kv" in row["parameters"]
        ci.load_laws(twin)  # the same law from an identical file: not a conflict
    finally:
        ci.LAWS.pop("campaign-viscous", None)


def test_the_program_leaves_its_objects_to_the_system(monkeypatch):
    """``crater-infer`` is :func:`console`: main's status, then the heap frozen (no last
    collection of it one object at a time)."""
    import gc
    import importlib
    import tomllib
    from pathlib import Path

    module = importlib.import_module("crater_infer.cli.main")  # not the function cli.main
    pyproject = Path(__file__).parents[1] / "pyproject.toml"
    scripts = tomllib.loads(pyproject.read_text())["project"]["scripts"]
    assert scripts["crater-infer"] == "crater_infer.cli:console"

    monkeypatch.setattr(module, "main", lambda: 7)
    try:
        assert module.console() == 7
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


def test_one_reader_of_name_value_lists_says_what_is_wrong():
    from crater_infer.cli.options import name_values
    from crater_infer.errors import InputError

    assert name_values("C=1.7, beta = 0.16", "--params", "C=1.74") == {"C": 1.7, "beta": 0.16}
    assert name_values("", "--params", "C=1.74") == {}
    for text, said in (
        ("C", "'C' needs a value, e.g. C=1.0"),
        ("C=", "'C=' needs a value"),
        ("C=fast", "cannot read 'C=fast'; write name=value pairs, e.g. C=1.74"),
        ("=1", "cannot read '=1'"),
        ("C=1,C=2", "names 'C' twice"),
    ):
        with pytest.raises(InputError, match=re.escape(said)):
            name_values(text, "--params", "C=1.74")
