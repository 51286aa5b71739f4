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
        r"unknown liquid '[\w-]+' \(did you mean",
        r"column 'height': unknown column",
        r"row \d+, column 'Dc': [\d.]+ mm gives D_c/D = [\d.]+, [\d.]+ times .* a typo",
        r"[\w-]+ on [\w-]+, D [\d.]+ mm: D_c [\d.]+ mm \(94%: [\d.]+ to [\d.]+; the law",
        r"hold the simulated truth|records no truth",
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


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """Where the notebooks run and write their fits and reports: a temporary folder laid
    out as the project is (its ``data`` the project's), never ``notebooks/`` itself."""
    folder = tmp_path_factory.mktemp("notebooks")
    (folder / "data").symlink_to(FOLDER.parent / "data", target_is_directory=True)
    return folder


def _run(path, monkeypatch, workdir, fast=True, campaign=None):
    """Execute the notebook as a user would (from a folder beside the project's data), on
    its own campaign or on ``campaign`` (given as a user does, by CRATER_INFER_CAMPAIGN);
    its outputs' text."""
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        "commit notebooks without outputs"
    )
    _no_library_code(nb)
    monkeypatch.setenv("CRATER_INFER_NOTEBOOK_FAST", "1" if fast else "0")
    if campaign is None:
        monkeypatch.delenv("CRATER_INFER_CAMPAIGN", raising=False)
    else:
        monkeypatch.setenv("CRATER_INFER_CAMPAIGN", str(campaign))
    client = NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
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
    for cell in figure_cells:  # every figure call shows its figure inline, or says why not
        said = "".join(o.get("text", "") for o in cell.outputs)
        drawn = any("image/png" in o.get("data", {}) for o in cell.outputs)
        assert drawn or "in this campaign: no " in said, cell.source
    return text


DEFAULTS = [p for p in NOTEBOOKS if p.stem.startswith("01")]
# 01 runs at the package's defaults (NUTS, its budgets), which checks all that a fast run
# would and more; the others' fits are the same calls with the fast settings
FAST = [p for p in NOTEBOOKS if p not in DEFAULTS]


@pytest.mark.slow
@pytest.mark.parametrize("path", FAST, ids=[p.stem for p in FAST])
def test_notebook_runs(path, monkeypatch, workdir):
    _run(path, monkeypatch, workdir)


@pytest.mark.slow
@pytest.mark.parametrize("path", DEFAULTS, ids=[p.stem for p in DEFAULTS])
def test_notebook_runs_with_the_packages_defaults(path, monkeypatch, workdir):
    # as a user runs it (NUTS, the default budgets); the README says how long each takes
    text = _run(path, monkeypatch, workdir, fast=False)
    assert "fit by nuts" in text and "fit by laplace" not in text


@pytest.mark.slow
def test_notebook_01_runs_on_another_campaign_and_checks_its_recorded_truth(monkeypatch, workdir):
    # a folder with transitions.csv, each drop its own D, heights in cm, a session column
    campaign = FOLDER.parent / "data" / "examples" / "lab-campaign"
    text = _run(FOLDER / "01-fit-a-new-campaign.ipynb", monkeypatch, workdir, campaign=campaign)
    held = re.search(
        r"(\d) of (\d) constants' central 94% intervals hold the simulated truth", text
    )
    assert held and int(held.group(2)) == 7  # its campaign.toml's truth, every constant
    # its three measured E* follow another criterion (3 E*): A misses, the others hold
    assert int(held.group(1)) >= 5
    assert "E* " in text and "(94% of a new measurement:" in text
    assert "my-campaign" not in text  # nothing of the default campaign


@pytest.fixture(scope="module")
def own_lab_campaign(tmp_path_factory):
    """A campaign no notebook was written for: the lab's own liquids and beds in its
    materials.csv, each drop its own D, heights in cm, three sessions, no morphology."""
    from .helpers import own_lab

    folder, _ = own_lab(tmp_path_factory.mktemp("own-lab-notebooks"))
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_notebook_runs_on_a_labs_own_campaign(path, monkeypatch, own_lab_campaign, workdir):
    # the prediction of 01 on the lab's own beds, the checks of 02 without morphology, the
    # report of 03 without a phase diagram, the user's law of 04 on two liquids
    text = _run(path, monkeypatch, workdir, campaign=own_lab_campaign)
    assert "my-campaign" not in text  # nothing of the notebook's own campaign
    if path.stem.startswith(("01", "03")):  # the campaign's summary, its own liquids
        assert "silicone-oil-5cSt on glass-100um: 12" in text
    if path.stem.startswith("01"):
        assert re.search(r"silicone-oil-5cSt on [\w-]+, D [\d.]+ mm: D_c [\d.]+ mm", text)
        assert "did you mean silicone-oil-5cSt" in text  # the campaign's own names offered


def test_a_notebook_given_a_campaign_that_is_not_there_says_so_in_the_packages_words(
    tmp_path, monkeypatch, workdir
):
    # 01 (it shows the table as written; 02-04 begin with ci.fit or ci.load_campaign)
    from nbclient.exceptions import CellExecutionError

    for path in NOTEBOOKS[:1]:
        nb = nbformat.read(path, as_version=4)
        monkeypatch.setenv("CRATER_INFER_NOTEBOOK_FAST", "1")
        monkeypatch.setenv("CRATER_INFER_CAMPAIGN", str(tmp_path / "no-such-campaign"))
        client = NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
        )
        with pytest.raises(CellExecutionError) as failed:
            client.execute()
        assert "InputError" in str(failed.value) and "no-such-campaign" in str(failed.value)
        assert "FileNotFoundError" not in str(failed.value), path.name
