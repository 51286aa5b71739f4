"""Reading a lab's tables: quoted cells, separators and layouts named, one plausibility
check for every quantity, and what used to be accepted silently (materials defined twice,
warnings naming the file and rows, far-apart transitions, one drop size, a laws file
replacing a shipped law, pooling over one group). Each case: its exit status, no
traceback, one line naming the file, row or option."""

import json
import shutil
from pathlib import Path

import pytest

import crater_infer as ci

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


# quoted fields are data; other separators and layouts are named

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


# one plausibility check for every quantity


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


# what used to be accepted silently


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
    from .helpers import LAWS_PY, campaign_with_laws

    folder = campaign_with_laws(tmp_path, LAWS_PY.replace('"campaign-viscous"', '"sh"'))
    status, _, err = _run(capsys, ["fit", folder, "--method", "laplace"])
    assert status == 2
    _one_line(err, "may not replace the shipped law 'sh'", "sh-lab")
    assert ci.LAWS["sh"].origin == ci.physics.laws.SHIPPED
    shutil.rmtree(folder)
    folder = campaign_with_laws(tmp_path, "import sys\nsys.exit(0)\n")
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


def test_every_mistake_of_a_file_in_one_pass_and_the_drop_size_named(tmp_path, capsys):
    import csv

    from .helpers import own_lab, run_cli

    folder, _ = own_lab(tmp_path)
    path = folder / "impacts.csv"
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    h = rows[0]
    Dc, dc, D = h.index("Dc [mm]"), h.index("dc [mm]"), h.index("D [mm]")
    rows[19][Dc], rows[19][dc] = "1.1", rows[19][Dc]  # file row 20: D_c and d_c swapped
    rows[32][Dc] = f"{float(rows[32][Dc]) * 10:.2f}"  # row 33: a slipped decimal point
    rows[39][D] = f"{float(rows[39][D]) / 10:.3f}"  # row 40: the drop size in cm
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    status, _, err = run_cli(capsys, ["validate", folder])
    assert status == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    problem = next(i for i, s in enumerate(lines) if "row 20, column 'dc'" in s)
    slip = next(i for i, s in enumerate(lines) if "row 33, column 'Dc'" in s)
    drop = next(i for i, s in enumerate(lines) if "row 40, column 'D'" in s)
    assert problem < min(slip, drop)  # the errors first, then the warnings
    assert "correct the drop size" in lines[drop]
    assert not any("row 40, column 'Dc'" in s or "row 40, column 'Dg'" in s for s in lines)
