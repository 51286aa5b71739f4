"""The suite writes nothing under HOME: a fit, a figure and a notebook run with a HOME they
may not write to (read-only, and for a root user who could write anyway, checked
unchanged after)."""

import os
import stat
import subprocess
import sys

import nbformat
import pytest
from nbclient import NotebookClient

from .helpers import campaign


def _contents(home):
    return sorted(str(p.relative_to(home)) for p in home.rglob("*"))


@pytest.fixture
def home(tmp_path):
    folder = tmp_path / "home"
    folder.mkdir()
    (folder / "kept.txt").write_text("the user's own file\n")
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    yield folder
    folder.chmod(stat.S_IRWXU)
    assert _contents(folder) == ["kept.txt"]


def test_the_suites_own_folders_are_temporary():
    for variable in ("MPLCONFIGDIR", "JUPYTER_RUNTIME_DIR", "IPYTHONDIR"):
        assert "crater-infer-test-" in os.environ[variable], variable


def test_a_fit_and_a_figure_with_a_read_only_home(tmp_path, home):
    campaign(tmp_path, keep=("Dc",), seed=3)
    code = (
        "import crater_infer as ci; from crater_infer import plots;"
        f"r = ci.fit({str(tmp_path / 'c')!r}, 'sh', method='laplace', draws=200);"
        f"plots.crater_diameter(r).savefig({str(tmp_path / 'f.png')!r}); print('ok')"
    )
    env = {**os.environ, "HOME": str(home)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ok") and (tmp_path / "f.png").stat().st_size > 0


def test_a_notebook_with_a_read_only_home(tmp_path, home, monkeypatch):
    campaign(tmp_path, keep=("Dc",), seed=4)
    nb = nbformat.v4.new_notebook()
    nb.cells.append(
        nbformat.v4.new_code_cell(
            "import crater_infer as ci\nfrom crater_infer import plots\n"
            f"r = ci.fit({str(tmp_path / 'c')!r}, 'sh', method='laplace', draws=200)\n"
            "plots.crater_diameter(r)\nprint(r.diagnostics.ok)"
        )
    )
    monkeypatch.setenv("HOME", str(home))
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = nb.cells[0].outputs
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert "True" in "".join(o.get("text", "") for o in outputs)
