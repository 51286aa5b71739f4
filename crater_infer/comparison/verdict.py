"""The verdict in words: a clear winner, or data that cannot tell the laws apart."""

import math
import re

from ..base.options import option
from ..inference.findings import DISAGREEMENTS, Finding, Kind

DECISIVE_ELPD = 4.0  # an elpd difference below 4 nats is small whatever its se
DECISIVE_SE = 2.0  # and a clear one exceeds its standard error twice


def _bayes_factor(lbf) -> str:
    """The Bayes factor in words, saying how it was estimated and how sure it is."""
    if lbf.method == "laplace":
        return (
            f"log Bayes factor {lbf.log_bf:.1f} by the Laplace approximation (no error "
            "estimate; exact only where the posteriors are Gaussian)"
        )
    if not lbf.reliable:
        return (
            f"log Bayes factor {lbf.log_bf:.1f}, not reliable (the bridge-sampling "
            "estimates on disjoint chains disagree, or with the Laplace one)"
        )
    return f"log Bayes factor {lbf.log_bf:.1f} ± {lbf.err:.2g}"


ADD_A_LAW = (
    "add a law that describes them (crater_infer.register_law; notebooks/04-add-your-own-law)"
)


def how_it_misfits(finding: Finding) -> str:
    """``the residuals of Dc trend with the viscosity (Spearman -0.86, p = 1e-27)``, or
    ``impacts.csv, row 7: Dc 112 mm where the sh law expects 8.85 mm (...), 10.0 sd away``:
    a misfit's sentence up to its advice."""
    text = finding.text.removeprefix("misfit: ")
    if finding.kind is Kind.WILD_VALUE:
        return text.split(": a typo", 1)[0]
    found = re.match(r".*?p = [^)]*\)", text)
    return found.group(0) if found else text


E_STAR_PART = ("morphology", "Estar")
OWNERS = {  # the observables that inform a constant beyond the law's own (shared by all)
    "alpha": ("dc",),
    "C1": ("Dg",),
    "C2": ("Dg",),
    "A": E_STAR_PART,
    "phi_c": E_STAR_PART,
}


def conflict_observables(finding: Finding) -> tuple[str, tuple[str, ...] | None]:
    """(constant, its observables) of a prior check saying the prior and the data
    disagree (a conflict, a posterior piled against a bound, sensitivity to both)."""
    name = finding.parameter
    if finding.kind not in DISAGREEMENTS or not name:
        return "", None
    if name.startswith("sigma_"):
        block = name.removeprefix("sigma_")
        return name, E_STAR_PART if block == "Estar" else (block,)
    return name, OWNERS.get(name)


def troubles(models, observables) -> tuple[dict, list]:
    """Per observable, what is wrong with it under the laws compared: (observable -> the
    words, the observables free of trouble). An observable misfits where every law's
    residuals trend (not only through values it cannot explain); a conflict is a constant
    of that observable whose prior and data disagree in every law's fit. (The rows every
    law leaves unexplained, a typo most likely, are said before the verdict.)"""
    said = {}
    for b in observables:
        misfit = all(any(f.observable == b for f in law_misfits(m)) for m in models)
        found = [
            {
                n
                for w in m.prior_checks
                for n, owners in [conflict_observables(w)]
                if owners and b in owners
            }
            for m in models
        ]
        conflicts = sorted(set.intersection(*found))
        words = (["every law misfits it"] if misfit else []) + (
            [f"under every law the prior and the data disagree on {', '.join(conflicts)}"]
            if conflicts
            else []
        )
        if words:
            said[b] = " and ".join(words)
    return said, [b for b in observables if b not in said]


def _troubles_sentence(models, observables) -> str:
    said, sound = troubles(models, observables)
    if not said:
        return ""
    alike: dict[str, list] = {}  # observables with the same trouble said together
    for b, words in said.items():
        alike.setdefault(words, []).append(b)
    text = " Where the laws do not hold: " + "; ".join(
        f"{', '.join(bs)}: {words}" for words, bs in alike.items()
    )
    if sound:
        text += (
            f". Compare on the observables that fit too ({option('observables', ','.join(sound))})"
        )
    return text + "."


def verdict(models, bf, observables, robust=False):
    """The verdict in words on ``models`` (ranked rows of sound fits).

    Where the best law misfits (its residuals trend with an input), the verdict says it is
    the best of those compared, that it misfits and how, never that it is a clear winner;
    where every law misfits, it says so first. It then names, per observable, where every
    law misfits or the prior and the data disagree, and gives the comparison on the
    observables free of both. ``robust``: the fits are by the Student-t likelihood (the
    rows every law leaves unexplained then pull the constants little).
    """
    if not models:
        return "no fit passed its diagnostics; there is nothing to judge."
    text = _verdict(models, bf, observables) + _troubles_sentence(models, observables)
    wild = _unexplained_everywhere(models)
    if wild and robust:
        text = (
            f"every law leaves {wild} unexplained (a typo?); the Student-t likelihood of "
            f"these fits lets it pull the constants little: correct it all the same. {text}"
        )
    elif wild:  # a typo reads as a misfit of every law: said first
        text = (
            f"every law leaves {wild} unexplained (a typo?): correct it, or compare with "
            f"{option('likelihood', 'student')}, before reading the rest: {text}"
        )
    return text


def law_misfits(model) -> list[Finding]:
    """The misfits that speak of the law: its residuals' trends, not the values it cannot
    explain (a typo, most often) nor the trends those can make."""
    return [f for f in model.misfits if f.kind is Kind.TREND]


def _unexplained_everywhere(models) -> str:
    """The rows every law leaves unexplained, as "row 19 (Dc)", or ""."""
    found = [
        {(f.row, f.observable) for f in m.misfits if f.kind is Kind.WILD_VALUE} for m in models
    ]
    common = sorted(set.intersection(*found), key=lambda r: r[0]) if found else []
    return ", ".join(f"row {r} ({b})" for r, b in common)


def _verdict(models, bf, observables):
    best = models[0]
    if law_misfits(best):
        misfits = law_misfits(best)
        text = (
            f"{best.model} is the best of the laws compared on {', '.join(observables)}, "
            f"but it misfits: {how_it_misfits(misfits[0])}"
        )
        more = len(misfits) - 1
        text += f" (and {more} more trend{'s' if more > 1 else ''})" if more > 0 else ""
        if all(law_misfits(m) for m in models):
            text = f"every law compared misfits these data; {text}"
        return f"{text}. Its lead says which law is least wrong, not that it is right: {ADD_A_LAW}."
    return _ranked(models, bf, observables)


def _ranked(models, bf, observables):
    best, others = models[0], models[1:]
    if not others:
        return f"only {best.model} was fitted soundly; nothing to compare."
    runner = others[0]
    diff, dse = -runner.elpd_diff, runner.dse
    lbf = bf.get(f"{best.model}/{runner.model}")
    if diff < DECISIVE_ELPD or diff < DECISIVE_SE * dse:
        close = [
            m.model
            for m in others
            if -m.elpd_diff < DECISIVE_ELPD or -m.elpd_diff < DECISIVE_SE * m.dse
        ]
        text = (
            f"these data cannot tell {', '.join([best.model, *close])} apart: "
            f"{best.model} leads {runner.model} by {diff:.1f} ± {dse:.1f} nats of "
            f"elpd_loo, within the margin needed for a verdict"
        )
        if lbf is not None and math.isfinite(lbf.log_bf):
            text += f" ({_bayes_factor(lbf)})"
        return text + "."
    text = (
        f"{best.model} is the clear winner on {', '.join(observables)}: ahead of "
        f"{runner.model} by {diff:.1f} ± {dse:.1f} nats of elpd_loo "
        f"({diff / dse if dse > 0 else float('inf'):.1f} se), stacking weight "
        f"{best.weight:.2f}"
    )
    if lbf is not None and math.isfinite(lbf.log_bf):
        text += f"; {_bayes_factor(lbf)}"
    return text + "."
