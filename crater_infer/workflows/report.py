"""A model-selection report: one self-contained HTML file (figures embedded).

:func:`write_report` fits each model to a campaign (or takes saved fits), compares them, draws
the figures the campaign supports (no depth section without depths, no E* section without
labels or measured E*) and writes the campaign's summary, each model's constants and
diagnostics, the predictive checks, the comparison table and verdict, the warnings, the
priors, the seed, the version and how long each part took.
"""

import datetime
import functools
import html
import math
import os
import platform
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import physics as ph
from .. import plots
from .._version import __version__
from ..base.atomic import check_writable, write_result
from ..base.numbers import decimals_for, number
from ..base.options import REPORTED, model_of, option, sampling_of
from ..campaign.load import load_campaigns
from ..comparison import compare
from ..comparison.compare import named_fits
from ..errors import InputError
from ..inference import fit as fit_model
from ..inference.diagnostics import SENSITIVITY
from ..inference.findings import texts
from ..inference.fit import compile_ahead
from . import html_pages as pages
from .figure_stream import DrawnHere, FigureStream, cores

DEFAULT_MODELS = REPORTED
BESIDE = "CRATER_INFER_FIGURES_BESIDE"
"""Set to 0, the report draws its figures in its own process after the comparison (one
process fewer: where cores are shared, or a suite of many small reports)."""


def _f(value, decimals):
    """A number to fixed ``decimals`` ("-" where there is none)."""
    return number(value, f".{decimals}f")


def _prior_text(prior: dict) -> str:
    """A prior as a reader writes it: lognormal(loc 0.5878, scale 0.5), uniform(0.1429, 0.25)."""
    dist = prior.get("dist", "?")
    if dist == "fixed":
        return f"fixed at {prior['value']:.4g}"
    if dist == "uniform":
        return f"uniform({prior['low']:.4g}, {prior['high']:.4g})"
    params = ", ".join(
        f"{k} {v:.4g}" if isinstance(v, (int, float)) else f"{k} {v}"
        for k, v in prior.items()
        if k not in ("dist", "reason")
    )
    return f"{dist}({params})"


def _g(value, digits=4):
    """A number to ``digits`` significant figures ("-" where there is none); text as it is."""
    return value if isinstance(value, str) else number(value, f".{digits}g")


_SECTION_ORDER = ("comparison", "crater diameter", "depth", "residue", "E*", "prediction", "checks")


def sections_for(observables) -> list[str]:
    """The figure sections a fit on these observation blocks supports, in order."""
    out = ["crater diameter"] if "Dc" in observables else []
    if "dc" in observables and "Dc" in observables:  # Fig. 4 draws d_c against the measured D_c
        out.append("depth")
    if "Dg" in observables:
        out.append("residue")
    if "morphology" in observables or "Estar" in observables:
        out.append("E*")
    if "Dc" in observables:
        out.append("prediction")
    return out


def write_report(
    campaign=None,
    models=DEFAULT_MODELS,
    *,
    fits=None,
    comparison=None,
    out="report.html",
    figures=None,
    tables=None,
    force=False,
    say=print,
    sampling=None,
    **options,
) -> Path:
    """Write the report of ``models`` (laws' names or
    :class:`~crater_infer.base.options.Model` records) on ``campaign`` (or of saved
    ``fits``, or of a ``comparison`` already made of them) to ``out``.

    ``figures`` names a folder to write every figure into as well, as PNG (150 dpi) and
    SVG (one pair of files per figure, named as in the report); ``tables`` a folder for
    the constants' table and the comparison as CSV and LaTeX
    (:mod:`crater_infer.workflows.tables`); ``sampling`` (a
    :class:`~crater_infer.base.options.Sampling` record, or its fields as keyword
    ``options``: method, chains, draws, warmup, seed...) is every fit's, its seed the
    comparison's; ``say`` receives a progress line for each step. Returns the path
    written.
    """
    if comparison is not None and fits is None:  # its fits, and the comparison not made again
        fits = comparison.fits
    given = (fits.values() if isinstance(fits, dict) else fits) or []
    inputs = [campaign, *(getattr(f, "path", None) for f in given)]
    check_writable(out, force, inputs=inputs, kind="report")
    outputs = {"out": out, "figures": figures, "tables": tables}
    given_out = [(k, Path(v).resolve()) for k, v in outputs.items() if v is not None]
    for i, (name, path) in enumerate(given_out):
        for other, there in given_out[:i]:
            if path == there:
                raise InputError(
                    f"{option(other, outputs[other])} and {option(name, outputs[name])} name "
                    "one path; give each output its own"
                )
    for folder in (figures, tables):
        if folder is not None:
            check_writable(folder, force, directory=True, inputs=inputs)
    sampling = sampling_of(sampling, **options)
    times = {}
    t0 = time.perf_counter()
    svg = figures is not None
    made = fits is None  # else the saved fits given
    fits = {} if made else named_fits(fits)
    draw = functools.partial(_drawn_or_why, svg=svg)
    beside = cores() > 1 and os.environ.get(BESIDE, "1") != "0"  # else drawn after
    stream = FigureStream(draw, say, _standing) if beside else DrawnHere(draw, say)
    with stream:
        if made:
            campaign = load_campaigns(campaign)  # read once: compile_ahead and every fit
            records = [model_of(m) for m in models]
            for record in records:  # the later laws compile while the first are fitted
                compile_ahead(campaign, record, sampling=sampling)
            for record in records:
                m = record.law
                say(f"fitting {m} ...")
                t = time.perf_counter()
                fits[m] = fit_model(campaign, record, sampling=sampling)
                times[f"fit {m}"] = time.perf_counter() - t
                stream.fitted(m, fits[m], fit_slugs(fits[m]))
        else:
            for m, f in fits.items():
                stream.fitted(m, f, fit_slugs(f))
        if comparison is None:
            say("comparing (PSIS-LOO with exact refits, bridge-sampling evidence) ...")
            t = time.perf_counter()
            result = compare(fits, criteria=("loo", "evidence"), seed=sampling.seed)
            times["compare"] = time.perf_counter() - t
        else:
            result = comparison
        best = fits[result.best] if result.best in fits else next(iter(fits.values()))
        t = time.perf_counter()
        drawn = stream.finish(result, best, figure_slugs(result, best))
        times["figures"] = stream.drawing_s
        if isinstance(stream, FigureStream):
            times["waiting for the figures"] = time.perf_counter() - t
    for slug, why in [(s, d) for s, d in drawn.items() if isinstance(d, str)]:
        say(f"figure {slug} could not be drawn ({why}); the report is written without it")
    order = [slug for name in _SECTION_ORDER for slug in drawn if SECTION[slug] == name]
    number = {slug: i + 1 for i, slug in enumerate(order)}
    images = {
        name: "".join(
            _figure_html(drawn[slug], number[slug], BY_SLUG[slug])
            for slug in order
            if SECTION[slug] == name
        )
        for name in set(SECTION.values())
    }
    misfit = any(m.misfits for m in result.models[:1])
    top = f"<p class='verdict{' misfit' if misfit else ''}'>{html.escape(result.verdict)}</p>"
    parts = [top, _header(best, fits), _impacts_section(best)]
    parts.append(_comparison_section(result, images["comparison"]))
    for name in sections_for(best.spec.observables):
        slug = html.escape(name)
        parts.append(f'<section id="{slug}"><h2>{slug}</h2>{images[name]}</section>')
    parts.append(
        f"<section id='checks'><h2>Checks of {html.escape(best.spec.law)}</h2>"
        f"{images['checks']}</section>"
    )
    parts.append(_models_section(fits))
    times["total"] = time.perf_counter() - t0
    parts.append(_provenance(best, fits, times))
    page = _page(best, "".join(parts))
    images_drawn = {slug: d for slug, d in drawn.items() if not isinstance(d, str)}
    if figures is not None:

        def write_figures(tmp):
            for slug, (png, svg) in images_drawn.items():
                (Path(tmp) / f"{slug}.png").write_bytes(png)
                (Path(tmp) / f"{slug}.svg").write_bytes(svg)

    # the report and its figures are each kept whatever befalls the other (another run
    # writing the same name meanwhile keeps this run's result under another name)
    said = []
    try:
        write_result(
            out,
            lambda tmp: Path(tmp).write_text(page, encoding="utf-8"),
            force=force,
            inputs=inputs,
            kind="report",
        )
        say(f"wrote {out} ({times['total']:.0f} s)")
    except InputError as err:
        said.append(str(err))
    if figures is not None:
        try:
            write_result(figures, write_figures, force=force, directory=True, inputs=inputs)
            say(
                f"wrote {len(images_drawn)} figures into {figures} (PNG at {pages.DPI} dpi and SVG)"
            )
        except InputError as err:
            said.append(str(err) + ("" if len(said) else f" (the report was written to {out})"))
    if tables is not None:
        from .tables import write_tables

        try:
            write_tables(tables, fits, result, force=force, inputs=inputs)
            say(f"wrote the constants and the comparison into {tables} (CSV and LaTeX)")
        except InputError as err:
            said.append(str(err))
    if said:
        raise InputError("; ".join(said))
    return Path(out)


@dataclass(frozen=True)
class Figure:
    """One figure of the report: its file name, the function drawing it, its section, the
    observables it needs one of (None: any fit; "continuous" or "sizes": the fit's), the
    seed paper's figure it corresponds to, what it shows and what to look for."""

    slug: str
    draw: Callable = field(repr=False)
    section: str
    needs: tuple | str | None
    paper: str
    shows: str
    look: str

    def caption(self, number: int) -> str:
        paper = f" (the paper's {self.paper})" if self.paper else ""
        return f"Figure {number}{paper}. {self.shows} Look for: {self.look}"

    @property
    def of_comparison(self) -> bool:
        """Whether it draws the comparison (drawn once the comparison is done)."""
        return self.slug in ("comparison", "elpd-by-group", "prediction")

    def alt(self, number: int) -> str:
        paper = f", the paper's {self.paper}" if self.paper else ""
        return f"Figure {number}{paper}: {self.shows}"


SIZES = "continuous"  # any block with a log-normal likelihood (the sizes, E*, a user's)
FIGURES = (
    Figure(
        "comparison",
        lambda r, f: plots.comparison(r),
        "comparison",
        None,
        "",
        "Each law's elpd_loo difference to the best law with the standard error of the "
        "difference, and its stacking weight.",
        "a difference several standard errors from zero decides; within about two the data "
        "do not tell the laws apart.",
    ),
    Figure(
        "elpd-by-group",
        lambda r, f: plots.elpd_by_group(r),
        "comparison",
        None,
        "",
        "Each law's elpd difference to the best law per observation of each liquid and bed.",
        "a law that wins on some liquids or beds and loses on others (a law right in one "
        "regime only).",
    ),
    Figure(
        "crater-diameter",
        lambda r, f: plots.crater_diameter(f),
        "crater diameter",
        ("Dc",),
        "Fig. 3A",
        "Crater diameter against impact energy, one panel per liquid (per liquid and bed "
        "where a liquid has many curves), with the fitted law's median and 94% posterior "
        "band for each bed and nominal drop size (drops of sizes within about 15% grouped, "
        "drawn at their median size, ~).",
        "points scattered evenly about their curve at every energy, bed and drop size.",
    ),
    Figure(
        "collapse",
        lambda r, f: plots.collapse(f),
        "crater diameter",
        ("Dc",),
        "Fig. 3B",
        "D_c/D against Π = E/(ρgD⁴) on log-log axes; a Schmidt-Holsapple law is one line of "
        "slope β.",
        "every liquid and bed on the one line; a liquid or bed off it is a dependence the law "
        "misses.",
    ),
    Figure(
        "depth",
        lambda r, f: plots.depth(f),
        "depth",
        ("dc",),
        "Fig. 4",
        "Crater depth against crater diameter with the fitted aspect ratio α and its band.",
        "one ratio for every liquid and bed.",
    ),
    Figure(
        "residue",
        lambda r, f: plots.residue(f),
        "residue",
        ("Dg",),
        "Fig. 5",
        "Residue diameter against impact energy with the marble model's median and 94% band "
        "for each bed and nominal drop size (sizes within about 15% grouped); each curve is solid "
        "below its median E* (|) and dotted above it.",
        "residues following their curve below E*; a residue far off its curve is a marble "
        "the model does not describe.",
    ),
    Figure(
        "phase-diagram",
        lambda r, f: plots.phase_diagram(f),
        "E*",
        ("morphology", "Estar"),
        "Fig. 6",
        "The jamming transition energy E* against drop size with its 94% band, and each "
        "labelled impact: filled below E* (ring, pellet), hollow above (asymmetric, splash).",
        "filled points under their liquid's curve and hollow ones above it.",
    ),
    Figure(
        "posterior-predictive",
        lambda r, f: plots.predictive(f),
        "checks",
        SIZES,
        "",
        "The distribution of each measured size (natural logs of SI values) against "
        "replicated campaigns drawn from the fit.",
        "the campaign's curve (black) among the replicates.",
    ),
    Figure(
        "prior-predictive",
        lambda r, f: plots.predictive(f, "prior_predictive"),
        "checks",
        SIZES,
        "",
        "The same, drawn from the priors alone.",
        "replicates that cover the campaign without being absurdly wide.",
    ),
    Figure(
        "morphology",
        lambda r, f: plots.morphology_check(f),
        "checks",
        ("morphology",),
        "",
        "The fraction of labelled impacts above E*, overall and per bed: the fit's 94% "
        "predictive interval (grey) and the campaign's fraction (black).",
        "each black point inside its grey bar.",
    ),
    Figure(
        "loo-pit",
        lambda r, f: plots.loo_pit(f),
        "checks",
        SIZES,
        "",
        "LOO-PIT Δ-ECDF of each measured size with ArviZ's POT-C uniformity test.",
        "curves near zero and p above 0.01; an S shape is a predictive spread too wide or "
        "too narrow.",
    ),
    Figure(
        "pareto-k",
        lambda r, f: plots.pareto_k(f),
        "checks",
        None,
        "",
        "PSIS-LOO's Pareto k of every observation, with the threshold above which the "
        "comparison refits exactly.",
        "few points above the line; many are observations the fit depends on strongly.",
    ),
    Figure(
        "residuals",
        lambda r, f: plots.residuals(f),
        "checks",
        "sizes",
        "",
        "Each measured size's residual (ln observed minus ln predicted) against every input.",
        "no trend with any input; a trend is a dependence the law misses.",
    ),
    Figure(
        "pair",
        lambda r, f: plots.pair(f),
        "checks",
        None,
        "",
        "Posterior draws of each pair of constants.",
        "ridges: constants the campaign determines only together.",
    ),
    Figure(
        "sensitivity",
        lambda r, f: plots.sensitivity(f),
        "checks",
        None,
        "",
        "Each constant's posterior as the prior (left) or the likelihood (right) is "
        "power-scaled by 0.8 and 1.25.",
        "curves that stay together; curves that part under the prior are constants the "
        "prior sets, not the data.",
    ),
    Figure(
        "prediction",
        lambda r, f: plots.prediction(r.fits, weights=_weights(r)),
        "prediction",
        ("Dc",),
        "",
        "The crater diameter a new impact would leave at the campaign's most measured "
        "liquid, bed and drop size: each law's 94% predictive band and the stacked one.",
        "the campaign's points inside the band; the laws parting where the campaign has no "
        "impacts.",
    ),
)
SECTION = {f.slug: f.section for f in FIGURES}
BY_SLUG = {f.slug: f for f in FIGURES}


def _weights(result) -> dict:
    """The comparison's stacking weights (with its exact refits), by model."""
    return {m.model: m.weight for m in result.models if m.weight is not None}


def fit_slugs(fit) -> list:
    """The figures of a fit that need no comparison, in the report's order."""
    return [f.slug for f in FIGURES if not f.of_comparison and _supports(f, fit)]


def figure_slugs(result, best) -> list:
    """Every figure the comparison and its best fit support, in the report's order."""
    return [
        f.slug
        for f in FIGURES
        if _supports(f, best) and not (f.slug == "elpd-by-group" and len(result.models) < 2)
    ]


def _supports(f, fit) -> bool:
    sections = {"comparison", "checks", *sections_for(fit.spec.observables)}
    needs = f.needs
    if isinstance(needs, str):  # the fit's continuous blocks (or sizes), if any
        pick = (
            plots.style.continuous_observables
            if needs == "continuous"
            else plots.style.size_observables
        )
        needs = pick(fit)
        if not needs:
            return False
    if f.section not in sections or (needs and not set(needs) & set(fit.spec.observables)):
        return False
    # a fit saved before the log prior was recorded has no sensitivity figure
    return f.slug != "sensitivity" or "log_prior" in fit.datatree.children


def draw_one(slug, result, fit, svg=False) -> tuple:
    """(PNG bytes, SVG bytes or None) of one figure of the report."""
    return pages.images(BY_SLUG[slug].draw(result, fit), svg=svg)


def _drawn_or_why(slug, result, fit, svg=False):
    """:func:`draw_one`, or why it could not be drawn (the report keeps the rest)."""
    try:
        return draw_one(slug, result, fit, svg=svg)
    except Exception as err:  # noqa: BLE001  (any figure's failure: said, the rest drawn)
        return f"{type(err).__name__}: {err}"


def _figure_html(drawn, number, figure) -> str:
    if isinstance(drawn, str):
        why = html.escape(f"Figure {number} ({figure.slug}) could not be drawn: {drawn}")
        return f"<p class='warn'>{why}</p>"
    return pages.figure(drawn[0], figure.alt(number), figure.caption(number))


def _standing(fit) -> float:
    """A fit's PSIS-LOO elpd (no refits): the leader whose figures are drawn first."""
    from ..comparison.loo import psis_of

    return float(psis_of(fit)[1].sum())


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
        ("source", a.get("campaign_source", "")),
        ("measured by", a.get("campaign_who", "")),
        ("when", a.get("campaign_when", "")),
        ("notes", a.get("campaign_notes", "")),
        ("impacts", a.get("campaign_n_impacts", "")),
        ("observables", ", ".join(best.spec.observables)),
        ("liquids", ", ".join(liquids)),
        ("beds", ", ".join(beds)),
        ("models", ", ".join(fits)),
    ]
    rows = [(k, v) for k, v in rows if v not in ("", None)]  # campaign.toml's, where given
    return f"<section id='campaign'><h2>Campaign</h2>{synthetic}{pages.table(None, rows)}</section>"


def _below_estar(best):
    """Each impact's posterior probability of lying below its own E* (None where the fit
    did not learn E*: no morphology labels and no measured E*): the law's E* with the
    scatter ``sigma_Estar`` of one impact's about it, as the likelihood of the labels has."""
    from scipy.special import ndtr

    from ..inference.curves import transition_energy

    post = best.datatree["posterior"]
    if not all(n in post for n in ("A", "phi_c")):
        return None
    law = ph.get_law(best.spec.law)
    scatter = ["sigma_Estar"] if "sigma_Estar" in post else []
    draws = plots.posterior_draws(best, [*law.param_names, "A", "phi_c", *scatter], n=100)
    x, _, _ = plots.impacts(best)
    log_ratio = np.log(transition_energy(law, draws, x)) - np.log(x.E)[None, :]
    if not scatter:
        return (log_ratio > 0).mean(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return ndtr(log_ratio / np.asarray(draws["sigma_Estar"])[:, None]).mean(0)


def _impacts_section(best) -> str:
    """Every impact as the package computed it from the campaign's table: the speed U and
    energy E (from the release height with air drag), We, Re, Π and whether it lies below
    E* (the fit's posterior probability)."""
    const = best.datatree["constant_data"]
    x, liquid, grain = plots.impacts(best)
    U = np.asarray(ph.velocity_from_energy(x.E, x.D, x.rho))
    h = np.asarray(const["h"].values) if "h" in const else np.full(x.E.size, np.nan)
    row = np.asarray(const["file_row"].values) if "file_row" in const else np.arange(x.E.size)
    free_fall = x.E / (x.rho * np.pi / 6 * x.D**3 * ph.G * h)  # E / mgh: below 1 with drag
    We = np.asarray(ph.weber(U, x.D, x.rho, x.sigma))
    Re = np.asarray(ph.reynolds(U, x.D, x.rho, x.eta))
    Pi = np.asarray(ph.pi_group(x.E, x.D, x.rho))
    below = _below_estar(best)
    k, e_unit = plots.style.energy_unit(x.E)
    rows = [
        (
            int(row[i]),
            liquid[i],
            grain[i],
            f"{x.D[i] * 1e3:.2f}",
            "-" if not np.isfinite(h[i]) else f"{h[i] * 100:.4g}",
            f"{U[i]:.3g}",
            f"{x.E[i] * k:.4g}",
            "-" if not np.isfinite(free_fall[i]) else f"{free_fall[i]:.3f}",
            f"{We[i]:.3g}",
            f"{Re[i]:.3g}",
            f"{Pi[i]:.3g}",
            "-" if below is None else f"{below[i]:.2f}",
        )
        for i in range(x.E.size)
    ]
    head = (
        "row",
        "liquid",
        "bed",
        "D [mm]",
        "h [cm]",
        "U [m/s]",
        f"E [{e_unit}]",
        "E / mgh",
        "We",
        "Re",
        "Π",
        "P(below E*)",
    )
    return (
        "<section id='impacts'><h2>Impacts as computed</h2><p>The speed U and energy E of "
        "each impact come from its release height with air drag (E / mgh below 1: a fit "
        "with E = mgh gives the high drops more energy than they had, and a smaller β); "
        "We = ρU²D/σ, Re = ρUD/η, Π = E/(ρgD⁴); P(below E*) is the fit's posterior "
        "probability that the impact lies below its own jamming energy (a ring or pellet), "
        "which scatters about the law's by σ_E*. Rows "
        "as the campaign's file numbers them.</p>"
        f"<details><summary>the {x.E.size} impacts</summary>{pages.table(head, rows)}"
        "</details></section>"
    )


def _comparison_section(result, images) -> str:
    rows = [
        (
            m.model,
            _f(m.elpd_loo, 1),
            _f(m.se, 1),
            _f(m.elpd_diff, 1),
            _f(m.dse, 1),
            _f(m.weight, 2),
            _f(m.log_evidence, 1),
            _f(m.log_evidence_err, 2),
            "yes" if m.fit_ok else "no",
        )
        for m in result.models
    ]
    table = pages.table(
        ("model", "elpd_loo", "se", "diff", "dse", "weight", "log Z", "err", "fit sound"), rows
    )

    def err(v):  # a Laplace evidence has no error estimate: said by its method, not "± -"
        return f" ± {_g(v.err, 2)}" if math.isfinite(v.err) else ""

    bf = "".join(
        f"<li>{html.escape(k)}: log Bayes factor {_g(v.log_bf)}{err(v)}"
        f" ({html.escape(str(v.method))})</li>"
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
                _f(v["mean"], decimals_for(v["sd"])),
                _g(v["sd"], 2),
                _f(v.get("eti_low"), decimals_for(v["sd"])),
                _f(v.get("eti_high"), decimals_for(v["sd"])),
                _f(v.get("r_hat"), 3),
                _f(v.get("ess_bulk"), 0),
            )
            for p, v in f.parameters.items()
        ]
        d = f.diagnostics
        said = texts(d.findings)
        if not d.ok:
            status = "failed: " + "; ".join(texts(d.failures))
        elif said:  # never "all clear" above a warning
            status = f"the sampler's checks passed; {len(said)} warning(s) below"
        else:
            status = "every check passed, no warnings"
        warns = "".join(f"<li class='warn'>{html.escape(w)}</li>" for w in said)
        priors = pages.table(
            ("parameter", "prior", "why"),
            [(k, _prior_text(v), v.get("reason", "")) for k, v in f.priors.items()],
        )
        found = d.sensitivity
        sens = pages.table(
            ("parameter", "to the prior", "to the likelihood", "diagnosis"),
            [
                (k, _g(v["prior"], 3), _g(v["likelihood"], 3), v["diagnosis"])
                for k, v in found.items()
            ],
        )
        out.append(
            f"<h3>{html.escape(name)} ({html.escape(str(f.method))})</h3>"
            + pages.table(("parameter", "mean", "sd", "eti 3%", "eti 97%", "r_hat", "ess"), rows)
            + f"<p>diagnostics: {html.escape(status)}; divergences "
            f"{html.escape(str(d.divergences))},"
            f" max r_hat {html.escape(_f(d.max_r_hat, 3))}</p>"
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


def git_commit(folder) -> str:
    """The git commit checked out in the folder (or a folder above it), if any.

    Read from the repository's files (``HEAD``, its ref, ``packed-refs``): running git
    there would run what the repository's configuration names (``core.fsmonitor``, a
    filter), and a campaign folder may come from anyone. Uncommitted changes are not
    looked for, for the same reason.
    """
    folder = Path(folder).resolve()
    for root in (folder, *folder.parents):
        dot = root / ".git"
        if os.path.lexists(dot):
            break
    else:
        return ""
    try:
        gitdir = dot
        if dot.is_file():  # a worktree or submodule: "gitdir: <path>"
            line = _small(dot)
            if not line.startswith("gitdir:"):
                return ""
            gitdir = (root / line[len("gitdir:") :].strip()).resolve()
        common = gitdir
        if (gitdir / "commondir").is_file():
            common = (gitdir / _small(gitdir / "commondir")).resolve()
        head = _small(gitdir / "HEAD")
        if head.startswith("ref:"):
            ref = head[4:].strip()
            if not re.fullmatch(r"refs/[\w./-]+", ref) or ".." in ref:
                return ""
            sha = ""
            for where in (gitdir, common):
                if (where / ref).is_file():
                    sha = _small(where / ref)
                    break
            else:
                packed = common / "packed-refs"
                if packed.is_file():
                    for row in _small(packed, 1 << 20).splitlines():
                        parts = row.split()
                        if len(parts) == 2 and parts[1] == ref:
                            sha = parts[0]
        else:
            sha = head
    except (OSError, UnicodeDecodeError):
        return ""
    return sha[:12] if re.fullmatch(r"[0-9a-f]{40}([0-9a-f]{24})?", sha) else ""


def _small(path: Path, limit: int = 4096) -> str:
    """The first ``limit`` bytes of a regular file as text, stripped."""
    if not path.is_file():
        raise OSError(f"{path} is not a file")
    with open(path, "rb") as fh:
        return fh.read(limit).decode().strip()


def _versions() -> list:
    from importlib.metadata import PackageNotFoundError, version

    out = [("python", platform.python_version())]
    for name in ("jax", "numpyro", "arviz", "arviz-stats", "xarray", "matplotlib"):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            pass
    return out


def _provenance(best, fits, times) -> str:
    rows = [(k, f"{v:.1f} s") for k, v in times.items()]
    a = best.attrs
    source = a.get("campaign_path") or a.get("campaign_source") or ""
    folder = Path(source) if source else None
    folder = folder if folder is None or folder.is_dir() else folder.parent
    facts = [
        ("written", datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")),
        ("crater_infer", __version__),
        ("crater_infer commit", git_commit(Path(__file__).parent)),
        ("campaign commit", git_commit(folder) if folder is not None and folder.is_dir() else ""),
        *_versions(),
        ("method", a.get("method")),
        ("seed", a.get("seed")),
        ("chains x draws (warmup)", f"{a.get('chains')} x {a.get('draws')} ({a.get('warmup')})"),
    ]
    facts = [(k, v) for k, v in facts if v not in ("", None)]
    return (
        "<section id='provenance'><h2>Provenance and run time</h2>"
        + pages.table(None, facts)
        + pages.table(("step", "wall time"), rows)
        + "</section>"
    )


def _page(best, body) -> str:
    title = best.attrs.get("campaign_title") or "campaign"
    return pages.page(f"crater_infer report: {title}", body, "Model-selection report", title)
