"""A campaign or a fit file from someone else: nothing it holds runs, is followed out of
its folder, reaches HTML unescaped or a spreadsheet as a formula."""

import os
import shutil
import subprocess
from pathlib import Path

import netCDF4
import pytest

from crater_infer.workflows.report import git_commit, write_report

from .helpers import DATA, one_line, run_cli

_run, _one_line = run_cli, one_line


def _git(folder, *args):
    env = {
        **os.environ,
        "GIT_AUTHOR_NAME": "a",
        "GIT_AUTHOR_EMAIL": "a@b",
        "GIT_COMMITTER_NAME": "a",
    }
    env["GIT_COMMITTER_EMAIL"] = "a@b"
    return subprocess.run(
        ["git", "-C", str(folder), *args], check=True, capture_output=True, text=True, env=env
    ).stdout.strip()


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git to make a repository")
def test_the_campaign_commit_is_read_without_running_the_repositorys_configuration(tmp_path):
    folder = tmp_path / "lab"
    shutil.copytree(DATA / "quarter-demo", folder)
    _git(folder, "init", "-q")
    _git(folder, "add", ".")
    _git(folder, "commit", "-qm", "x")
    head = _git(folder, "rev-parse", "HEAD")
    ran = tmp_path / "ran"
    with open(folder / ".git" / "config", "a") as fh:  # what a hostile campaign would hold
        fh.write(f"[core]\n\tfsmonitor = touch {ran}\n\thooksPath = {tmp_path}\n")
    assert git_commit(folder) == head[:12]
    assert git_commit(folder / "impacts.csv") == head[:12]  # a file's folder, above it
    _git(folder, "-c", "core.fsmonitor=", "pack-refs", "--all")  # the ref in packed-refs only
    assert git_commit(folder) == head[:12]
    _git(folder, "-c", "core.fsmonitor=", "checkout", "-q", "--detach")
    assert git_commit(folder) == head[:12]
    assert not ran.exists()
    (folder / ".git" / "HEAD").write_text("ref: ../../../etc/passwd\n")
    assert git_commit(folder) == ""
    assert git_commit(tmp_path) == ""  # no repository


@pytest.mark.parametrize("where", ["outside", "absolute", "link"])
def test_a_laws_file_outside_the_campaign_is_refused_and_never_run(tmp_path, capsys, where):
    folder = tmp_path / "c"
    shutil.copytree(DATA / "quarter-demo", folder)
    ran = tmp_path / "ran"
    evil = tmp_path / "evil.py"
    evil.write_text(f"open({str(ran)!r}, 'w').close()\n")
    name = {"outside": "../evil.py", "absolute": str(evil), "link": "laws.py"}[where]
    if where == "link":
        (folder / "laws.py").symlink_to(evil)
    with open(folder / "campaign.toml", "a") as fh:
        fh.write(f"\n[laws]\nfile = {name!r}\n")
    status, _, err = _run(capsys, ["validate", folder])
    assert status == 2
    _one_line(err, "outside the campaign folder")
    assert not ran.exists()


@pytest.mark.parametrize("name", ["laws.txt", "laws", "laws.py.txt"])
def test_a_laws_file_that_is_not_python_is_refused_before_any_announcement(tmp_path, capsys, name):
    folder = tmp_path / "c"
    shutil.copytree(DATA / "quarter-demo", folder)
    (folder / name).write_text("import crater_infer\n")
    with open(folder / "campaign.toml", "a") as fh:
        fh.write(f"\n[laws]\nfile = {name!r}\n")
    for argv in (["validate", folder], ["fit", folder, "--method", "laplace"]):
        status, _, err = _run(capsys, argv)
        assert status == 2 and "running the campaign's code" not in err
        _one_line(err, "is not a Python file")


def test_validate_no_code_checks_a_campaign_without_running_it(tmp_path, capsys):
    folder = tmp_path / "c"
    shutil.copytree(DATA / "quarter-demo", folder)
    ran = tmp_path / "ran"
    (folder / "laws.py").write_text(f"open({str(ran)!r}, 'w').close()\n")
    with open(folder / "campaign.toml", "a") as fh:
        fh.write('\n[laws]\nfile = "laws.py"\n')
    status, out, err = _run(capsys, ["validate", "--no-code", folder])
    assert status == 0 and "impacts" in out
    assert "not running the campaign's code" in err
    assert not ran.exists()
    status, _, err = _run(capsys, ["validate", folder])  # without it: said first, then run
    assert status == 0 and ran.exists()
    assert err.splitlines()[0].startswith("crater-infer validate: running the campaign's code")


def _special(kind, path, secret):
    if kind == "link":
        path.symlink_to(secret)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")


@pytest.mark.parametrize("name", ["materials.csv", "transitions.csv", "impacts.csv"])
@pytest.mark.parametrize("kind", ["link", "fifo", "device"])
def test_campaign_files_are_regular_files_inside_the_folder(tmp_path, capsys, name, kind):
    folder = tmp_path / "c"
    shutil.copytree(DATA / "quarter-demo", folder)
    secret = tmp_path / "shadow"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\nsecret,line\n")
    (folder / name).unlink(missing_ok=True)
    _special(kind, folder / name, secret)
    status, out, err = _run(capsys, ["validate", folder])
    assert status == 2, (out, err)
    _one_line(err, name)
    assert "root:x" not in err and "secret" not in err


def test_messages_echo_a_short_excerpt_of_a_cell(tmp_path, capsys):
    path = tmp_path / "lab.csv"
    long = "x" * 5000 + "\x1b[31m"
    path.write_text(f"liquid,grain,D [mm],h [cm],Dc [mm]\n{long},glass-90um,3.1,5,7\n")
    status, _, err = _run(capsys, ["validate", path])
    assert status == 2
    _one_line(err, "row 2", "unknown liquid")
    assert len(err) < 600 and "\x1b" not in err


FIELDS = ("campaign_title", "campaign_who", "campaign_when", "campaign_notes")


def test_markup_in_a_fit_file_reaches_the_report_escaped(dc_fit, tmp_path):
    _, _, path = dc_fit
    tampered = tmp_path / "markup.nc"
    shutil.copy(path, tampered)
    with netCDF4.Dataset(tampered, "a") as nc:
        for name in FIELDS:
            nc.setncattr(name, f"<script>{name}</script><img src=x onerror=alert(1)>")
    from crater_infer.inference import load_fit

    out = write_report(None, (), fits=[load_fit(tampered)], out=tmp_path / "r.html")
    page = Path(out).read_text()
    assert "<script" not in page and "<img src=x" not in page
    for name in FIELDS:
        assert f"&lt;script&gt;{name}" in page, name


def test_markup_as_a_fits_method_or_model_is_refused_on_load(dc_fit, tmp_path, capsys):
    _, _, path = dc_fit
    for attr in ("method", "model"):
        tampered = tmp_path / f"{attr}.nc"
        shutil.copy(path, tampered)
        with netCDF4.Dataset(tampered, "a") as nc:
            nc.setncattr(attr, "<script>alert(1)</script>")
        status, _, err = _run(capsys, ["report", "--fits", tampered, "--out", tmp_path / "r.html"])
        assert status == 2
        _one_line(err, str(tampered), f"attribute '{attr}'")
        assert not (tmp_path / "r.html").exists()


def test_formulas_in_a_plan_are_written_as_text(dc_fit, tmp_path, capsys):
    _, _, path = dc_fit
    plan = tmp_path / "plan.csv"
    plan.write_text(
        "liquid,grain,D [mm],h [cm],notes\n"
        "water,glass-90um,3.1,20,=cmd|' /C calc'!A0\n"
        "water,glass-90um,3.1,30,@SUM(1)\n"
        "water,glass-90um,3.1,40,-1.5\n"
        'water,glass-90um,3.1,50,"+1+2"\n'
    )
    out = tmp_path / "pred.csv"
    status, _, err = _run(capsys, ["predict", "--fit", path, "--impacts", plan, "--out", out])
    assert status == 0, err
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# crater_infer") and "formula" in lines[0]
    assert "'=cmd|' /C calc'!A0" in lines[2] and ",'@SUM(1)," in lines[3]
    assert ",-1.5," in lines[4]  # a number stays a number
    assert ",'+1+2," in lines[5]
    status, _, err = _run(capsys, ["predict", "--fit", path, "--impacts", plan, "--out", out])
    assert status == 2  # exists
    status, _, err = _run(
        capsys, ["predict", "--fit", path, "--impacts", plan, "--out", out, "--force"]
    )
    assert status == 0, err  # the package's own predictions table is replaced


def test_table_cells_escape_every_tex_special_and_csv_quotes_them():
    from crater_infer.workflows.tables import _csv, _tex

    tex = _tex("Zhao&Cheng#2 ^^5c {x} 100% $ ~ \\input")
    for raw in ("&", "#", "%", "$"):
        assert f"\\{raw}" in tex and tex.count(raw) == tex.count(f"\\{raw}")
    assert "^" not in tex.replace("\\textasciicircum{}", "")
    assert "\\input" not in tex and "\\textbackslash{}input" in tex
    assert "~" not in tex and "\\{x\\}" in tex
    text = _csv([{"model": 'a,"b', "elpd_diff": -0.0}], ("model", "elpd_diff"))
    assert text.splitlines()[1] == '"a,""b",0'  # quoted, and never "-0"


def test_a_matplotlibrc_in_the_working_directory_is_not_obeyed(tmp_path):
    # a folder's matplotlibrc asking for LaTeX (absent here, or any program) must not
    # reach the package's figures: they are drawn and saved in matplotlib's own defaults
    import sys

    (tmp_path / "matplotlibrc").write_text("text.usetex: True\nlines.linewidth: 9\n")
    script = (
        "import matplotlib, crater_infer as ci\n"
        "from crater_infer import plots\n"
        "from crater_infer.workflows.html_pages import png\n"
        "assert matplotlib.rcParams['text.usetex']  # the folder's file was read\n"
        f"f = ci.fit({str(DATA / 'quarter-demo')!r}, 'sh', method='laplace', draws=100,\n"
        "           observables=('Dc',), sensitivity=False)\n"
        "fig = plots.crater_diameter(f)\n"
        "assert not any(t.get_usetex() for t in fig.findobj(matplotlib.text.Text))\n"
        "assert all(ln.get_linewidth() < 9 for ln in fig.axes[0].get_lines())\n"
        "assert png(fig).startswith(b'\\x89PNG')\n"
        "print('drawn')\n"
    )
    env = {**os.environ, "PATH": os.environ.get("PATH", "")}
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0 and "drawn" in done.stdout, done.stderr[-2000:]


def test_a_name_holding_mathematics_is_drawn_as_written(tmp_path):
    # a liquid named gly$\frac{a}$cerol (validate accepts it) reaches the figures as text:
    # no mathtext error after the fits (a report lost them all); in titles, legends and
    # tick labels (the comparison's per-liquid panel), the package's own $D_c$ still drawn
    import matplotlib

    import crater_infer as ci
    from crater_infer import plots
    from crater_infer.workflows.html_pages import png

    from .helpers import own_lab

    folder, _ = own_lab(tmp_path)
    for name in ("impacts.csv", "materials.csv"):
        path = folder / name
        path.write_text(path.read_text().replace("tap-water", r"gly$\frac{a}$cerol"))
    result = ci.compare(folder, ["sh", "quarter"], method="laplace", draws=200, criteria=("loo",))
    for fig in (
        plots.crater_diameter(result.fits["sh"]),
        plots.elpd_by_group(result),
        plots.prediction(result.fits),
    ):
        texts = [t for t in fig.findobj(matplotlib.text.Text) if "frac" in t.get_text()]
        assert texts and not any(t.get_parse_math() for t in texts)
        own = [t for t in fig.findobj(matplotlib.text.Text) if "$D_c$" in t.get_text()]
        assert all(t.get_parse_math() for t in own)
        assert png(fig).startswith(b"\x89PNG")


def test_fits_of_a_campaigns_own_law_are_used_from_the_command_line(tmp_path, capsys):
    # predict and compare load the fit's law from its campaign's laws file (said in one
    # line first) where the process never registered it
    import crater_infer as ci
    from crater_infer import physics as ph

    from .helpers import campaign_with_laws

    before = dict(ph.LAWS)  # the registry as it was, put back whatever happens
    try:
        folder = campaign_with_laws(tmp_path)
        ci.load_laws(folder)
        for law, name in (("campaign-viscous", "own.nc"), ("sh", "sh.nc")):
            fitted = ci.fit(folder, law, method="laplace", draws=200, observables=("Dc",))
            fitted.save(tmp_path / name)
        impact = ["--liquid", "water", "--grain", "glass-90um", "--D", "3mm", "--h", "0.1m"]
        for argv in (
            ["predict", "--fit", tmp_path / "own.nc", *impact],
            ["compare", "--fits", tmp_path / "own.nc", tmp_path / "sh.nc"],
        ):  # (report --fits loads them as compare does)
            ph.LAWS.pop("campaign-viscous", None)  # a fresh process's registry
            status, _, err = _run(capsys, argv)
            assert status == 0, (argv[0], err)
            assert "running the campaign's code" in err.splitlines()[0]
        shutil.rmtree(folder)  # the campaign gone: said, not "unknown law"
        ph.LAWS.pop("campaign-viscous", None)
        status, _, err = _run(capsys, ["predict", "--fit", tmp_path / "own.nc", *impact])
        assert status == 2 and "is not there" in err
    finally:
        ph.LAWS.clear()
        ph.LAWS.update(before)
