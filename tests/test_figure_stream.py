"""The report's figures drawn beside its fits: the figures one process draws, a figure that
fails said and left out, a drawing process that dies replaced by the report's own."""

import dataclasses

import pytest

from crater_infer import compare, fit
from crater_infer.workflows import figure_stream as fs
from crater_infer.workflows.report import _drawn_or_why, _standing, draw_one, write_report

from .helpers import campaign


@pytest.fixture(scope="module")
def dc_fits(tmp_path_factory):
    ds, _ = campaign(tmp_path_factory.mktemp("stream"), keep=("Dc",), seed=15)
    fits = {m: fit(ds, m, method="laplace", chains=2, draws=200) for m in ("sh", "quarter")}
    return fits, compare(fits, criteria=("loo",))


@pytest.mark.slow
def test_the_figures_drawn_beside_the_fits_are_those_drawn_in_one_process(dc_fits):
    fits, result = dc_fits
    best = fits[result.best]
    slugs = ["collapse", "pareto-k", "comparison", "elpd-by-group"]
    said = []
    with fs.FigureStream(_drawn_or_why, said.append, _standing) as stream:
        for name, f in fits.items():
            stream.fitted(name, f, ["collapse", "pareto-k"])
        for _ in range(600):  # until the drawing process has drawn the leader's first figure
            if stream.beside:
                break
            stream._take(wait=0.1)
        got = stream.finish(result, best, slugs)
    assert list(got) == slugs
    assert stream.beside, "the drawing process drew none of them"
    for slug in slugs:  # byte for byte
        assert got[slug][0] == draw_one(slug, result, best)[0], slug
    assert any("beside the fits" in line for line in said)


@pytest.mark.slow
def test_a_figure_that_fails_is_said_and_the_report_keeps_the_rest(dc_fits, tmp_path, monkeypatch):
    import crater_infer.workflows.report as report

    monkeypatch.setenv(report.BESIDE, "1")
    monkeypatch.setattr(report, "cores", lambda: 2)
    fits, _ = dc_fits
    broken = {}
    for name, f in fits.items():  # no campaigns replicated from the priors: that check fails
        tree = f.datatree.copy()
        del tree["prior_predictive"]
        broken[name] = dataclasses.replace(f, datatree=tree)
    said = []
    out = write_report(fits=broken, out=tmp_path / "r.html", say=said.append)
    page = out.read_text()
    assert any(line.startswith("figure prior-predictive could not be drawn") for line in said)
    assert "(prior-predictive) could not be drawn" in page
    assert page.count("<img") >= 8  # every other figure


@pytest.mark.slow
def test_a_drawing_process_that_dies_leaves_its_figures_to_the_report(dc_fits):
    fits, result = dc_fits
    best = fits[result.best]
    said = []
    with fs.FigureStream(_drawn_or_why, said.append, _standing) as stream:
        stream._process.kill()
        stream._process.join()
        for name, f in fits.items():
            stream.fitted(name, f, ["collapse"])
        got = stream.finish(result, best, ["collapse", "pareto-k"])
    assert set(got) == {"collapse", "pareto-k"} and not stream.beside
    assert all(isinstance(v, tuple) for v in got.values())
    assert any("drawing process stopped" in line for line in said)


@pytest.mark.slow
def test_ctrl_c_stops_the_report_and_its_drawing_process(dc_fits, tmp_path, monkeypatch):
    import crater_infer.workflows.report as report
    from crater_infer.base import interrupts

    fits, _ = dc_fits
    real, streams = report.compare, []

    def compare(*a, **k):  # Ctrl-C while the laws are compared (a callback swallowed it)
        interrupts.ask()
        return real(*a, **k)

    class Kept(fs.FigureStream):
        def __enter__(self):
            streams.append(self)
            return super().__enter__()

    monkeypatch.setattr(report, "compare", compare)
    monkeypatch.setattr(report, "FigureStream", Kept)
    monkeypatch.setattr(report, "cores", lambda: 2)
    monkeypatch.setenv(report.BESIDE, "1")
    out = tmp_path / "r.html"
    try:
        with pytest.raises(KeyboardInterrupt):
            write_report(fits=fits, out=out, say=lambda line: None)
    finally:
        interrupts.clear()
    assert not out.exists()
    assert streams and not streams[0]._process.is_alive()
