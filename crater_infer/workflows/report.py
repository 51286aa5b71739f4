"""A model-selection report: one self-contained HTML file (figures embedded).

:func:`write_report` fits each model to a campaign (or takes saved fits), compares them, draws
the figures the campaign supports (no depth section without depths, no E* section without
labels or measured E*) and writes the campaign's summary, each model's constants and
diagnostics, the predictive checks, the comparison table and verdict, the warnings, the
priors, the seed, the version and how long each part took.
"""

import html
import json
import math
import time
from pathlib import Path

from .. import physics as ph
from .. import plots
from .._version import __version__
from ..comparison import compare
from ..inference import fit as fit_model
from ..inference.diagnostics import SENSITIVITY
from ..io import check_writable, write_result
from . import pages

DEFAULT_MODELS = ph.laws.REPORTED


def _g(value, digits=4):
    if value is None:
        return "-"
    if isinstance(value, float):
        if not math.isfinite(value):  # no estimate (a Laplace evidence has no error)
            return "-"
        return "0" if value == 0 else f"{value:.{digits}g}"  # never "-0"
    return str(value)


def sections_for(blocks) -> list[str]:
    """The figure sections a fit on these observation blocks supports, in order."""
    out = ["crater diameter"] if "Dc" in blocks else []
    if "dc" in blocks and "Dc" in blocks:  # Fig. 4 draws d_c against the measured D_c
        out.append("depth")
    if "Dg" in blocks:
        out.append("residue")
    if "morphology" in blocks or "Estar" in blocks:
        out.append("E*")
    if "Dc" in blocks:
        out.append("prediction")
    return out


def write_report(
    campaign=None,
    models=DEFAULT_MODELS,
    *,
    fits=None,
    out="report.html",
    figures=None,
    force=False,
    say=print,
    **sampling,
) -> Path:
    """Write the report of ``models`` on ``campaign`` (or of saved ``fits``) to ``out``.

    ``figures`` names a folder to write every figure into as a PNG as well (one file per
    figure, named as in the report); ``sampling`` goes to :func:`crater_infer.fit`
    (method, chains, draws, warmup, seed...); ``say`` receives a progress line for each
    step. Returns the path written.
    """
    given = (fits.values() if isinstance(fits, dict) else fits) or []
    inputs = [campaign, *(getattr(f, "path", None) for f in given)]
    check_writable(out, force, inputs=inputs)
    if figures is not None:
        check_writable(figures, force, directory=True, inputs=inputs)
    times = {}
    t0 = time.perf_counter()
    if fits is None:
        fits = {}
        for m in models:
            say(f"fitting {m} ...")
            t = time.perf_counter()
            fits[m] = fit_model(campaign, m, **sampling)
            times[f"fit {m}"] = time.perf_counter() - t
    elif not isinstance(fits, dict):
        fits = {f.spec.law: f for f in fits}
    say("comparing (PSIS-LOO with exact refits, bridge-sampling evidence) ...")
    t = time.perf_counter()
    result = compare(fits, criteria=("loo", "evidence"), seed=sampling.get("seed", 0))
    times["compare"] = time.perf_counter() - t
    best = fits[result.best] if result.best in fits else next(iter(fits.values()))
    say(f"drawing the figures of {best.spec.law} ...")
    t = time.perf_counter()
    drawn = _draw(result, best)
    times["figures"] = time.perf_counter() - t
    images = {
        name: "".join(pages.img(png) for slug, png in drawn.items() if SECTION[slug] == name)
        for name in set(SECTION.values())
    }
    misfit = any(m.get("misfits") for m in result.models[:1])
    top = f"<p class='verdict{' misfit' if misfit else ''}'>{html.escape(result.verdict)}</p>"
    parts = [top, _header(best, fits), _comparison_section(result, images["comparison"])]
    for name in sections_for(best.spec.blocks):
        parts.append(f'<section id="{name}"><h2>{html.escape(name)}</h2>{images[name]}</section>')
    parts.append(
        f"<section id='checks'><h2>Checks of {best.spec.law}</h2>{images['checks']}</section>"
    )
    parts.append(_models_section(fits))
    times["total"] = time.perf_counter() - t0
    parts.append(_provenance(best, fits, times))
    page = _page(best, "".join(parts))
    if figures is not None:

        def write_figures(tmp):
            for slug, png in drawn.items():
                (Path(tmp) / f"{slug}.png").write_bytes(png)

        write_result(figures, write_figures, force=force, directory=True, inputs=inputs)
        say(f"wrote {len(drawn)} figures into {figures}")
    write_result(
        out, lambda tmp: Path(tmp).write_text(page, encoding="utf-8"), force=force, inputs=inputs
    )
    say(f"wrote {out} ({times['total']:.0f} s)")
    return Path(out)


# every figure of the report: its file name, the function drawing it, its section, and the
# observables it needs one of (None: any fit)
SIZES = "continuous"  # any block with a log-normal likelihood (the sizes, E*, a user's)
FIGURES = (
    ("comparison", lambda r, f: plots.comparison(r), "comparison", None),
    ("elpd-by-group", lambda r, f: plots.elpd_by_group(r), "comparison", None),
    ("crater-diameter", lambda r, f: plots.crater_diameter(f), "crater diameter", ("Dc",)),
    ("collapse", lambda r, f: plots.collapse(f), "crater diameter", ("Dc",)),
    ("depth", lambda r, f: plots.depth(f), "depth", ("dc",)),
    ("residue", lambda r, f: plots.residue(f), "residue", ("Dg",)),
    ("phase-diagram", lambda r, f: plots.phase_diagram(f), "E*", ("morphology", "Estar")),
    ("posterior-predictive", lambda r, f: plots.predictive(f), "checks", SIZES),
    (
        "prior-predictive",
        lambda r, f: plots.predictive(f, "prior_predictive"),
        "checks",
        SIZES,
    ),
    ("morphology", lambda r, f: plots.morphology_check(f), "checks", ("morphology",)),
    ("loo-pit", lambda r, f: plots.loo_pit(f), "checks", SIZES),
    ("pareto-k", lambda r, f: plots.pareto_k(f), "checks", None),
    ("residuals", lambda r, f: plots.residuals(f), "checks", "sizes"),
    ("pair", lambda r, f: plots.pair(f), "checks", None),
    ("sensitivity", lambda r, f: plots.sensitivity(f), "checks", None),
    (
        "prediction",
        lambda r, f: plots.prediction(r.fits, weights=_weights(r)),
        "prediction",
        ("Dc",),
    ),
)
SECTION = {slug: section for slug, _, section, _ in FIGURES}


def _weights(result) -> dict:
    """The comparison's stacking weights (with its exact refits), by model."""
    return {m["model"]: m["weight"] for m in result.models if m.get("weight") is not None}


def _draw(result, best) -> dict:
    """PNG bytes of every figure the comparison and the best fit support, by file name."""
    sections = {"comparison", "checks", *sections_for(best.spec.blocks)}
    out = {}
    for slug, draw, section, needs in FIGURES:
        if isinstance(needs, str):  # the fit's continuous blocks (or sizes), if any
            pick = (
                plots.common.continuous_blocks
                if needs == "continuous"
                else plots.common.size_blocks
            )
            needs = pick(best)
            if not needs:
                continue
        if section not in sections or (needs and not set(needs) & set(best.spec.blocks)):
            continue
        if slug == "elpd-by-group" and len(result.models) < 2:
            continue
        if slug == "sensitivity" and "log_prior" not in best.datatree.children:
            continue  # a fit saved before the log prior was recorded
        out[slug] = pages.png(draw(result, best))
    return out


def _header(best, fits) -> str:
    a = best.attrs
    const = best.datatree["constant_data"]
    liquids = sorted(set(const["impact_liquid"].values.astype(str)))
    beds = sorted(set(const["impact_grain"].values.astype(str)))
    synthetic = (
        "<p class='warn'>A synthetic campaign (simulated), not measurements.</p>"
        if a.get("campaign_synthetic")
        else ""
    )
    rows = [
        ("campaign", a.get("campaign_title") or a.get("campaign_path", "")),
        ("source", a.get("campaign_source", "")),
        ("impacts", a.get("campaign_n_impacts", "")),
        ("observables", ", ".join(best.spec.blocks)),
        ("liquids", ", ".join(liquids)),
        ("beds", ", ".join(beds)),
        ("models", ", ".join(fits)),
    ]
    return f"<section id='campaign'><h2>Campaign</h2>{synthetic}{pages.table(None, rows)}</section>"


def _comparison_section(result, images) -> str:
    rows = [
        (
            m["model"],
            _g(m.get("elpd_loo"), 6),
            _g(m.get("se"), 3),
            _g(m.get("elpd_diff"), 4),
            _g(m.get("dse"), 3),
            _g(m.get("weight"), 2),
            _g(m.get("log_evidence"), 6),
            _g(m.get("log_evidence_err"), 2),
            "yes" if m.get("fit_ok", True) else "no",
        )
        for m in result.models
    ]
    table = pages.table(
        ("model", "elpd_loo", "se", "diff", "dse", "weight", "log Z", "err", "fit sound"), rows
    )
    bf = "".join(
        f"<li>{html.escape(k)}: log Bayes factor {_g(v.get('log_bf'))} ± {_g(v.get('err'), 2)}</li>"
        for k, v in (result.bayes_factors or {}).items()
    )
    warns = "".join(f"<li>{html.escape(w)}</li>" for w in result.notes or [])
    return (
        "<section id='comparison'><h2>Which law do the data support?</h2>"
        f"{table}{images}"
        + (f"<h3>Bayes factors</h3><ul>{bf}</ul>" if bf else "")
        + (f"<h3>Notes</h3><ul>{warns}</ul>" if warns else "")
        + "</section>"
    )


def _models_section(fits) -> str:
    out = ["<section id='models'><h2>Constants and diagnostics</h2>"]
    for name, f in fits.items():
        rows = [
            (
                p,
                _g(v["mean"]),
                _g(v["sd"], 3),
                _g(v.get("hdi_low")),
                _g(v.get("hdi_high")),
                _g(v.get("r_hat")),
                _g(v.get("ess_bulk"), 4),
            )
            for p, v in f.parameters.items()
        ]
        d = f.diagnostics
        status = "all clear" if d["ok"] else "failed: " + "; ".join(d.get("failures", []))
        warns = "".join(f"<li>{html.escape(w)}</li>" for w in d.get("warnings", []))
        priors = pages.table(
            ("parameter", "prior"),
            [
                (k, json.dumps({a: b for a, b in v.items() if a != "reason"}))
                for k, v in f.priors.items()
            ],
        )
        found = d.get("sensitivity") or {}
        sens = pages.table(
            ("parameter", "to the prior", "to the likelihood", "diagnosis"),
            [
                (k, _g(v["prior"], 3), _g(v["likelihood"], 3), v["diagnosis"])
                for k, v in found.items()
            ],
        )
        out.append(
            f"<h3>{html.escape(name)} ({f.method})</h3>"
            + pages.table(("parameter", "mean", "sd", "hdi 3%", "hdi 97%", "r_hat", "ess"), rows)
            + f"<p>diagnostics: {html.escape(status)}; divergences {d.get('divergences', 0)},"
            f" max r_hat {_g(d.get('max_r_hat'))}</p>"
            + (f"<ul>{warns}</ul>" if warns else "")
            + f"<details><summary>priors</summary>{priors}</details>"
            + (
                "<details><summary>power-scaling sensitivity (Kallioinen et al. 2024; "
                f"threshold {SENSITIVITY})</summary>{sens}</details>"
                if found
                else ""
            )
        )
    out.append("</section>")
    return "".join(out)


def _provenance(best, fits, times) -> str:
    rows = [(k, f"{v:.1f} s") for k, v in times.items()]
    a = best.attrs
    info = [
        ("crater_infer", __version__),
        ("method", a.get("method")),
        ("seed", a.get("seed")),
        ("chains x draws (warmup)", f"{a.get('chains')} x {a.get('draws')} ({a.get('warmup')})"),
    ]
    return (
        "<section id='provenance'><h2>Provenance and run time</h2>"
        + pages.table(None, info)
        + pages.table(("step", "wall time"), rows)
        + "</section>"
    )


def _page(best, body) -> str:
    title = best.attrs.get("campaign_title") or "campaign"
    return pages.page(f"crater_infer report: {title}", body, f"Model-selection report: {title}")
