"""Resources a command may take are bounded: long plans are predicted in chunks, budgets
are capped before any work, long cells and huge files are refused naming them, and
stacking weights name every fit once."""

from pathlib import Path

import numpy as np
import pytest

import crater_infer as ci

from .helpers import one_line, run_cli

_run, _one_line = run_cli, one_line


def _plan(path, n):
    rows = "".join(f"water,glass-90um,{2.0 + (i % 7) * 0.3:.1f},{5 + i % 50}\n" for i in range(n))
    path.write_text("liquid,grain,D [mm],h [cm]\n" + rows)
    return path


def test_a_long_plan_is_predicted_in_chunks_with_the_same_curves(dc_fit, tmp_path, monkeypatch):
    import crater_infer.comparison.stacked as stacked

    _, result, _ = dc_fit
    plan = ci.load_campaign(_plan(tmp_path / "plan.csv", 35))
    whole = ci.predict([result], plan, draws=200)
    monkeypatch.setattr(stacked, "CHUNK_VALUES", 200 * 10)  # 10 impacts a chunk
    for cores, size, steps in ((1, 10, [10, 20, 30, 35]), (2, 5, [5, 10, 15, 20, 25, 30, 35])):
        monkeypatch.setattr(stacked, "cores", lambda n=cores: n)  # two cores: two at once
        said = []
        chunked = ci.predict([result], plan, draws=200, progress=lambda d, t: said.append(d))
        assert chunked.draws is None and len(chunked.summary) == 35
        assert said == steps
        assert any(f"{size} at a time" in n for n in chunked.notes)
        # the noiseless curve uses the same posterior draws: equal, chunk or not
        for stat in ("curve_median", "curve_low", "curve_high"):
            np.testing.assert_allclose(chunked.summary[f"Dc_{stat}"], whole.summary[f"Dc_{stat}"])
        # a new measurement's interval, within Monte Carlo error of 200 draws
        np.testing.assert_allclose(
            chunked.summary["Dc_median"], whole.summary["Dc_median"], rtol=0.02
        )


def test_budgets_past_memory_are_refused_before_any_work(dc_fit, capsys):
    folder, _, _ = dc_fit
    argv = ["fit", folder, "--chains", "1000", "--draws", "100000", "--method", "laplace"]
    status, _, err = _run(capsys, argv)
    assert status == 2
    _one_line(err, "--chains 1000", "--draws 100000", "at most", "GiB")
    status, _, err = _run(capsys, ["calibrate", "--n", "100000000000", "--out", "x"])
    assert status == 2
    _one_line(err, "--n 100000000000", "at most 100,000 simulations")


def test_a_cell_longer_than_csv_reads_is_refused_naming_its_row(tmp_path, capsys):
    path = tmp_path / "lab.csv"
    long = "x" * 200_000
    path.write_text(
        "liquid,grain,D [mm],h [cm],Dc [mm],notes\n"
        "water,glass-90um,3.1,5,7.1,ok\n"
        f"water,glass-90um,3.1,10,7.5,{long}\n"
    )
    status, _, err = _run(capsys, ["validate", path])
    assert status == 2
    _one_line(err, "row 3", "longer than")
    assert len(err) < 400


def test_a_file_past_the_size_limit_is_refused_unread(tmp_path, capsys, monkeypatch):
    import crater_infer.campaign.table as table

    path = _plan(tmp_path / "lab.csv", 200)
    monkeypatch.setattr(table, "MAX_BYTES", 1000)
    status, _, err = _run(capsys, ["validate", path])
    assert status == 2
    _one_line(err, "lab.csv", "MiB", "split it")


def test_weights_name_every_fit_once(dc_fit, capsys):
    _, result, path = dc_fit
    impact = ["--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm", "--h", "20cm"]
    status, _, err = _run(capsys, ["predict", "--fit", path, "--weights", "sh=0.5,sh=0.5", *impact])
    assert status == 2
    _one_line(err, "names 'sh' twice")
    fits = {"a": result, "b": result}
    from crater_infer.workflows.predict_table import one_impact

    one = one_impact(ci.get_liquid("water"), ci.get_grain("glass-90um"), 3.1e-3, h=0.2)
    with pytest.raises(ci.InputError, match="give none for b"):
        ci.predict(fits, one, weights={"a": 0.7})
    scaled = ci.predict(fits, one, weights={"a": 1, "b": 3}, draws=100)
    assert scaled.weights == {"a": 0.25, "b": 0.75}
    assert any("summed to 4" in n for n in scaled.notes)
    with pytest.raises(ci.InputError, match="non-negative"):
        ci.predict(fits, one, weights={"a": True, "b": 1})


def test_a_value_out_of_range_is_shown_as_given(capsys):
    argv = ["predict", "--liquid", "water", "--grain", "glass-90um", "--D", "3mm"]
    status, _, err = _run(capsys, [*argv, "--E", "3.0000001J"])
    assert status == 2
    _one_line(err, "--E 3.0000001 J is implausible")
    status, _, err = _run(capsys, [*argv, "--E", "1.0000001J"])  # the speed is what is wrong
    assert status == 2
    _one_line(err, "--E 1.0000001 J gives a 3 mm water drop U = 376 m/s")


def test_a_units_row_in_materials_is_named_as_one(tmp_path, capsys):
    folder = tmp_path / "c"
    folder.mkdir()
    (folder / "impacts.csv").write_text(
        "liquid,grain,D [mm],h [cm],Dc [mm]\nwater,sandy,3.1,20,9.0\nwater,sandy,3.1,40,10\n"
    )
    (folder / "materials.csv").write_text(
        "kind,name,d_grain,rho_grain,phi\n,,um,kg/m^3,-\ngrain,sandy,300,2600,0.6\n"
    )
    status, _, err = _run(capsys, ["validate", folder])
    assert status == 2
    _one_line(err, "materials.csv, row 2", "holds units, not a material", "d_grain [um]")


def test_warmup_is_bounded_as_draws_are(dc_fit, capsys):
    folder, _, _ = dc_fit
    status, _, err = run_cli(capsys, ["fit", str(folder), "--warmup", "100000000"])
    assert status == 2 and "--warmup" in err and "100,000" in err.replace("100000", "100,000")
    with pytest.raises(ci.InputError, match="at most 100,000 warmup"):
        ci.fit(folder, "sh", warmup=200_000)


def test_the_memory_refusal_counts_the_campaigns_observations_not_its_padding(dc_fit):
    folder, _, _ = dc_fit
    ds = ci.load_campaign(folder)
    n = int(np.isfinite(ds.Dc.values).sum())
    with pytest.raises(ci.InputError, match=f" {n:,} observations"):
        ci.fit(ds, "sh", chains=100_000, draws=100_000, widths={"Dc": 4 * n, "impact": 4 * n})


def test_a_one_row_campaign_fails_its_checks_saying_why_and_its_fit_is_refused(tmp_path):
    # one D_c for C, beta and sigma_Dc: sigma_Dc is anything (3e224, sd inf); the fit fails
    # its checks (exit 3) saying so in the package's words, with no numpy warning spam,
    # and predicting from it is refused for that reason
    import subprocess
    import sys

    path = tmp_path / "one.csv"
    path.write_text("liquid,grain,D [mm],h [cm],Dc [mm]\nwater,glass-90um,3.1,5,8.0\n")
    fit = [sys.executable, "-m", "crater_infer.cli", "fit", str(path), "--method", "laplace"]
    done = subprocess.run([*fit, "--out", str(tmp_path / "one.nc")], capture_output=True, text=True)
    assert done.returncode == 3, done.stderr[-2000:]
    assert "1 observation(s) of Dc for its 3 constants" in done.stdout
    assert "Warning" not in done.stderr, done.stderr[-2000:]
    predict = [
        sys.executable,
        "-m",
        "crater_infer.cli",
        "predict",
        "--fit",
        str(tmp_path / "one.nc"),
    ]
    predict += ["--liquid", "water", "--grain", "glass-90um", "--D", "3mm", "--h", "0.1m"]
    done = subprocess.run(predict, capture_output=True, text=True)
    assert done.returncode == 2 and "a log-scale scatter no measurement has" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_design_budget_beyond_its_candidates_is_refused_before_any_fit(
    dc_fit, capsys, monkeypatch
):
    import crater_infer.inference as inference

    def no_fit(*args, **kwargs):
        raise AssertionError("a fit ran before the budget was checked")

    monkeypatch.setattr(inference, "fit", no_fit)
    folder, _, _ = dc_fit
    argv = ["design", str(folder), "--models", "sh,quarter", "--budget", "100000000"]
    status, _, err = run_cli(capsys, [*argv, "--out", str(Path(folder).parent / "plan.csv")])
    assert status == 2 and "candidate impacts" in err, err
