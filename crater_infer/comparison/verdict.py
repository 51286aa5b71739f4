"""The verdict in words: a clear winner, or data that cannot tell the laws apart."""

import math

DECISIVE_ELPD = 4.0  # an elpd difference below 4 nats is small whatever its se
DECISIVE_SE = 2.0  # and a clear one exceeds its standard error twice


def _bayes_factor(lbf) -> str:
    """The Bayes factor in words, saying how it was estimated and how sure it is."""
    if lbf.get("method") == "laplace":
        return (
            f"log Bayes factor {lbf['log_bf']:.1f} by the Laplace approximation (no error "
            "estimate; exact only where the posteriors are Gaussian)"
        )
    if not lbf.get("reliable", True):
        return (
            f"log Bayes factor {lbf['log_bf']:.1f}, not reliable (the bridge-sampling "
            "estimates on disjoint chains disagree, or with the Laplace one)"
        )
    return f"log Bayes factor {lbf['log_bf']:.1f} ± {lbf['err']:.2g}"


ADD_A_LAW = (
    "add a law that describes them (crater_infer.register_law; notebooks/04-add-your-own-law)"
)


def how_it_misfits(warning: str) -> str:
    """``the residuals of Dc trend with the viscosity (Spearman -0.86, p = 1e-27)`` from a
    fit's misfit warning."""
    return warning.removeprefix("misfit: ").split("): ", 1)[0] + ")"


def verdict(models, bf, observables):
    """The verdict in words on ``models`` (ranked rows of sound fits).

    Where the best law misfits (its residuals trend with an input), the verdict says it is
    the best of those compared, that it misfits and how, never that it is a clear winner;
    where every law misfits, it says so first.
    """
    if not models:
        return "no fit passed its diagnostics; there is nothing to judge."
    best = models[0]
    if best.get("misfits"):
        text = (
            f"{best['model']} is the best of the laws compared on {', '.join(observables)}, "
            f"but it misfits: {how_it_misfits(best['misfits'][0])}"
        )
        more = len(best["misfits"]) - 1
        text += f" (and {more} more trend{'s' if more > 1 else ''})" if more > 0 else ""
        if all(m.get("misfits") for m in models):
            text = f"every law compared misfits these data; {text}"
        return f"{text}. Its lead says which law is least wrong, not that it is right: {ADD_A_LAW}."
    return _ranked(models, bf, observables)


def _ranked(models, bf, observables):
    best, others = models[0], models[1:]
    if not others:
        return f"only {best['model']} was fitted soundly; nothing to compare."
    runner = others[0]
    diff, dse = -runner["elpd_diff"], runner["dse"]
    lbf = bf.get(f"{best['model']}/{runner['model']}")
    if diff < DECISIVE_ELPD or diff < DECISIVE_SE * dse:
        close = [
            m["model"]
            for m in others
            if -m["elpd_diff"] < DECISIVE_ELPD or -m["elpd_diff"] < DECISIVE_SE * m["dse"]
        ]
        text = (
            f"these data cannot tell {', '.join([best['model'], *close])} apart: "
            f"{best['model']} leads {runner['model']} by {diff:.1f} ± {dse:.1f} nats of "
            f"elpd_loo, within the margin needed for a verdict"
        )
        if lbf is not None and math.isfinite(lbf["log_bf"]):
            text += f" ({_bayes_factor(lbf)})"
        return text + "."
    text = (
        f"{best['model']} is the clear winner on {', '.join(observables)}: ahead of "
        f"{runner['model']} by {diff:.1f} ± {dse:.1f} nats of elpd_loo "
        f"({diff / dse if dse > 0 else float('inf'):.1f} se), stacking weight "
        f"{best['weight']:.2f}"
    )
    if lbf is not None and math.isfinite(lbf["log_bf"]):
        text += f"; {_bayes_factor(lbf)}"
    return text + "."
