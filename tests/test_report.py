"""The report: valid, self-contained HTML with what it says, and only what the campaign has."""

import base64
from html.parser import HTMLParser

import numpy as np
import pytest

from crater_infer import cli, fit
from crater_infer.workflows.report import write_report

from .helpers import campaign


class _Page(HTMLParser):
    """Open/close balance, section ids, images and their sources, text."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self):
        super().__init__()
        self.stack, self.sections, self.images, self.text, self.errors = [], [], [], [], []
        self.alts, self.captions, self._in_caption = [], [], False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "id" in attrs:
            self.sections.append(attrs["id"])
        if tag == "img":
            self.images.append(attrs.get("src", ""))
            self.alts.append(attrs.get("alt", ""))
        if tag == "figcaption":
            self._in_caption = True
            self.captions.append("")
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag == "figcaption":
            self._in_caption = False
        if not self.stack or self.stack.pop() != tag:
            self.errors.append(tag)

    def handle_data(self, data):
        self.text.append(data)
        if self._in_caption:
            self.captions[-1] += data


def _parse(path):
    page = _Page()
    page.feed(path.read_text())
    assert page.errors == [] and page.stack == [], "unbalanced HTML"
    return page


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    ds, _ = campaign(tmp, seed=14)
    fits = {m: fit(ds, m, method="laplace", chains=2, draws=200) for m in ("sh", "quarter")}
    return write_report(fits=fits, out=tmp / "report.html", say=lambda line: None), fits


@pytest.mark.slow
def test_report_is_valid_html_with_the_comparison_verdict_and_every_figure(full):
    path, fits = full
    page = _parse(path)
    text = " ".join(page.text)
    assert "Which law do the data support?" in text and "clear winner" in text
    for m in fits:
        assert m in text
    assert {"campaign", "comparison", "crater diameter", "depth", "residue", "E*"} <= set(
        page.sections
    )
    # every figure embedded as a PNG: no network needed to open the file
    assert page.images and all(src.startswith("data:image/png;base64,") for src in page.images)
    # comparison, D_c and collapse, depth, residue, E*, five checks and morphology, pair
    assert len(page.images) >= 12
    for words in ("priors", "Provenance and run time", "crater_infer", "seed"):
        assert words in text


@pytest.mark.slow
def test_every_figure_has_its_number_caption_and_alt_text_and_the_paper_figure(full):
    page = _parse(full[0])
    assert len(page.captions) == len(page.images) == len(page.alts)
    for n, (caption, alt) in enumerate(zip(page.captions, page.alts), start=1):
        assert caption.startswith(f"Figure {n}") and "Look for:" in caption
        assert alt.startswith(f"Figure {n}") and alt != "figure"
    joined = " ".join(page.captions)
    for paper in ("Fig. 3A", "Fig. 3B", "Fig. 4", "Fig. 5", "Fig. 6"):
        assert f"the paper's {paper}" in joined


@pytest.mark.slow
def test_report_shows_each_impact_as_computed_the_provenance_and_honest_checks(full):
    import re

    path, fits = full
    page = _parse(path)
    text = " ".join(page.text)
    html = path.read_text()
    n = fits["sh"].attrs["campaign_n_impacts"]
    assert "impacts" in page.sections and f"the {n} impacts" in text
    table = html.split("id='impacts'")[1].split("</section>")[0]
    head = re.findall(r"<th>(.*?)</th>", table)
    assert head[:8] == ["row", "liquid", "bed", "D [mm]", "h [cm]", "U [m/s]", "E [µJ]", "E / mgh"]
    assert head[8:] == ["We", "Re", "Π", "P(below E*)"]
    rows = re.findall(r"<tr><td>(\d+)</td>", table)
    assert len(rows) == n
    # the first impact: U from E, We and Pi from U, as physics computes them
    const = fits["sh"].datatree["constant_data"]
    E, D, rho, sigma = (float(const[k].values[0]) for k in ("E", "D", "rho", "sigma"))
    U = (2 * E / (rho * 3.141592653589793 / 6 * D**3)) ** 0.5
    first = re.findall(r"<td>(.*?)</td>", table.split("<tbody>")[1].split("</tr>")[0])
    assert float(first[5]) == pytest.approx(U, rel=2e-3)
    assert float(first[8]) == pytest.approx(rho * U**2 * D / sigma, rel=2e-3)
    assert 0 <= float(first[11]) <= 1
    for key in ("written", "jax", "numpyro", "arviz", "python"):
        assert key in text
    assert "+-" not in text  # ± throughout
    d = fits["sh"].diagnostics
    if d.findings:
        assert "all clear" not in text


def test_campaign_toml_descriptive_fields_reach_the_report(tmp_path):
    ds, _ = campaign(tmp_path, keep=("Dc",), seed=17)
    folder = tmp_path / "c"
    toml = (folder / "campaign.toml").read_text()
    toml = "\n".join(
        line for line in toml.splitlines() if not line.startswith(("who", "when", "notes"))
    )
    toml = 'who = "A. Lab"\nwhen = "2026-03"\nnotes = "dry sand, 21 °C"\n' + toml
    (folder / "campaign.toml").write_text(toml)
    f = fit(folder, "sh", method="laplace", draws=50)
    page = _parse(write_report(fits=[f], out=tmp_path / "r.html", say=lambda line: None))
    text = " ".join(page.text)
    for value in ("A. Lab", "2026-03", "dry sand, 21 °C"):
        assert value in text


@pytest.mark.slow
def test_a_dc_only_campaign_has_no_depth_residue_or_e_star_section(tmp_path, monkeypatch):
    from crater_infer import compare
    from crater_infer.workflows import report

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=15)
    fits = [fit(ds, m, method="laplace", chains=2, draws=200) for m in ("sh", "quarter")]
    result = compare(fits, criteria=("loo", "evidence"))
    # the report of a comparison already made: its fits, and no comparison made again
    monkeypatch.setattr(report, "compare", lambda *a, **k: pytest.fail("compared again"))
    out = write_report(comparison=result, out=tmp_path / "r.html", say=lambda line: None)
    page = _parse(out)
    assert result.verdict.split(":")[0] in " ".join(page.text)
    assert "crater diameter" in page.sections
    assert not {"depth", "residue", "E*"} & set(page.sections)
    text = " ".join(page.text)
    assert "morphology" not in text.lower().split("observables")[1].split("liquids")[0]


def test_report_command_refuses_an_existing_file_and_a_missing_campaign(tmp_path, capsys):
    out = tmp_path / "r.html"
    out.write_text("keep me")
    status = cli.main(["report", "--demo", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "exists" in err and "Traceback" not in err
    assert out.read_text() == "keep me"
    assert cli.main(["report", "--out", str(tmp_path / "x.html")]) == 2
    assert "give a campaign" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.slow
def test_report_command_reuses_saved_fits_and_writes_each_figure_as_png(tmp_path, capsys):
    ds, _ = campaign(tmp_path, keep=("Dc", "dc"), seed=16)
    paths = [
        str(fit(ds, m, method="laplace", chains=2, draws=200).save(tmp_path / f"{m}.nc"))
        for m in ("sh", "quarter")
    ]
    out, figures = tmp_path / "r.html", tmp_path / "figures"
    status = cli.main(["report", "--fits", *paths, "--out", str(out), "--figures", str(figures)])
    err = capsys.readouterr().err
    assert status == 0, err
    assert "fitting" not in err and "comparing" in err  # the saved fits, not new ones
    page = _parse(out)
    assert "depth" in page.sections and not {"residue", "E*"} & set(page.sections)
    pngs = sorted(figures.glob("*.png"))
    assert {p.stem for p in pngs} >= {"comparison", "elpd-by-group", "crater-diameter", "depth"}
    assert {p.stem for p in figures.glob("*.svg")} == {p.stem for p in pngs}  # and SVG
    from PIL import Image

    for p in pngs:  # 150 dpi, as a lab prints
        with Image.open(p) as image:
            assert image.info["dpi"][0] == pytest.approx(150, abs=0.5)
    embedded = {base64.b64decode(src.split(",", 1)[1]) for src in page.images}
    assert {p.read_bytes() for p in pngs} == embedded  # the same figures, one file each
    # the figures folder, like the report, is never replaced without --force
    status = cli.main(
        ["report", "--fits", *paths, "--out", str(tmp_path / "s.html"), "--figures", str(figures)]
    )
    assert status == 2 and "exists" in capsys.readouterr().err
    assert not (tmp_path / "s.html").exists()


def test_tables_for_the_paper_as_csv_and_latex(tmp_path):
    import csv

    from crater_infer.comparison import compare
    from crater_infer.workflows.tables import digits, write_tables

    ds, _ = campaign(tmp_path, keep=("Dc",), seed=14)
    fits = {m: fit(ds, m, method="laplace", draws=400) for m in ("sh", "quarter")}
    result = compare(fits, criteria=("loo",))
    folder = write_tables(tmp_path / "tables", fits, result)
    rows = list(csv.DictReader((folder / "constants.csv").read_text().splitlines()))
    sh_beta = next(r for r in rows if r["model"] == "sh" and r["parameter"] == "beta")
    draws = fits["sh"].datatree["posterior"]["beta"].values.ravel()
    assert float(sh_beta["median"]) == pytest.approx(np.median(draws), rel=1e-5)
    assert float(sh_beta["low"]) == pytest.approx(np.quantile(draws, 0.03), rel=1e-5)
    assert sh_beta["paper"] == "0.17"  # the seed paper's
    quarter = [r for r in rows if r["model"] == "quarter"]
    assert all(r["paper"] == "" for r in quarter if r["parameter"] == "C")  # another C
    ranked = list(csv.DictReader((folder / "comparison.csv").read_text().splitlines()))
    assert [r["model"] for r in ranked] == [m.model for m in result.models]
    assert sh_beta["paper_err"] == "0.01"
    tex = (folder / "constants.tex").read_text()
    assert tex.count(r"\begin{tabular}") == 2  # one table per law
    assert r"$\beta$" in tex and "\\bottomrule" in tex and r"$0.17 \pm 0.01$" in tex
    sh_table = tex.split(r"\end{tabular}")[0]
    # the constants, then the scatters as a group, named as the guide writes them
    assert (
        sh_table.index(r"$\beta$")
        < sh_table.index("scatter")
        < sh_table.index(r"$\sigma(\ln D_c)$")
    )
    d = digits(float(sh_beta["low"]), float(sh_beta["high"]))
    assert f"{float(sh_beta['median']):.{d}f} & [{float(sh_beta['low']):.{d}f}," in tex
    assert ",-0," not in (folder / "comparison.csv").read_text()
    assert digits(1.601, 1.674) == 3 and digits(0.162, 0.173) == 4 and digits(900.0, 940.0) == 0
    assert r"\pm" in (folder / "comparison.tex").read_text()
