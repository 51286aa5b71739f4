"""Dask's edges: cluster options checked before any work, a scheduler that does not
answer said in one line, an interrupted batch returning what finished, and calibration
keeping its work and saying what its verdict means."""

import json
from pathlib import Path

import pytest

import crater_infer as ci

from .helpers import DATA, one_line, run_cli

_run, _one_line = run_cli, one_line


def _files(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*"))


# Dask's edges


@pytest.mark.parametrize(
    "options, words",
    [
        (["--scheduler", "notaurl"], ["not a Dask scheduler address", "tcp://HOST:PORT"]),
        (["--scheduler", "http://example:8786/"], ["not a Dask scheduler address"]),
        (["--scheduler", ""], ["not a Dask scheduler address"]),
        (["--workers", "50"], ["--workers 50", "at most"]),
    ],
)
def test_cluster_options_are_checked_before_any_work(tmp_path, capsys, options, words):
    for command in (
        ["calibrate", "--model", "sh", "--n", "10", "--out", tmp_path / "sbc"],
        ["fit-many", DATA / "quarter-demo", "--model", "sh"],
    ):
        status, _, err = _run(capsys, [*command, *options])
        assert status == 2
        _one_line(err, *words)
    assert _files(tmp_path) == []


def test_a_scheduler_that_does_not_answer_is_said_in_one_line(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a free port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    status, _, err = _run(
        capsys,
        [
            "fit-many",
            DATA / "quarter-demo",
            "--model",
            "sh",
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
        ],
    )
    assert status == 2
    _one_line(err, "no Dask scheduler answered", "dask scheduler")


def test_an_interrupted_batch_returns_what_finished():
    from crater_infer.workflows.batch import run_batch

    def task(i):
        if i == 3:
            raise KeyboardInterrupt
        return i * 10

    batch = run_batch(task, range(6), workers=0)
    assert batch.interrupted and batch.results == [0, 10, 20, None, None, None]


# calibration keeps its work and says what its verdict means


def test_calibrate_leaves_out_a_simulation_it_cannot_fit_and_saves_on_ctrl_c(
    tmp_path, capsys, monkeypatch
):
    import crater_infer.workflows.calibrate as cal

    real = cal.fit if hasattr(cal, "fit") else None
    import crater_infer.inference as inference

    calls = {"n": 0}
    real_fit = inference.fit

    def fit(ds, *a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ci.InputError("the campaign does not measure dc, Dg")
        if calls["n"] == 3:
            raise RuntimeError("a sampler's bad day")
        if calls["n"] == 13:
            raise KeyboardInterrupt
        return real_fit(ds, *a, **k)

    monkeypatch.setattr(inference, "fit", fit)
    del real
    out = tmp_path / "sbc"
    argv = [
        "calibrate",
        "--model",
        "sh",
        "--n",
        "20",
        "--method",
        "laplace",
        "--observables",
        "Dc",
        "--workers",
        "0",
        "--draws",
        "100",
        "--out",
        out,
    ]
    status, _, err = _run(capsys, argv)
    assert status == 130 and "finished simulations were saved" in err, err
    summary = json.loads((out / "summary.json").read_text())
    # 12 fits ran before Ctrl-C, two of which failed; simulations without a physical E*
    # (prior tails) are left out before any fit, with their reason
    assert summary["interrupted"] and summary["n_ok"] == 10
    assert summary["n"] == 12 + sum(
        "not fitted" not in s["why"] and "failed" not in s["why"] for s in summary["not_simulated"]
    )
    why = {s["sim"]: s["why"] for s in summary["not_simulated"]}
    assert "does not measure dc" in why[1] and "RuntimeError" in why[2]
    assert (out / "sbc.nc").exists()


def test_sbc_states_its_family_wise_level_and_refuses_too_few_simulations(tmp_path, capsys):
    from crater_infer.workflows.calibrate import FAMILY_LEVEL, band_level

    assert band_level(11) == pytest.approx(1 - (1 - FAMILY_LEVEL) / 11)
    status, _, err = _run(capsys, ["calibrate", "--n", "2", "--out", tmp_path / "sbc"])
    assert status == 2
    _one_line(err, "--n 2", "cannot detect")
    r = ci.calibrate("sh", 10, method="laplace", observables=("Dc",), workers=0, draws=100)
    assert r.summary["family_level"] == FAMILY_LEVEL
    assert r.summary["envelope"] == pytest.approx(band_level(3))
    assert "Bonferroni over 3 parameters" in r.table()
