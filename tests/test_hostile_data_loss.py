"""Finished work is never lost: not to SIGTERM, a full disk, a race for one name, nor to a
--force that would replace a result with one of another kind."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import crater_infer as ci
from crater_infer.base import atomic as io
from crater_infer.errors import ResultKept

from .helpers import campaign, run_cli

_run = run_cli


def test_force_replaces_a_file_only_with_one_of_its_kind(dc_fit, tmp_path, capsys):
    _, _, path = dc_fit
    fit_copy = tmp_path / "b.nc"
    shutil.copy(path, fit_copy)
    plan = tmp_path / "plan.csv"
    plan.write_text("liquid,grain,D [mm],h [cm]\nwater,glass-90um,3.1,20\n")
    argv = ["predict", "--fit", path, "--impacts", plan, "--out", fit_copy, "--force"]
    status, _, err = _run(capsys, argv)
    assert status == 2 and "is a fit crater-infer wrote" in err and "not a table" in err, err
    assert fit_copy.read_bytes() == path.read_bytes()
    # and a report is not replaced by a fit either
    report = tmp_path / "r.html"
    report.write_text('<!DOCTYPE html><html><head><meta name="generator" content="crater_infer">')
    with pytest.raises(ci.InputError, match="is a report crater-infer wrote"):
        io.check_writable(report, force=True, kind="fit")
    io.check_writable(report, force=True, kind="report")  # its own kind: allowed


def test_force_never_replaces_a_users_file_that_merely_names_the_package(dc_fit, tmp_path, capsys):
    # a README beginning "# crater_infer" and a script importing it are the user's; the
    # package's own plan and predictions (their exact first lines) are replaced
    _, _, path = dc_fit
    plan = tmp_path / "plan.csv"
    plan.write_text("liquid,grain,D [mm],h [cm]\nwater,glass-90um,3.1,20\n")
    for name, text in (
        ("README.md", "# crater_infer\nour lab's notes\n"),
        ("analysis.py", "import crater_infer as ci\n"),
        ("notes.csv", "# crater_infer design plan\n"),  # not the line the package writes
    ):
        mine = tmp_path / name
        mine.write_text(text)
        argv = ["predict", "--fit", path, "--impacts", plan, "--out", mine, "--force"]
        status, _, err = _run(capsys, argv)
        assert status == 2 and "--force" in err and mine.read_text() == text, (name, err)
    out = tmp_path / "pred.csv"
    for _ in range(2):  # the package's own predictions, replaced by --force
        argv = ["predict", "--fit", path, "--impacts", plan, "--out", out, "--force"]
        assert _run(capsys, argv)[0] == 0
    assert io.written_kind(out) == "table"


def test_a_link_inside_a_results_folder_makes_it_not_ours(tmp_path):
    out = tmp_path / "out"
    with io.atomic_path(out, directory=True) as tmp:
        (tmp / "a.txt").write_text("x")
    assert io.written_here(out)
    keep = tmp_path / "user-data"
    keep.mkdir()
    (keep / "thesis.tex").write_text("years of work")
    (out / "data").symlink_to(keep)  # a link to a folder, as one to a file
    assert not io.written_here(out)
    with pytest.raises(ci.InputError, match="not written by crater-infer"):
        io.check_writable(out, force=True, directory=True)
    assert (keep / "thesis.tex").read_text() == "years of work"


def test_a_netcdf_write_error_keeps_the_fit_elsewhere(dc_fit, tmp_path, monkeypatch):
    _, result, _ = dc_fit
    full = tmp_path / "full"
    full.mkdir()
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setenv("CRATER_INFER_RESCUE", str(rescue))
    real = type(result.datatree).to_netcdf

    def to_netcdf(self, path, *a, **k):
        if Path(path).parent == full:  # the HDF5 library's word for a full disk
            raise RuntimeError("NetCDF: HDF error")
        return real(self, path, *a, **k)

    monkeypatch.setattr(type(result.datatree), "to_netcdf", to_netcdf)
    with pytest.raises(ci.InputError, match="NetCDF: HDF error") as err:
        result.save(full / "f.nc")
    kept = Path(str(err.value).rsplit("saved as ", 1)[1])
    assert kept.parent == rescue and ci.load_fit(kept).spec.law == "sh"
    assert list(full.iterdir()) == []


def test_other_runtime_errors_are_not_taken_for_a_full_disk(tmp_path):
    def write(tmp):
        raise RuntimeError("a bug")

    with pytest.raises(RuntimeError, match="a bug"):
        io.write_result(tmp_path / "x.nc", write)


def test_the_later_of_two_reports_keeps_its_report_and_figures(dc_fit, tmp_path, monkeypatch):
    import crater_infer.workflows.report as report

    _, result, _ = dc_fit
    figures = tmp_path / "F"

    for stream in (report.DrawnHere, report.FigureStream):
        real = stream.finish

        def finish(*a, real=real, **k):  # another run writes F while this one draws
            out = real(*a, **k)
            with io.atomic_path(figures, directory=True) as tmp:
                (tmp / "other.png").write_bytes(b"theirs")
            return out

        monkeypatch.setattr(stream, "finish", finish)
    out = tmp_path / "r.html"
    with pytest.raises(ci.InputError) as err:
        report.write_report(None, (), fits=[result], out=out, figures=figures)
    said = str(err.value)
    assert "the report was written to" in said and "is kept as" in said
    assert out.exists() and (figures / "other.png").read_bytes() == b"theirs"
    kept = Path(said.split("is kept as ", 1)[1].split(" ")[0].rstrip(";"))
    assert any(p.suffix == ".svg" for p in kept.iterdir())


def test_sigterm_during_calibrate_keeps_what_finished(tmp_path, capsys, monkeypatch):
    import crater_infer.inference as inference

    calls = {"n": 0}
    real_fit = inference.fit

    def fit(ds, *a, **k):
        calls["n"] += 1
        if calls["n"] == 12:
            os.kill(os.getpid(), signal.SIGTERM)  # a scheduler ends the job
        return real_fit(ds, *a, **k)

    monkeypatch.setattr(inference, "fit", fit)
    out = tmp_path / "sbc"
    argv = ["calibrate", "--n", "20", "--method", "laplace", "--observables", "Dc"]
    argv += ["--workers", "0", "--draws", "100", "--out", out]
    status, _, err = _run(capsys, argv)
    assert status == 143, err
    assert "terminated (SIGTERM)" in err and "finished simulations were saved" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["n_ok"] >= 10
    assert signal.getsignal(signal.SIGTERM) is not None  # the handler before is back


def _wait_for(path, text, proc, seconds=300):
    t0 = time.time()
    while time.time() - t0 < seconds:
        if text in path.read_text(errors="replace"):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_sigterm_during_fit_many_keeps_the_finished_fits(tmp_path):
    names = []
    for i in range(8):
        campaign(tmp_path, keep=("Dc",), seed=i, name=f"c{i}")
        names.append(str(tmp_path / f"c{i}"))
    out, err = tmp_path / "out", tmp_path / "err.txt"
    cmd = [sys.executable, "-m", "crater_infer.cli", "fit-many", *names, "--model", "sh"]
    cmd += ["--method", "laplace", "--draws", "200", "--out", str(out), "--progress"]
    with open(err, "w") as fh:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=fh)
        try:
            assert _wait_for(err, "| 2/8", proc), err.read_text()
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=120)
        finally:
            proc.kill()
    said = err.read_text()
    assert proc.returncode == 143, said
    assert "Traceback" not in said and "terminated (SIGTERM)" in said
    kept = sorted(p.name for p in out.glob("*.nc"))
    assert 2 <= len(kept) < 8 and json.loads((out / "summary.json").read_text())["interrupted"]


@pytest.mark.slow
def test_sigterm_during_a_fit_says_one_line(dc_fit, tmp_path):
    folder, _, _ = dc_fit
    err = tmp_path / "err.txt"
    cmd = [sys.executable, "-m", "crater_infer.cli", "fit", str(folder), "--progress"]
    cmd += ["--out", str(tmp_path / "f.nc")]
    with open(err, "w") as fh:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=fh)
        try:
            assert _wait_for(err, "%", proc), err.read_text()  # the sampler's progress bar
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=120)
        finally:
            proc.kill()
    said = err.read_text().split("\r")[-1]
    assert proc.returncode == 143
    assert "terminated (SIGTERM); nothing was written" in said and "Traceback" not in said
    assert not (tmp_path / "f.nc").exists()


def test_a_full_disk_during_fit_many_keeps_every_fit_elsewhere(tmp_path, monkeypatch):
    import xarray as xr

    full = tmp_path / "full"
    full.mkdir()
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setenv("CRATER_INFER_RESCUE", str(rescue))
    names = []
    for i in range(2):
        campaign(tmp_path, keep=("Dc",), seed=i, name=f"c{i}")
        names.append(tmp_path / f"c{i}")
    real = xr.DataTree.to_netcdf

    def to_netcdf(self, path, *a, **k):
        if full in Path(path).parents:
            raise RuntimeError("NetCDF: HDF error")
        return real(self, path, *a, **k)

    monkeypatch.setattr(xr.DataTree, "to_netcdf", to_netcdf)
    with pytest.raises(ci.InputError, match="could not be written") as err:
        ci.fit_many(names, "sh", out=full / "out", method="laplace", draws=100)
    kept = err.value.kept
    assert sorted(p.name for p in kept.iterdir()) == ["c0.nc", "c1.nc", "summary.json"]
    assert ci.load_fit(kept / "c0.nc").spec.law == "sh"
    assert list(full.iterdir()) == []


def test_fit_many_names_every_fit_uniquely_within_the_run(tmp_path, capsys):
    # a/dc.csv, b/dc.csv and c/dc-2.csv: three fits in three files, summary.json pointing
    # each campaign at its own
    import shutil as sh

    from .helpers import DATA

    paths = []
    for folder, name in (("a", "dc.csv"), ("b", "dc.csv"), ("c", "dc-2.csv")):
        (tmp_path / folder).mkdir()
        sh.copy(DATA / "quarter-demo" / "impacts.csv", tmp_path / folder / name)
        paths.append(str(tmp_path / folder / name))
    out = tmp_path / "out"
    argv = ["fit-many", *paths, "--model", "sh", "--method", "laplace", "--draws", "200"]
    argv += ["--out", str(out)]
    status, _, err = _run(capsys, argv)
    assert status in (0, 3), err
    files = sorted(p.name for p in out.glob("*.nc"))
    assert files == ["dc-2-2.nc", "dc-2.nc", "dc.nc"]
    summary = json.loads((out / "summary.json").read_text())
    fits = [c.get("file") or c.get("fit") or c.get("path") for c in summary["campaigns"]]
    assert len(set(fits)) == 3, summary["campaigns"]


def test_a_fit_whose_output_folder_vanished_during_the_work_is_kept(dc_fit, tmp_path, monkeypatch):
    # rm -rf out while NUTS samples: a refusal found at saving is a write that failed
    _, result, _ = dc_fit
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setenv("CRATER_INFER_RESCUE", str(rescue))
    out = tmp_path / "out"
    out.mkdir()
    io.check_writable(out / "f.nc", force=False)  # the command's check, before the work
    shutil.rmtree(out)  # ... then the folder goes
    with pytest.raises(ResultKept) as err:
        result.save(out / "f.nc")
    assert err.value.kept.parent == rescue and ci.load_fit(err.value.kept).spec.law == "sh"


def test_with_no_usable_rescue_folder_the_working_directory_keeps_the_result(
    dc_fit, tmp_path, monkeypatch
):
    # CRATER_INFER_RESCUE unset and no temporary folder the system can find (a full disk):
    # the working directory, then the folder above the output's, keep the result
    import tempfile

    _, result, _ = dc_fit
    monkeypatch.delenv("CRATER_INFER_RESCUE", raising=False)

    def no_temporary_folder():
        raise FileNotFoundError("No usable temporary directory found")

    monkeypatch.setattr(tempfile, "gettempdir", no_temporary_folder)
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    out = tmp_path / "gone" / "f.nc"
    with pytest.raises(ResultKept) as err:
        result.save(out)
    assert err.value.kept.parent == here and ci.load_fit(err.value.kept).spec.law == "sh"


def test_a_full_disk_with_no_rescue_folder_says_so_in_one_line(tmp_path):
    path = tmp_path / "dc.csv"
    shutil.copy(Path(__file__).parents[1] / "data" / "quarter-demo" / "impacts.csv", path)
    env = {k: v for k, v in os.environ.items() if k != "CRATER_INFER_RESCUE"}
    cmd = f"ulimit -f 0; {sys.executable} -m crater_infer.cli fit {path} --method laplace "
    cmd += f"--draws 100 --out {tmp_path / 'f.nc'}"
    done = subprocess.run(["bash", "-c", cmd], env=env, capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert "nothing was saved" in done.stderr.strip().splitlines()[-1]


def test_a_ctrl_c_a_figure_swallowed_still_stops_the_report(tmp_path, capsys, monkeypatch):
    # Ctrl-C raised inside a callback that swallows it ("Exception ignored ..."): the report
    # stops at its next figure, exit 130, nothing written; it never finishes with status 0
    import crater_infer.workflows.report as report
    from crater_infer import plots
    from crater_infer.base import interrupts

    from .helpers import DATA

    real = plots.comparison

    def swallowed(result):  # the report's first figure
        interrupts.ask()  # as the signal handler does, before the exception is lost
        return real(result)

    monkeypatch.setattr(plots, "comparison", swallowed)
    monkeypatch.setattr(report, "cores", lambda: 1)  # every figure drawn in this process
    out = tmp_path / "r.html"
    argv = ["report", DATA / "quarter-demo", "--models", "sh,quarter", "--method", "laplace"]
    status, _, err = _run(capsys, [*map(str, argv), "--out", str(out)])
    assert status == 130 and "nothing was written" in err and not out.exists(), err
