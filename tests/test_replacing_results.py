"""Results are never lost: --force replaces only what crater-infer wrote, never an
input, a race never loses a result, a long name or a full disk is said before the work or
keeps the result elsewhere."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import crater_infer as ci
from crater_infer.base import atomic as io

from .helpers import DATA, one_line, run_cli

_run, _one_line = run_cli, one_line


def _files(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*"))


# --force replaces only crater-infer's results; a race never loses one


def _user_campaign(tmp_path, name="camp"):
    folder = tmp_path / name
    shutil.copytree(DATA / "quarter-demo", folder)
    (folder / "lab-notes.txt").write_text("the lab's own file")
    return folder


def test_force_never_replaces_inputs_their_folders_or_the_working_directory(
    tmp_path, capsys, monkeypatch
):
    camp = _user_campaign(tmp_path)
    sessions = tmp_path / "sessions"
    s1, s2 = _user_campaign(sessions, "s1"), _user_campaign(sessions, "s2")
    (sessions / "README").write_text("keep")
    monkeypatch.chdir(tmp_path)
    before = _files(tmp_path)
    cases = [
        (["simulate", "--design", "small", "--out", camp, "--force"], "not written by"),
        (["fit-many", s1, s2, "--model", "sh", "--out", sessions, "--force"], "holds an input"),
        (["fit", camp, "--out", camp / "impacts.csv", "--force"], "not written by"),
        (["simulate", "--design", "small", "--out", ".", "--force"], "working directory"),
        (["fit", camp, "--out", "/dev/null", "--force"], "not a regular file"),
        (["compare", camp, "--out", tmp_path, "--force"], "working directory"),
    ]
    for argv, words in cases:
        status, _, err = _run(capsys, argv)
        assert status == 2, (argv, err)
        _one_line(err, words)
    assert _files(tmp_path) == before
    assert (camp / "lab-notes.txt").read_text() == "the lab's own file"


def test_force_replaces_what_crater_infer_wrote_and_nothing_else(tmp_path):
    folder = tmp_path / "results"
    with io.atomic_path(folder, directory=True) as tmp:
        (tmp / "summary.json").write_text("{}")
    assert io.written_here(folder) and (folder / io.MANIFEST).exists()
    with io.atomic_path(folder, force=True, directory=True) as tmp:  # ours: replaced
        (tmp / "summary.json").write_text('{"again": 1}')
    assert json.loads((folder / "summary.json").read_text()) == {"again": 1}
    (folder / "mine.txt").write_text("a user's file, added later")
    with pytest.raises(ci.InputError, match="not written by crater-infer"):
        io.check_writable(folder, force=True, directory=True)
    a_file = tmp_path / "notes.nc"
    a_file.write_bytes(b"\x89HDF\r\n\x1a\n not a fit")
    with pytest.raises(ci.InputError, match="not written by crater-infer"):
        io.check_writable(a_file, force=True)


def test_a_result_that_appears_meanwhile_is_never_replaced(tmp_path):
    target = tmp_path / "fit.nc"
    with pytest.raises(ci.InputError, match="appeared while this run worked") as err:
        with io.atomic_path(target) as tmp:
            tmp.write_text("this run's result")
            target.write_text("the other run's result")  # the other run finished first
    kept = Path(str(err.value).rsplit("kept as ", 1)[1])
    assert target.read_text() == "the other run's result"
    assert kept.read_text() == "this run's result"
    folder = tmp_path / "sbc"
    with pytest.raises(ci.InputError, match="appeared while this run worked"):
        with io.atomic_path(folder, directory=True) as tmp:
            (tmp / "summary.json").write_text("mine")
            folder.mkdir()
            (folder / "summary.json").write_text("theirs")
    assert (folder / "summary.json").read_text() == "theirs"


def test_two_runs_started_together_on_one_out_one_exits_2(tmp_path):
    out = tmp_path / "sim"
    argv = [sys.executable, "-m", "crater_infer.cli", "simulate", "--design", "small"]
    env = {**os.environ, "CRATER_INFER_JAX_CACHE": "off"}
    runs = [
        subprocess.Popen(
            [*argv, "--seed", str(k), "--out", str(out)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in range(2)
    ]
    done = []
    for r in runs:
        _, err = r.communicate(timeout=300)
        done.append((r.returncode, err))
    statuses = sorted(s for s, _ in done)
    assert statuses in ([0, 2], [2, 2]), done  # never two "wrote"
    for status, err in done:
        if status == 2:
            assert ("exists" in err or "appeared" in err) and "Traceback" not in err


def test_a_long_out_name_is_refused_before_any_work(tmp_path, capsys):
    status, _, err = _run(
        capsys, ["fit", DATA / "quarter-demo", "--out", tmp_path / ("f" * 260 + ".nc")]
    )
    assert status == 2
    _one_line(err, "shorter name")
    # a name that fits, but not with a temporary suffix: written all the same
    with io.atomic_path(tmp_path / ("g" * 240 + ".nc")) as tmp:
        tmp.write_text("x")
    assert (tmp_path / ("g" * 240 + ".nc")).read_text() == "x"


def test_a_full_disk_at_save_time_keeps_the_result_elsewhere(tmp_path, monkeypatch):
    import errno

    target = tmp_path / "full" / "fit.nc"
    target.parent.mkdir()
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setenv("CRATER_INFER_RESCUE", str(rescue))

    def write(tmp):
        if tmp.parent == target.parent:
            raise OSError(errno.ENOSPC, "No space left on device")
        tmp.write_text("the fit")

    with pytest.raises(ci.InputError, match="No space left on device") as err:
        io.write_result(target, write)
    kept = Path(str(err.value).rsplit("saved as ", 1)[1])
    assert kept.parent == rescue and kept.read_text() == "the fit"
    assert not target.exists() and _files(target.parent) == []
