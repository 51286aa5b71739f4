"""What a user hits: bad input exits 2 with one line naming what to fix, and writes nothing."""

import json
import os
import shutil
from pathlib import Path

import pytest

from crater_infer.cli import main

from .helpers import DATA, run_cli

WATER = ["--liquid", "water", "--grain", "glass-90um"]


def _campaign(tmp_path, toml=None, name="c"):
    folder = tmp_path / name
    shutil.copytree(DATA / "quarter-demo", folder)
    if toml is not None:
        (folder / "campaign.toml").write_bytes(toml if isinstance(toml, bytes) else toml.encode())
    return folder


def _run(capsys, argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def _files(tmp_path):
    return sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))


TOML_CASES = [
    (b"title = 'x'\nnotes = '\xff\xfe'\n", "not UTF-8"),
    ("n = " + "9" * 5000 + "\n", "cannot be read as a campaign file"),
    ("a = " + "[" * 2000 + "]" * 2000 + "\n", "campaign.toml"),
    ('priors = "x"\n', "[priors] must be a table"),
    ("priors = [1, 2]\n", "[priors] must be a table"),
    ('[priors]\nbeta = {dist = ["normal"], loc = 0.1, scale = 0.1}\n', "unknown dist"),
    ("[priors]\nbeta = {dist = 'normal', loc = 0.1, scale = 1" + "0" * 400 + "}\n", "finite"),
    ("[priors]\nbeta = {dist = 'normal', loc = nan, scale = 0.1}\n", "loc must be a finite"),
    ("[priors]\nbetta = {dist = 'normal', loc = 0.1, scale = 0.1}\n", "did you mean beta"),
    ("[priors]\nbeta = {dist = 'normal', loc = 0.1, sd = 5, scale = 1}\n", "not 'sd'"),
    ("[priors]\nbeta = {dist = 'fixed', value = true}\n", "value must be a finite number"),
    ("[priors]\nK = {dist = 'lognormal', loc = 0, scale = 1e400}\n", "scale must be a finite"),
    ("[priors]\nK = {dist = 'lognormal', loc = inf, scale = 1}\n", "loc must be a finite"),
    ("[priors]\nK = {dist = 'lognormal', loc = 0, scale = nan}\n", "scale must be a finite"),
    ("[priors]\nK = {dist = 'lognormal', loc = 0, scale = -0.02}\n", "scale must be positive"),
    ("[priors]\nsigma_Dc = {dist = 'fixed', value = -1}\n", "fixed scale must be positive"),
    ("titel = 'x'\n", "unknown key 'titel' (did you mean title"),
]


@pytest.mark.parametrize("toml, message", TOML_CASES, ids=[m for _, m in TOML_CASES])
@pytest.mark.parametrize("command", ["validate", "fit"])
def test_bad_campaign_toml(tmp_path, capsys, toml, message, command):
    folder = _campaign(tmp_path, toml)
    before = _files(tmp_path)
    argv = [command, folder] + (
        ["--method", "laplace", "--out", tmp_path / "f.nc"] * (command == "fit")
    )
    status, out, err = _run(capsys, argv)
    assert status == 2, err
    assert message in err and "campaign.toml" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and len(err) < 2000
    assert _files(tmp_path) == before


def _unreadable(monkeypatch, name):
    """Make reading a file called ``name`` fail as permission denied (tests run as root)."""
    real = Path.read_text

    def read_text(self, *a, **k):
        if self.name == name:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "read_text", read_text)


@pytest.mark.parametrize("name", ["impacts.csv", "campaign.toml", "materials.csv"])
def test_unreadable_files(tmp_path, capsys, monkeypatch, name):
    folder = _campaign(tmp_path)
    (folder / "materials.csv").write_text("kind,name,rho,sigma,eta\nliquid,brine,1100,0.07,1e-3\n")
    _unreadable(monkeypatch, name)
    status, _, err = _run(capsys, ["validate", folder])
    assert status == 2 and "Permission denied" in err and name in err and "Traceback" not in err


def test_unreadable_folder(tmp_path, capsys, monkeypatch):
    folder = _campaign(tmp_path)
    real = Path.iterdir

    def iterdir(self):
        if self == folder:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "iterdir", iterdir)
    status, _, err = _run(capsys, ["validate", folder])
    assert status == 2 and "cannot be read" in err and str(folder) in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--seed", "-1"], "--seed: -1 is below 0"),
        (["simulate", "--params", "foo=1"], "'foo': not a parameter"),
        (["simulate", "--params", "C=-1"], "C = -1: C must be positive"),
        (["fit", DATA / "quarter-demo", "--target-accept", "1.5"], "not between 0 and 1"),
        (["fit", DATA / "quarter-demo", "--chains", "0"], "--chains: 0 is below 1"),
        (["fit", DATA / "quarter-demo", "--mcse", "2"], "--mcse: 2 is not between 0 and 1"),
        (["compare", DATA / "quarter-demo", "--mcse", "x"], "--mcse: 'x' is not a number"),
        (["predict", *WATER, "--D", "1km", "--E", "6e-5J"], "implausible for D"),
        (["predict", *WATER, "--D", "3mm", "--E", "6e-5J", "--phi-c", "1.5"], "packing fraction"),
        (["predict", *WATER, "--D", "3mm", "--E", "6e-5J", "--A", "-1"], "--A must be positive"),
        (["predict", *WATER, "--D", "3mm", "--E", "6e-5J", "--model", "shh"], "did you mean sh"),
    ],
)
def test_bad_command_lines(tmp_path, capsys, argv, message):
    if argv[0] == "simulate":
        argv = [*argv, "--design", "small", "--out", tmp_path / "sim"]
    status, out, err = _run(capsys, argv)
    assert status == 2, err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "sim").exists()


@pytest.mark.parametrize("text", ["6e-5J", "1e-3J", "60uJ", "60 µJ"])
def test_energies_glued_to_their_unit_parse(capsys, text):
    status, out, err = _run(capsys, ["predict", *WATER, "--D", "3.1mm", "--E", text, "--json"])
    assert status == 0, err
    assert json.loads(out)["E"] == pytest.approx(1e-3 if text == "1e-3J" else 6e-5, rel=1e-12)


def test_outputs_are_checked_before_any_work(tmp_path, capsys):
    folder = tmp_path / "existing"
    folder.mkdir()
    status, _, err = _run(
        capsys, ["fit", DATA / "quarter-demo", "--method", "laplace", "--out", folder, "--force"]
    )
    assert status == 2 and "is a folder" in err
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: nothing to check here
            pytest.skip("running as root")
        status, _, err = _run(capsys, ["simulate", "--out", locked / "sim"])
        assert status == 2 and "cannot be written" in err
    finally:
        os.chmod(locked, 0o700)
    a_file = tmp_path / "result.json"
    a_file.write_text("keep me")
    status, _, err = _run(capsys, ["simulate", "--design", "small", "--out", a_file, "--force"])
    assert status == 2 and "is a file" in err and a_file.read_text() == "keep me"


def test_interrupt_prints_one_line_and_exits_130(tmp_path, capsys, monkeypatch):
    from crater_infer.cli.commands import validate
    from crater_infer.cli.status import INTERRUPTED

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(validate, "run", interrupted)
    status, _, err = _run(capsys, ["validate", DATA / "quarter-demo"])
    assert status == INTERRUPTED == 130
    assert err.strip() == "crater-infer validate: interrupted; nothing was written"


def test_one_chain_fits_and_says_r_hat_is_undefined(tmp_path, capsys):
    from .helpers import campaign

    campaign(tmp_path, keep=("Dc",))
    argv = ["fit", tmp_path / "c", "--chains", "1", "--draws", "100", "--warmup", "100", "--json"]
    status, out, err = _run(capsys, argv)
    assert status in (0, 3), err
    assert "R-hat, whether chains agree, is undefined" in out and "Traceback" not in err


def _dead_pid():
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_leftovers_of_a_killed_write_are_cleaned_and_moved_results_restored(tmp_path):
    from crater_infer.base.atomic import atomic_path

    pid = _dead_pid()
    target = tmp_path / "fit.nc"
    stale_file = tmp_path / f".fit.nc.crater-infer-{pid}.abcd.tmp"
    stale_file.write_text("half a file")
    live = tmp_path / f".fit.nc.crater-infer-{os.getpid()}.efgh.tmp"  # a write under way
    live.write_text("being written")
    with atomic_path(target) as tmp:
        tmp.write_text("new result")
    assert target.read_text() == "new result"
    assert not stale_file.exists() and live.exists()

    # killed between moving the old result aside and moving the new one in
    folder = tmp_path / "comparison"
    aside = tmp_path / f".comparison.crater-infer-{pid}.old.wxyz"
    (aside / "comparison").mkdir(parents=True)
    (aside / "comparison" / "comparison.json").write_text("{}")
    half = tmp_path / f".comparison.crater-infer-{pid}.ijkl"
    half.mkdir()
    with pytest.raises(Exception, match="exists"):
        with atomic_path(folder, directory=True):
            pass
    assert (folder / "comparison.json").read_text() == "{}"  # the user's result is back
    assert not aside.exists() and not half.exists()


HEAD = "liquid,grain,D [mm]"


@pytest.mark.parametrize(
    "text, message",
    [
        # the header on row 4 (after comments); an unknown height column, named with its fix
        (
            "# lab book p. 12\n# 2026-11-02\n\n"
            + HEAD
            + ",height [cm],Dc [mm]\nwater,glass-90um,3.1,5,7\n",
            "row 4, column 'height [cm]': unknown column; did you mean h (the release height)?",
        ),
        (
            HEAD + ",DC [mm],h [cm]\nwater,glass-90um,3.1,7,5\n",
            "ambiguous column: Dc is the crater diameter; dc is the crater depth",
        ),
        ("# x\nliquid,grain,Dc [mm]\nwater,glass-90um,7\n", "row 2, column 'D': missing column"),
    ],
)
def test_headers_are_read_as_the_user_wrote_them(tmp_path, capsys, text, message):
    path = tmp_path / "lab.csv"
    path.write_text(text)
    status, _, err = _run(capsys, ["validate", path])
    assert status == 2 and message in err, err


def test_case_folded_headers_and_excel_rows(tmp_path, capsys):
    path = tmp_path / "lab.csv"
    path.write_text(
        "liquid,grain,d [MM],H [cm],dc [mm],notes\n"
        "water,glass-90um,3.1,5,1.2,first drop\n"
        "water,glass-90um,3.1,10,1.4,\n"
        ",,,,,\n,,,,,\n"
    )
    status, out, err = _run(capsys, ["validate", path])
    assert status == 0, err
    assert "2 impacts" in out and "kept as labels to pool by (--pool notes): notes" in out
    from crater_infer import load_campaign

    ds = load_campaign(path)
    assert ds.D.values.tolist() == pytest.approx([3.1e-3, 3.1e-3])
    assert ds.h.values.tolist() == pytest.approx([0.05, 0.1])


def test_drops_past_the_terminal_velocity_table_are_warned(tmp_path, capsys):
    path = tmp_path / "lab.csv"
    path.write_text("liquid,grain,D [cm],h [cm],Dc [mm]\nwater,glass-90um,3,5,7\n")
    status, out, _ = _run(capsys, ["validate", path])
    assert status == 0 and "WARNING" in out and "larger than 5.8 mm" in out and "row 2" in out


@pytest.mark.parametrize(
    ("energy", "message"),
    [
        (["--h", "0m"], "h must be positive"),
        (["--E", "0J"], "E must be positive"),
        (["--U", "0m/s"], "U must be positive"),
        (["--h=-1m"], "h must be positive"),
        (["--E=-1e-5J"], "E must be positive"),
    ],
)
def test_predict_from_a_fit_refuses_an_impact_without_energy(dc_fit, capsys, energy, message):
    # refused as without --fit: no "Dc 0 mm" nor "E = nan" printed with status 0
    _, _, path = dc_fit
    base = ["predict", "--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm", *energy]
    for argv in ([*base, "--fit", str(path)], base):
        status, out, err = run_cli(capsys, argv)
        assert status == 2 and message in err and not out, (argv, err)
    status, _, err = run_cli(capsys, [*base[: -len(energy)], "--h", "0.2m", "--D", "0mm"])
    assert status == 2 and "D must be" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--beta", "-5"], "outside beta's prior, uniform on"),
        (["--C", "-1"], "--C must be positive"),
        (["--C", "1e300"], "no crater a drop makes"),
        (["--width", "-1"], "not a positive number"),
        (["--width", "inf"], "not a positive number"),
    ],
)
def test_predict_at_given_constants_refuses_what_a_simulation_refuses(capsys, argv, message):
    base = ["predict", "--liquid", "water", "--grain", "glass-90um", "--D", "3.1mm", "--h", "0.2m"]
    status, out, err = run_cli(capsys, [*base, *argv])
    assert status == 2 and message in err and not out, err


def test_predict_from_a_fit_refuses_a_width_of_its_own(dc_fit, capsys):
    _, _, path = dc_fit
    argv = ["predict", "--fit", str(path), "--liquid", "water", "--grain", "glass-90um"]
    argv += ["--D", "3.1mm", "--h", "0.2m", "--width", "0.3"]
    status, _, err = run_cli(capsys, argv)
    assert status == 2 and "--width is the fit's own" in err


@pytest.mark.parametrize("name", ['lab "A"', "back\\slash", "two\nlines", "tab\there"])
def test_init_writes_a_valid_campaign_toml_whatever_the_name(tmp_path, capsys, name):
    folder = tmp_path / name
    assert run_cli(capsys, ["init", str(folder)])[0] == 0
    table = folder / "impacts.csv"
    table.write_text(table.read_text().replace("# an example row (delete it, or the #): ", ""))
    status, out, err = run_cli(capsys, ["validate", str(folder)])
    assert status == 0 and "1 impacts" in out, err
    import tomllib

    assert tomllib.loads((folder / "campaign.toml").read_text())["title"] == name


def test_init_says_what_is_wrong_with_a_long_name_or_a_parent_that_is_not_a_folder(
    tmp_path, capsys
):
    for length in (250, 300):  # a name a file system holds, one it does not
        folder = tmp_path / ("x" * length)
        status, _, err = run_cli(capsys, ["init", str(folder)])
        if length <= 255:
            assert status == 0 and folder.is_dir(), err
        else:
            assert status == 2 and "at most 255" in err and len(err.splitlines()) == 1
    fifo = tmp_path / "fifo1"
    os.mkfifo(fifo)
    status, _, err = run_cli(capsys, ["init", str(fifo / "x")])
    assert status == 2 and "is not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo1", "x" * 250]  # nothing left


def _with_column(tmp_path, name, cells):
    """quarter-demo's impacts with one more column ``name`` (cells by row, cycled)."""
    import shutil

    folder = tmp_path / "c"
    shutil.copytree(DATA / "quarter-demo", folder)
    path = folder / "impacts.csv"
    lines = path.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    out = lines[:start] + [f"{lines[start]},{name}"]
    out += [f"{ln},{cells[k % len(cells)]}" for k, ln in enumerate(lines[start + 1 :])]
    path.write_text("\n".join(out) + "\n")
    return folder


@pytest.mark.parametrize("name", ["file_row", "campaign", "impact", "liquid_source"])
def test_a_column_named_as_what_the_package_adds_is_refused(tmp_path, capsys, name):
    folder = _with_column(tmp_path, name, ["a", "b"])
    status, _, err = run_cli(capsys, ["validate", str(folder)])
    assert status == 2 and f"column '{name}'" in err and "keeps for its own" in err, err


def test_pooling_by_a_label_with_empty_cells_names_the_rows(tmp_path, capsys):
    folder = _with_column(tmp_path, "op", ["ann", "bob", ""])
    status, _, err = run_cli(capsys, ["fit", str(folder), "--method", "laplace", "--pool", "op"])
    assert status == 2 and "have no op (row(s) 4, 7, 10" in err, err


@pytest.mark.parametrize("name", ["C", "A", "C1", "C2"])
def test_pooling_by_a_label_named_as_a_parameter_is_refused_before_any_work(tmp_path, capsys, name):
    folder = _with_column(tmp_path, name, ["x", "y"])
    status, _, err = run_cli(capsys, ["fit", str(folder), "--method", "laplace", "--pool", name])
    assert status == 2 and "rename the column" in err and f"{name!r}" in err, err


def test_an_energy_from_a_height_is_checked_as_an_energy_column_is(tmp_path, capsys):
    # D 0.01 mm from 5 cm gives 2.3e-18 J: refused at the height's cell, as E = 1e-16 J is
    cells, column = "0.01,5", "h"
    path = tmp_path / "dc.csv"
    path.write_text(f"liquid,grain,D [mm],h [cm],Dc [mm]\nwater,glass-90um,{cells},1.0\n"
                    "water,glass-90um,3.1,5,8.0\n")  # fmt: skip
    status, _, err = run_cli(capsys, ["validate", str(path)])
    assert status == 2 and f"row 2, column '{column}'" in err, err


@pytest.mark.parametrize(
    "argv", [["--tables", "same", "--figures", "same"], ["--tables", "r.html"]]
)
def test_report_outputs_sharing_a_path_are_refused_before_any_work(tmp_path, capsys, argv):
    out = ["--out", str(tmp_path / "r.html")]
    argv = [a if a in ("--tables", "--figures") else str(tmp_path / a) for a in argv]
    status, _, err = run_cli(capsys, ["report", str(DATA / "quarter-demo"), *out, *argv])
    assert status == 2 and "name one path" in err and not list(tmp_path.iterdir()), err


def test_a_campaign_given_twice_is_refused_and_a_copy_warned_about(tmp_path, capsys):
    import json
    import shutil

    from crater_infer.campaign.load import load_campaigns

    one = tmp_path / "a"
    shutil.copytree(DATA / "quarter-demo", one)
    status, _, err = run_cli(
        capsys, ["fit", str(one), str(tmp_path / "." / "a"), "--method", "laplace"]
    )
    assert status == 2 and "given twice" in err, err
    shutil.copytree(one, tmp_path / "b")  # the same impacts under another name
    ds = load_campaigns([one, tmp_path / "b"])
    said = json.loads(ds.attrs["warnings"])
    assert any("repeat those of" in w and str(one) in w for w in said), said
    other = load_campaigns([one, DATA / "spreading-demo"])
    assert not any("repeat those of" in w for w in json.loads(other.attrs["warnings"]))
