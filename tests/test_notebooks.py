"""The shipped notebooks run from top to bottom (fast settings) and show what they say."""

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

FOLDER = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(FOLDER.glob("*.ipynb"))

# what each notebook's outputs must hold (besides figures and no errors)
EXPECT = {
    "01-fit-a-new-campaign": (
        r"rows? \d+( to \d+)?, column 'D'",  # the validation errors name rows and column
        r"'watr'",
        r"'height",
        r"ethanol on glass-427um, D 2.5 mm: D_c [\d.]+ mm \(94%: [\d.]+ to [\d.]+; the law",
        r"(\d) of 7 constants' 94% HDIs hold the simulated truth",
    ),
    "02-predictive-checks": (
        r"\d+% of Dc inside their 94% predictive interval",
        r"spreading: D_c scatters [\d.]+% about the law",
    ),
    "03-model-selection-report": (r"clear winner|cannot tell", r"log Bayes factor", r"wrote "),
    "04-add-your-own-law": (
        r"numpy-law refused",
        r"forgets-kv refused",
        r"kv",
        r"clear winner|cannot tell",
        r"four liquids: kv = [+-]0\.00",  # kv pinned near its true 0 by four viscosities
        r"kappa +0\.1\d",  # the user's observable's constant, near its simulated 0.13
    ),
}


def test_the_four_notebooks_are_shipped_and_expected():
    assert [p.stem for p in NOTEBOOKS] == sorted(EXPECT)


def _no_library_code(nb):
    """No function or class is defined in a notebook, except the law of 04 (the point)."""
    for cell in nb.cells:
        if cell.cell_type == "code":
            for name in re.findall(r"^(?:def|class) (\w+)", cell.source, flags=re.M):
                assert name in {"log_dc", "numpy_law", "forgets_kv"}, name
            assert "matplotlib" not in cell.source, "figures come from crater_infer.plots"


def _run(path, monkeypatch, fast=True):
    """Execute the notebook as a user would (in its folder); its outputs' text."""
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        "commit notebooks without outputs"
    )
    _no_library_code(nb)
    monkeypatch.setenv("CRATER_INFER_NOTEBOOK_FAST", "1" if fast else "0")
    client = NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    text = "".join(o.get("text", "") for o in outputs)
    # no warnings the user did not cause (tqdm's notebook notice, dependencies' notices)
    said = "".join(o.get("text", "") for o in outputs if o.get("name") == "stderr")
    assert "Warning" not in said, said[:500]
    assert "--" not in text.replace("---", ""), "a command-line flag printed in Python"
    for pattern in EXPECT[path.stem]:
        assert re.search(pattern, text), f"{path.name}: no output matches {pattern!r}"
    figure_cells = [c for c in nb.cells if c.cell_type == "code" and "plots." in c.source]
    for cell in figure_cells:  # every figure call shows its figure inline
        assert any("image/png" in o.get("data", {}) for o in cell.outputs), cell.source
    if path.stem == "01-fit-a-new-campaign":
        held = int(re.search(EXPECT[path.stem][-1], text).group(1))
        assert held >= 5  # a 94% HDI misses the truth now and then, not often
    return text


DEFAULTS = [p for p in NOTEBOOKS if p.stem.startswith(("01", "04"))]
# 01 and 04 run at the package's defaults, which checks all that a fast run would and more
FAST = [p for p in NOTEBOOKS if p not in DEFAULTS]


@pytest.mark.slow
@pytest.mark.parametrize("path", FAST, ids=[p.stem for p in FAST])
def test_notebook_runs(path, monkeypatch):
    _run(path, monkeypatch)


@pytest.mark.slow
@pytest.mark.parametrize("path", DEFAULTS, ids=[p.stem for p in DEFAULTS])
def test_notebook_runs_with_the_packages_defaults(path, monkeypatch):
    # as a user runs it (NUTS, the default budgets); the README says how long each takes
    text = _run(path, monkeypatch, fast=False)
    assert "fit by nuts" in text and "fit by laplace" not in text
