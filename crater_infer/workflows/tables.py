"""Tables for a paper: the fitted constants and the comparison, as CSV and LaTeX.

``constants.csv`` holds, per law and constant, the posterior median and the central 94%
interval, with the seed paper's value and stated uncertainty (``paper_err``) where it gives
one (its shared constants for every law, C and beta for sh alone: another law's C is another
constant). ``comparison.csv``
holds the comparison's ranking (elpd_loo, its difference and standard error, the
stacking weight, the log evidence). Each has a LaTeX twin (``booktabs``), its numbers
rounded to the precision their uncertainty carries; ``constants.tex`` holds one table per
law, its constants and then its scatters (standard deviations on the log scale, written
sigma(ln D_c)), the paper's values as the paper writes them (1.74 +- 0.15, 0.20).
"""

import io
import math
import re
from pathlib import Path

import numpy as np

from .. import physics as ph

LEVEL = 0.94
CONSTANT_COLUMNS = ("model", "parameter", "median", "low", "high", "paper", "paper_err")
COMPARISON_COLUMNS = (
    "model",
    "elpd_loo",
    "se",
    "elpd_diff",
    "dse",
    "weight",
    "log_evidence",
    "log_evidence_err",
)


def paper_value(law: str, name: str) -> float | None:
    """The seed paper's value of ``name`` in a fit of ``law``, where it gives one."""
    if name in ph.SHARED_CONSTANTS or (law == "sh" and name in ph.PAPER_CONSTANTS):
        return ph.PAPER_CONSTANTS[name]
    return None


def paper_error(law: str, name: str) -> float | None:
    """The uncertainty the seed paper states for ``name`` in a fit of ``law``, if any."""
    if paper_value(law, name) is None or name not in ph.PAPER_AS_WRITTEN:
        return None
    err = ph.PAPER_AS_WRITTEN[name][1]
    return None if err is None else float(err)


def constants(fits: dict) -> list[dict]:
    """One row per law and constant: the posterior median and central 94% interval."""
    rows = []
    q = ((1 - LEVEL) / 2, 0.5, (1 + LEVEL) / 2)
    for law, f in fits.items():
        post = f.datatree["posterior"]
        for name in f.spec.parameter_names():
            if name not in post:
                continue  # fixed by its prior
            low, median, high = np.quantile(np.asarray(post[name].values).ravel(), q)
            rows.append(
                {
                    "model": law,
                    "parameter": name,
                    "median": float(median),
                    "low": float(low),
                    "high": float(high),
                    "paper": paper_value(law, name),
                    "paper_err": paper_error(law, name),
                }
            )
    return rows


def comparison(result) -> list[dict]:
    """The comparison's ranking, one row per law."""
    return [{k: getattr(m, k) for k in COMPARISON_COLUMNS} for m in result.models]


def digits(low: float, high: float) -> int:
    """Decimals that show an interval's half-width to two significant figures."""
    half = abs(high - low) / 2
    if not (math.isfinite(half) and half > 0):
        return 4
    return max(0, 1 - math.floor(math.log10(half)))


def _cell(value) -> str:
    """A CSV cell: a number to 6 figures (never "-0"), else the text as written."""
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value + 0.0:.6g}"  # + 0.0: -0.0 reads 0
    return str(value)


def _csv(rows, columns) -> str:
    """The rows as CSV, every cell quoted where it needs to be (a law's name may hold a
    comma or a quote)."""
    import csv

    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) for c in columns])
    return out.getvalue()


_TEX_SPECIALS = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}


def _tex(text: str) -> str:
    """``text`` as LaTeX prints it: every one of TeX's special characters escaped."""
    return "".join(_TEX_SPECIALS.get(ch, ch) for ch in str(text))


GREEK = ("alpha", "beta", "gamma", "phi", "sigma", "tau", "kappa", "nu")


def _symbol(name: str) -> str:
    """A constant's name in LaTeX: beta as $\\beta$, sigma_Dc as $\\sigma_{\\mathrm{Dc}}$."""
    head, _, tail = name.partition("_")
    if not tail and (numbered := re.fullmatch(r"([A-Za-z]+)(\d+)", name)):  # C1 as $C_1$
        return f"${numbered[1]}_{numbered[2]}$"
    head = f"\\{head}" if head in GREEK else head
    return f"${head}_{{\\mathrm{{{_tex(tail)}}}}}$" if tail else f"${head}$"


def _tabular(columns: str, head: str, rows: list) -> str:
    """A booktabs tabular: its column spec, header line and body lines (each ending ``\\``)."""
    lines = [rf"\begin{{tabular}}{{{columns}}}", r"\toprule", head + r" \\", r"\midrule"]
    return "\n".join(
        [*lines, *(row + r" \\" for row in rows), r"\bottomrule", r"\end{tabular}", ""]
    )


OBSERVABLE_SYMBOLS = {"Dc": "D_c", "dc": "d_c", "Dg": "D_g", "Estar": "E^*"}


def _is_scatter(name: str) -> bool:
    return name.startswith(("sigma_", "tau_"))


def _scatter_symbol(name: str) -> str:
    r"""A scatter on the log scale as the guide writes it: sigma_Dc as $\sigma(\ln D_c)$,
    tau_session as $\tau_{\mathrm{session}}$ (the spread of the log prefactor by session)."""
    if name.startswith("sigma_"):
        obs = name[len("sigma_") :]
        return f"$\\sigma(\\ln {OBSERVABLE_SYMBOLS.get(obs, f'\\mathrm{{{_tex(obs)}}}')})$"
    return _symbol(name)


def _paper_cell(law: str, name: str) -> str:
    """The seed paper's value as it writes it (digits and uncertainty), for its own law."""
    if paper_value(law, name) is None or name not in ph.PAPER_AS_WRITTEN:
        return ""
    value, err = ph.PAPER_AS_WRITTEN[name]
    return f"${value} \\pm {err}$" if err else f"${value}$"


def constants_tex(rows) -> str:
    """One booktabs table per law: its constants, then its scatters (standard deviations
    on the log scale) as a group; median and central 94% interval rounded to the
    interval's precision; the seed paper's value as it writes it."""
    tables = []
    for law in dict.fromkeys(r["model"] for r in rows):
        mine = [r for r in rows if r["model"] == law]
        body = []
        for group in (False, True):
            part = [r for r in mine if _is_scatter(r["parameter"]) == group]
            if group and part:
                body.append(r"\midrule")
                body.append(r"\multicolumn{4}{l}{\emph{scatter, on the log scale}} \\")
            for r in part:
                d = digits(r["low"], r["high"])
                name = (_scatter_symbol if group else _symbol)(r["parameter"])
                paper = _paper_cell(law, r["parameter"])
                body.append(
                    f"{name} & {r['median']:.{d}f} & "
                    f"[{r['low']:.{d}f}, {r['high']:.{d}f}] & {paper} \\\\"
                )
        head = r"constant & median & central 94\% interval & Zhao et al. 2015"
        lines = [
            f"% the {_tex(law)} law",
            r"\begin{tabular}{lrrr}",
            r"\toprule",
            rf"\multicolumn{{4}}{{l}}{{law: {_tex(law)}}} \\",
            r"\midrule",
            head + r" \\",
            r"\midrule",
            *body,
            r"\bottomrule",
            r"\end{tabular}",
        ]
        tables.append("\n".join(lines))
    return "\n\n\\medskip\n\n".join(tables) + "\n"


def _pm(value, err, d=1) -> str:
    r"""``value $\pm$ err`` to ``d`` decimals ("--" where there is no value)."""
    if value is None or not math.isfinite(value):
        return "--"
    shown = f"{round(value, d) + 0.0:.{d}f}"
    return shown if err is None or not math.isfinite(err) else f"{shown} $\\pm$ {err:.{d}f}"


def comparison_tex(rows) -> str:
    body = [
        f"{_tex(r['model'])} & {_pm(r['elpd_loo'], r['se'])} & {_pm(r['elpd_diff'], r['dse'])} "
        f"& {'--' if r['weight'] is None else format(r['weight'], '.2f')} & "
        f"{_pm(r['log_evidence'], r['log_evidence_err'])}"
        for r in rows
    ]
    head = r"law & $\mathrm{elpd_{loo}}$ & $\Delta\,\mathrm{elpd}$ & weight & $\ln Z$"
    return _tabular("lrrrr", head, body)


def write_tables(folder, fits: dict, result, *, force=False, inputs=()) -> Path:
    """Write constants.csv, constants.tex, comparison.csv and comparison.tex into
    ``folder``, atomically (a folder crater-infer wrote is replaced only with ``force``)."""
    from ..base.atomic import write_result

    found = constants(fits)
    ranked = comparison(result)

    def write(tmp):
        tmp = Path(tmp)
        (tmp / "constants.csv").write_text(_csv(found, CONSTANT_COLUMNS), encoding="utf-8")
        (tmp / "constants.tex").write_text(constants_tex(found), encoding="utf-8")
        (tmp / "comparison.csv").write_text(_csv(ranked, COMPARISON_COLUMNS), encoding="utf-8")
        (tmp / "comparison.tex").write_text(comparison_tex(ranked), encoding="utf-8")

    return write_result(folder, write, force=force, directory=True, inputs=inputs)
