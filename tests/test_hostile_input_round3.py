"""What users hit, round 3: rows lost to quotes, folders lost to --force, results lost to a
race, a full disk or Ctrl-C, caches that cannot be written, values without units, Dask's
edges, and what used to be accepted silently. Each case: its exit status, no traceback, one
line naming the file, row or option, and nothing lost."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import crater_infer as ci
from crater_infer import io

from .helpers import DATA, campaign, one_line, run_cli

WATER = ["--liquid", "water", "--grain", "glass-90um"]
HEAD = "liquid,grain,D [mm],h [cm],Dc [mm],notes\n"
ROWS = [
    f"water,glass-90um,{3.1 + 0.1 * (i % 3):.1f},{5 + 5 * i},{7 + 0.3 * i:.2f},ok\n"
    for i in range(12)
]


_run, _one_line = run_cli, one_line


def _files(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*"))


# 1 and 11: quoted fields are data; other separators and layouts are named ------------------

READ_CASES = [
    # an unclosed quote in a notes cell would swallow every later row
    (
        HEAD + ROWS[0] + 'water,glass-90um,3.1,5,7.1,"oops\n' + "".join(ROWS[1:]),
        ["row 3", "never closes"],
    ),
    # two stray quotes pair up across rows: the record is refused, naming both rows
    (
        HEAD
        + ROWS[0]
        + 'water,glass-90um,3.1,5,7.1,"oops\n'
        + "".join(ROWS[1:4])
        + 'water,glass-90um,3.1,5,7.1,end"\n'
        + "".join(ROWS[4:]),
        ["row 3", "runs from row 3 to row 7", "look like rows", "unclosed quote"],
    ),
    (HEAD.replace(",", ";") + ROWS[0].replace(",", ";"), ["row 1", "separated by semicolons"]),
    (HEAD.replace(",", "\t") + ROWS[0].replace(",", "\t"), ["row 1", "separated by tabs"]),
    (HEAD + 'water,glass-90um,"3,1",5,7,x\n', ["row 2", "column 'D'", "decimal comma; write 3.1"]),
    (HEAD + "water,glass-90um,3,1,5,7,x\n", ["row 2", "decimal comma"]),
    (
        "liquid,grain,D,h,Dc\n,,mm,cm,mm\nwater,glass-90um,3.1,5,7\n",
        ["row 2", "holds units", "D [mm], h [cm], Dc [mm]"],
    ),
]


@pytest.mark.parametrize("text, words", READ_CASES, ids=[w[-1] for _, w in READ_CASES])
def test_files_that_used_to_lose_rows_or_say_nothing_are_refused(tmp_path, capsys, text, words):
    path = tmp_path / "lab.csv"
    path.write_text(text)
    status, _, err = _run(capsys, ["validate", path])
    assert status == 2
    _one_line(err, str(path), *words)


def test_a_quoted_cell_may_hold_line_breaks_commas_and_hashes(tmp_path, capsys):
    cell = '"first line, with a comma\n# a second line that starts with a hash"'
    text = HEAD + ROWS[0] + f"water,glass-90um,3.1,5,7.1,{cell}\n" + "".join(ROWS[1:])
    path = tmp_path / "lab.csv"
    path.write_text(text + "water,glass-90um,x,5,7,\n")
    status, _, err = _run(capsys, ["validate", path])
    # 1 header + 1 row + 2 lines of the quoted cell + 11 rows: the bad row is row 16
    assert status == 2 and "row 16, column 'D'" in err, err
    path.write_text(text)
    ds = ci.load_campaign(path)
    assert ds.sizes["impact"] == 13
    assert ds.file_row.values.tolist() == [2, 3, *range(5, 16)]


def test_a_trailing_comma_on_every_line_reads(tmp_path, capsys):
    for name, lines in (("all", [HEAD, *ROWS]), ("rows", ROWS)):
        path = tmp_path / f"{name}.csv"
        head = "" if name == "all" else HEAD
        path.write_text(head + "".join(line.rstrip("\n") + ",\n" for line in lines))
        assert ci.load_campaign(path).sizes["impact"] == len(ROWS)


# 2 and 3: --force replaces only crater-infer's results; a race never loses one ------------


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


# 5: caches that cannot be written, or are damaged -------------------------------------------

SMALL_JIT = (
    "import jax, jax.numpy as jnp, crater_infer as ci, crater_infer._config as c;"
    "c.enable_x64(); print(c.enable_compilation_cache());"
    # a program this small is not kept by default (under MIN_COMPILE_SECONDS): keep it here
    "jax.config.update('jax_persistent_cache_min_compile_time_secs', 0);"
    "print(float(jax.jit(lambda x: jnp.sin(x) * 2)(1.0)))"
)


def _python(code, env):
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cache_locations_that_cannot_be_used_fall_back_in_one_line(tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder")
    run = _python(SMALL_JIT, {"CRATER_INFER_JAX_CACHE": str(a_file)})
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["None", str(2 * np.sin(1.0))]
    assert run.stderr.count("cannot be used") == 1 and "Traceback" not in run.stderr
    for off in ("off", "OFF", "false", "0"):
        run = _python(SMALL_JIT, {"CRATER_INFER_JAX_CACHE": off})
        assert run.returncode == 0 and run.stdout.split()[0] == "None", run.stderr
        assert not Path(off).exists()


def test_a_damaged_cache_is_repaired_not_warned_about(tmp_path):
    env = {"CRATER_INFER_JAX_CACHE": str(tmp_path / "jax"), "HOME": str(tmp_path)}
    assert _python(SMALL_JIT, env).returncode == 0
    entries = [p for p in (tmp_path / "jax").iterdir() if p.name.endswith("-cache")]
    assert entries
    for p in entries:  # every entry truncated to half its size
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    for _ in range(2):
        run = _python(SMALL_JIT, env)
        assert run.returncode == 0 and "Error reading" not in run.stderr, run.stderr
        assert run.stdout.split()[1] == str(2 * np.sin(1.0))
    sizes = [p.stat().st_size for p in entries]
    assert all(s > 0 for s in sizes)


def test_reading_units_writes_and_unpickles_no_cache(tmp_path):
    env = {
        "HOME": str(tmp_path),
        "XDG_CACHE_HOME": str(tmp_path / ".cache"),
        "CRATER_INFER_JAX_CACHE": "off",
    }
    code = (
        "from crater_infer.campaign.units import parse_quantity as q;"
        "print(q('3.1mm', 'length', 'D'))"
    )
    run = _python(code, env)
    assert run.returncode == 0 and run.stdout.strip() == "0.0031", run.stderr
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]  # pint's pickles: none


# 6: one plausibility check for every quantity -----------------------------------------------


@pytest.mark.parametrize(
    "argv, words",
    [
        (["predict", *WATER, "--D", "3.1mm", "--E", "60J"], ["--E 60 J is implausible for E"]),
        (["predict", *WATER, "--D", "3.1mm", "--E", "1e30J"], ["implausible for E", "60uJ"]),
        (["predict", *WATER, "--D", "3.1mm", "--E", "1e15J"], ["implausible for E"]),
        (["predict", *WATER, "--D", "3.1", "--h", "5cm"], ["--D 3.1 m is implausible", "3.1mm"]),
        (
            ["design", DATA / "quarter-demo", "--D", "1.5:5", "--out", "p.csv"],
            ["--D 1.5:5", "unit"],
        ),
        (
            ["design", DATA / "quarter-demo", "--h", "1:300", "--out", "p.csv"],
            ["--h 1:300", "unit"],
        ),
        (
            ["design", DATA / "quarter-demo", "--D", "1.5mm:20mm", "--out", "p.csv"],
            ["5.8 mm", "break up"],
        ),
        (
            ["design", DATA / "quarter-demo", "--h", "1cm:300km", "--out", "p.csv"],
            ["implausible for h"],
        ),
        (
            ["simulate", "--params", "beta=0.9", "--design", "small", "--out", "sim"],
            ["beta=0.9", "outside beta's prior"],
        ),
        (
            ["simulate", "--params", "C=40", "--design", "small", "--out", "sim"],
            ["C=40", "implausible for Dc"],
        ),
    ],
)
def test_values_without_units_are_refused_by_the_one_check(
    tmp_path, capsys, monkeypatch, argv, words
):
    monkeypatch.chdir(tmp_path)
    status, _, err = _run(capsys, argv)
    assert status == 2
    _one_line(err, *words)
    assert _files(tmp_path) == []


@pytest.mark.parametrize("text, joules", [("6e-5J", 6e-5), ("60uJ", 6e-5), ("60 µJ", 6e-5)])
def test_energies_with_units_give_their_value(capsys, text, joules):
    status, out, err = _run(capsys, ["predict", *WATER, "--D", "3.1mm", "--E", text, "--json"])
    assert status == 0, err
    assert json.loads(out)["E"] == pytest.approx(joules, rel=1e-12)


def test_an_energy_past_terminal_velocity_has_no_release_height(capsys):
    status, out, err = _run(capsys, ["predict", *WATER, "--D", "3.1mm", "--E", "1mJ", "--json"])
    assert status == 0 and json.loads(out)["h"] is None
    status, out, _ = _run(capsys, ["predict", *WATER, "--D", "3.1mm", "--E", "1mJ"])
    assert "h      unreachable by free fall" in out and "inf" not in out


# 7: Dask's edges ------------------------------------------------------------------------------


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


# 8 and 9: calibration keeps its work and says what its verdict means ------------------------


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
        "--blocks",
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
    r = ci.calibrate("sh", 10, method="laplace", blocks=("Dc",), workers=0, draws=100)
    assert r.summary["family_level"] == FAMILY_LEVEL
    assert r.summary["envelope"] == pytest.approx(band_level(3))
    assert "Bonferroni over 3 parameters" in r.table()


# 10: what used to be accepted silently ------------------------------------------------------


def _folder(tmp_path, impacts=None, **files):
    folder = tmp_path / "camp"
    shutil.copytree(DATA / "quarter-demo", folder)
    if impacts is not None:
        (folder / "impacts.csv").write_text(impacts)
    for name, text in files.items():
        (folder / name.replace("_", ".", 1)).write_text(text)
    return folder


def test_a_liquid_defined_twice_with_other_values_is_refused(tmp_path, capsys):
    folder = _folder(
        tmp_path,
        materials_csv=(
            "kind,name,rho,sigma,eta\nliquid,brine,1100,0.07,1e-3\nliquid,brine,1200,0.07,1e-3\n"
        ),
    )
    status, _, err = _run(capsys, ["validate", folder])
    assert status == 2
    _one_line(err, "materials.csv, row 3", "'brine' is defined again", "first on row 2")


def test_warnings_name_the_file_and_rows(tmp_path, capsys):
    text = (DATA / "quarter-demo" / "impacts.csv").read_text().splitlines(keepends=True)
    head, rows = text[0], text[1:]
    folder = _folder(
        tmp_path,
        impacts="".join([head, *rows, *rows[:3]]),
        materials_csv="kind,name,rho,sigma,eta\nliquid,water,1000,0.072,1e-3\n",
    )
    status, out, err = _run(capsys, ["validate", folder])
    assert status == 0, err
    assert "3 row(s) repeat earlier rows" in out and "impacts.csv, rows" in out
    assert "materials.csv, row 2" in out and "redefines the registry's liquid 'water'" in out


def test_transitions_far_apart_or_repeated_are_warned(tmp_path, capsys):
    sim = campaign(tmp_path, keep=("Dc", "Estar"), name="s")[0]
    folder = Path(sim.attrs["path"])
    lines = (folder / "transitions.csv").read_text().splitlines(keepends=True)
    head, first = lines[0], lines[1]
    cells = first.rstrip("\n").split(",")
    cells[head.split(",").index(next(c for c in head.split(",") if c.startswith("Estar")))] = str(
        3 * float(cells[3])
    )
    (folder / "transitions.csv").write_text("".join([*lines, first, ",".join(cells) + "\n"]))
    status, out, err = _run(capsys, ["validate", folder])
    assert status == 0, err
    assert "repeats row 2" in out and "differ 3.0-fold" in out


def test_one_drop_size_and_height_is_warned(tmp_path, capsys):
    path = tmp_path / "one.csv"
    path.write_text(HEAD + "".join("water,glass-90um,3.1,20,7.1,\n" for _ in range(5)))
    status, out, _ = _run(capsys, ["validate", path])
    assert status == 0 and "share one drop size and one impact energy" in out


def test_a_campaign_may_not_replace_a_shipped_law_nor_exit(tmp_path, capsys):
    from .test_user_laws import LAWS_PY, _campaign_with_laws

    folder = _campaign_with_laws(tmp_path, LAWS_PY.replace('"campaign-viscous"', '"sh"'))
    status, _, err = _run(capsys, ["fit", folder, "--method", "laplace"])
    assert status == 2
    _one_line(err, "may not replace the shipped law 'sh'", "sh-lab")
    assert ci.LAWS["sh"].origin == ci.physics.laws.SHIPPED
    shutil.rmtree(folder)
    folder = _campaign_with_laws(tmp_path, "import sys\nsys.exit(0)\n")
    status, _, err = _run(capsys, ["fit", folder, "--method", "laplace"])
    assert status == 2
    _one_line(err, "called sys.exit(0)")


def test_pooling_over_one_group_is_refused(tmp_path, capsys):
    path = tmp_path / "water.csv"
    path.write_text(
        HEAD + "".join(ROWS) + "".join(r.replace("glass-90um", "glass-215um") for r in ROWS)
    )
    status, _, err = _run(capsys, ["fit", path, "--pool", "liquid", "--method", "laplace"])
    assert status == 2
    _one_line(err, "--pool liquid", "one liquid")


# 11: small ones ----------------------------------------------------------------------------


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
    from .test_user_laws import LAWS_PY, _campaign_with_laws

    folder = _campaign_with_laws(tmp_path, "print('hello from the lab')\n" + LAWS_PY)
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

    from .test_user_laws import _campaign_with_laws

    folder = _campaign_with_laws(tmp_path)
    twin = tmp_path / "twin"
    shutil.copytree(folder, twin)  # another session of the lab, with its copy of laws.py
    try:
        ci.LAWS.pop("campaign-viscous", None)  # a fresh worker has never seen the law
        row = _fit_task((str(folder), "campaign-viscous", {"method": "laplace"}, None))
        assert "kv" in row["parameters"]
        ci.load_laws(twin)  # the same law from an identical file: not a conflict
    finally:
        ci.LAWS.pop("campaign-viscous", None)
