"""Compare crater laws on one campaign: PSIS-LOO, leave-one-group-out, stacking, evidence.

Every model is fitted to the same observations, on the same response scale (each
positive observable on its own scale, D_c in metres, so a log-normal law's Jacobian is
inside its likelihood). Fits whose observations differ are refused.
"""

import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import arviz as az
import jax
import numpy as np
import xarray as xr

from .campaign import load_campaign
from .errors import InputError
from .evidence import bridge_sampling
from .fit import (
    FitResult,
    _flat_potential,
    fit,
    laplace_log_evidence,
    pointwise_log_likelihood,
    refit,
    unconstrained_draws,
)
from .io import atomic_path

DEFAULT_MODELS = ("sh", "sh-derived", "quarter", "spreading", "power-e")
CRITERIA = ("loo", "logo", "evidence")
GROUPS = ("liquid", "grain", "run")
MAX_REFITS = 10  # exact refits of high Pareto-k observations per model
DECISIVE_ELPD = 4.0  # an elpd difference below 4 nats is small whatever its se
DECISIVE_SE = 2.0  # and a clear one exceeds its standard error twice


class ComparisonError(InputError):
    """Fits that cannot be compared (different observations, scales or campaigns)."""


@dataclass
class Comparison:
    """The result of :func:`compare`."""

    observables: list
    models: list  # one dict per model, ranked
    bayes_factors: dict
    best: str
    verdict: str
    fits: dict = field(repr=False, default_factory=dict)
    runtime_s: float = 0.0
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The JSON object of ``crater-infer compare --json``."""
        return {
            "observables": self.observables,
            "models": self.models,
            "bayes_factors": self.bayes_factors,
            "best": self.best,
            "verdict": self.verdict,
            "notes": self.notes,
            "runtime_s": self.runtime_s,
        }

    def table(self) -> str:
        """A readable ranking."""
        lines = [
            f"{'model':<18}{'elpd_loo':>10}{'se':>8}{'diff':>9}{'dse':>8}{'weight':>8}"
            f"{'k_max':>7}{'logo':>10}{'log Z':>11}{'err':>6}"
        ]
        for m in self.models:

            def g(k, fmt):
                v = m.get(k)
                return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "-"

            lines.append(
                f"{m['model']:<18}{g('elpd_loo', '.1f'):>10}{g('se', '.1f'):>8}"
                f"{g('elpd_diff', '.1f'):>9}{g('dse', '.1f'):>8}{g('weight', '.2f'):>8}"
                f"{g('pareto_k_max', '.2f'):>7}{g('elpd_logo', '.1f'):>10}"
                f"{g('log_evidence', '.1f'):>11}{g('log_evidence_err', '.2f'):>6}"
            )
        lines += self.notes
        lines.append(self.verdict)
        return "\n".join(lines)


def _joint(ll: dict, blocks) -> np.ndarray:
    """Pointwise log likelihood of all blocks side by side: (..., n_total)."""
    return np.concatenate([ll[b] for b in blocks], axis=-1)


CERTAIN = 1e-6  # nats: a log likelihood that varies less across draws is certain


def _loo(joint: np.ndarray):
    """PSIS-LOO (ArviZ) of a (chain, draw, n) pointwise log likelihood.

    Returns (loo, elpd_i, pareto_k). An observation whose log likelihood varies by less
    than ``CERTAIN`` across the draws (a morphology label far from E*, where the
    probability is 1 to within 1e-6) has importance weights uniform to within 1e-6: its
    LOO density is the posterior mean density, to 1e-12 nats, and its k is 0. PSIS cannot
    fit a meaningful tail to such a column (its k is noise, or the fit fails outright), so
    ArviZ sees a harmless stand-in and the exact values are put back after.
    """
    flat = joint.reshape(-1, joint.shape[-1])
    certain = np.ptp(flat, axis=0) < CERTAIN
    work = joint.copy()
    if certain.any():
        ramp = np.linspace(-1, 1, flat.shape[0]).reshape(joint.shape[:2])
        work[..., certain] = ramp[..., None]
    dt = az.from_dict(
        {"posterior": {"_": np.zeros(joint.shape[:2])}, "log_likelihood": {"y": work}}
    )
    with warnings.catch_warnings():
        # high Pareto k is reported and handled by exact refits (loo_with_refits)
        warnings.filterwarnings("ignore", message="Estimated shape parameter of Pareto")
        loo = az.loo(dt, var_name="y", pointwise=True)
    elpd_i = np.asarray(loo.elpd_i.values, dtype=float).copy()
    k = np.asarray(loo.pareto_k.values, dtype=float).copy()
    elpd_i[certain] = np.logaddexp.reduce(flat[:, certain], axis=0) - math.log(flat.shape[0])
    k[certain] = 0.0
    return loo, elpd_i, k


def _block_slices(result: FitResult):
    out, start = {}, 0
    for b in result.spec.blocks:
        n = result.problem.obs[b].shape[0]
        out[b] = slice(start, start + n)
        start += n
    return out


def _heldout(result, masks, seed):
    """log p(y_i | y_-S) of the held-out observations (mask False), summed per block."""
    samples = refit(result, masks, seed=seed)
    ll = pointwise_log_likelihood(result, samples)
    out = {}
    for b, keep in masks.items():
        held = ~np.asarray(keep)
        s = ll[b].shape[0]
        out[b] = np.logaddexp.reduce(ll[b][:, held], axis=0) - math.log(s)
    return out


def loo_with_refits(result: FitResult, max_refits=MAX_REFITS, seed=0):
    """PSIS-LOO of a fit, with exact refits of the observations whose Pareto k is high."""
    blocks = result.spec.blocks
    ll = {b: np.asarray(result.datatree.log_likelihood[b].values) for b in blocks}
    joint = _joint(ll, blocks)
    loo, elpd_i, k = _loo(joint)
    high = np.flatnonzero(k > float(loo.good_k))
    slices = _block_slices(result)
    refitted = []
    for j in high[np.argsort(-k[high])][:max_refits]:
        block = next(b for b, s in slices.items() if s.start <= j < s.stop)
        keep = np.ones(slices[block].stop - slices[block].start, dtype=bool)
        keep[j - slices[block].start] = False
        elpd_i[j] = _heldout(result, {block: keep}, seed + int(j))[block][0]
        refitted.append(int(j))
    per_block = {}
    for b, s in slices.items():
        per_block[b] = {
            "elpd_loo": float(elpd_i[s].sum()),
            "se": float(math.sqrt((s.stop - s.start) * np.var(elpd_i[s]))),
        }
    n = elpd_i.size
    return {
        "elpd_i": elpd_i,
        "elpd_loo": float(elpd_i.sum()),
        "se": float(math.sqrt(n * np.var(elpd_i))),
        "pareto_k_max": float(k.max()),
        "n_high_k": int(high.size),
        "n_refit": len(refitted),
        "good_k": float(loo.good_k),
        "per_observable": per_block,
        "loo": loo,
    }


def _group_labels(result: FitResult, group: str):
    """The group label of every observation of every block."""
    ds = result.problem.ds
    if group not in ds.coords and group not in ds:
        raise InputError(f"the campaign has no {group!r} labels to leave out by")
    labels = ds[group].values.astype(str)
    data = result.problem.data
    out = {}
    for b in result.spec.blocks:
        if b in ("Dc", "dc", "Dg"):
            out[b] = labels[np.asarray(data[f"{b}_idx"])]
        elif b == "morphology":
            out[b] = labels[np.asarray(data["m_idx"])]
        else:
            if group == "run":
                raise InputError("transitions carry no run label; leave out by liquid or grain")
            out[b] = ds[f"transition_{group}"].values.astype(str)
    return out


def logo(result: FitResult, group: str, seed=0):
    """Leave-one-group-out elpd by refitting without each group (one compilation)."""
    labels = _group_labels(result, group)
    names = sorted(set(np.concatenate(list(labels.values()))))
    if len(names) < 2:
        raise InputError(
            f"leave-one-{group}-out needs at least two {group}s; the campaign has {len(names)}"
        )
    per_group = {}
    for i, name in enumerate(names):
        masks = {b: labels[b] != name for b in labels}
        held = _heldout(result, masks, seed + 1000 + i)
        per_group[name] = float(sum(v.sum() for v in held.values()))
    values = np.array(list(per_group.values()))
    return {
        "elpd_logo": float(values.sum()),
        "logo_se": float(math.sqrt(values.size * np.var(values))),
        "per_group": per_group,
    }


def log_evidence(result: FitResult, seed=0):
    """Bridge-sampling log evidence (two independent estimates) and the Laplace one."""
    problem, info = result.problem, result.transforms
    potential = _flat_potential(info)
    batch = jax.jit(jax.vmap(potential, in_axes=(0, None, None)))

    def log_post(u):
        return -batch(u, problem.data, problem.obs)

    draws = np.asarray(unconstrained_draws(result))
    chains = draws.shape[0]
    if chains >= 2:
        a = bridge_sampling(log_post, draws[: chains // 2], seed=seed)
        b = bridge_sampling(log_post, draws[chains // 2 :], seed=seed + 1)
    else:
        n = draws.shape[1] // 2
        a = bridge_sampling(log_post, draws[:, :n], seed=seed)
        b = bridge_sampling(log_post, draws[:, n:], seed=seed + 1)
    estimate = 0.5 * (a.log_evidence + b.log_evidence)
    stated = 0.5 * math.sqrt(a.err**2 + b.err**2)
    spread = abs(a.log_evidence - b.log_evidence)
    laplace = laplace_log_evidence(result.mode)
    reliable = spread <= 3 * math.sqrt(a.err**2 + b.err**2) + 0.02 and abs(laplace - estimate) < 2
    err = max(stated, spread / 2)
    return {
        "log_evidence": estimate,
        "log_evidence_err": err,
        "log_evidence_laplace": laplace,
        "evidence_reliable": bool(reliable),
    }


def check_comparable(fits: dict) -> None:
    """Refuse fits of different observations, campaigns or response scales."""
    prints = {n: f.datatree.attrs["observations_fingerprint"] for n, f in fits.items()}
    if len(set(prints.values())) > 1:
        raise ComparisonError(
            "these fits used different observations ("
            + ", ".join(f"{n}: {p}" for n, p in prints.items())
            + "); fit every model to the same "
            "campaign and observables before comparing"
        )
    blocks = {n: tuple(f.spec.blocks) for n, f in fits.items()}
    if len(set(blocks.values())) > 1:
        raise ComparisonError(
            f"these fits used different observables ({blocks}); compare "
            "models on the same observables"
        )


def _verdict(models, bf, observables):
    best, others = models[0], models[1:]
    if not others:
        return f"only {best['model']} was fitted; nothing to compare"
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
            f"{best['model']} leads {runner['model']} by {diff:.1f} +- {dse:.1f} nats of "
            f"elpd_loo, within the margin needed for a verdict"
        )
        if lbf is not None and math.isfinite(lbf["log_bf"]):
            text += f" (log Bayes factor {lbf['log_bf']:.1f} +- {lbf['err']:.2g}"
            text += ")" if lbf.get("reliable", True) else ", not reliable)"
        return text + "."
    text = (
        f"{best['model']} is the clear winner on {', '.join(observables)}: ahead of "
        f"{runner['model']} by {diff:.1f} +- {dse:.1f} nats of elpd_loo "
        f"({diff / dse if dse > 0 else float('inf'):.1f} se), stacking weight "
        f"{best['weight']:.2f}"
    )
    if lbf is not None and math.isfinite(lbf["log_bf"]):
        if lbf.get("reliable", True):
            text += f"; log Bayes factor {lbf['log_bf']:.1f} +- {lbf['err']:.2g}"
        else:
            text += "; the Bayes factor is not reliable (evidence estimates disagree)"
    return text + "."


def compare(
    campaign,
    models=DEFAULT_MODELS,
    *,
    criteria=("loo", "evidence"),
    group=None,
    fits=None,
    seed=0,
    chains=4,
    draws=1000,
    warmup=500,
    method="nuts",
    blocks=None,
    priors=None,
    progress=False,
) -> Comparison:
    """Compare crater laws on a campaign.

    Fits every model in ``models`` (or takes ready ``fits``, a dict name -> FitResult),
    then computes PSIS-LOO (with exact refits of high Pareto-k observations), stacking
    and pseudo-BMA weights, optionally leave-one-``group``-out elpd (``logo``) and
    bridge-sampling evidence with Bayes factors against the best model (``evidence``).
    """
    t0 = time.perf_counter()
    bad = [c for c in criteria if c not in CRITERIA]
    if bad:
        raise InputError(f"unknown criterion {bad[0]!r}; use loo, logo, evidence")
    if group is not None and "logo" not in criteria:
        criteria = (*criteria, "logo")
    if "logo" in criteria and group is None:
        group = "liquid"
    if group is not None and group not in GROUPS:
        raise InputError(f"cannot leave out by {group!r}; use liquid, grain or run")
    if fits is None:
        if len(set(models)) != len(models) or not models:
            raise InputError("name each model once, e.g. --models sh,quarter,spreading")
        ds = campaign if isinstance(campaign, xr.Dataset) else load_campaign(campaign)
        fits = {
            m: fit(
                ds,
                m,
                method=method,
                chains=chains,
                draws=draws,
                warmup=warmup,
                seed=seed,
                blocks=blocks,
                priors=(priors or {}).get(m),
                progress=progress,
            )
            for m in models
        }
    check_comparable(fits)
    first = next(iter(fits.values()))
    observables = list(first.spec.blocks)

    rows, loos, notes = {}, {}, []
    for name, f in fits.items():
        res = loo_with_refits(f, seed=seed)
        loos[name] = res
        row = {
            "model": name,
            "elpd_loo": res["elpd_loo"],
            "se": res["se"],
            "pareto_k_max": res["pareto_k_max"],
            "n_high_k": res["n_high_k"],
            "n_refit": res["n_refit"],
            "per_observable": res["per_observable"],
            "fit_warnings": f.diagnostics["warnings"] if f.method == "nuts" else [],
        }
        if res["n_high_k"]:
            notes.append(
                f"{name}: {res['n_high_k']} observation(s) with Pareto k > "
                f"{res['good_k']:.2f}; {res['n_refit']} handled by exact refits"
                + (
                    ""
                    if res["n_refit"] == res["n_high_k"]
                    else ", the rest left as PSIS estimates (elpd_loo less reliable)"
                )
            )
        if "logo" in criteria:
            row.update({k: v for k, v in logo(f, group, seed).items()})
            row["logo_group"] = group
        if "evidence" in criteria:
            if f.method != "nuts":
                row.update(
                    {
                        "log_evidence": laplace_log_evidence(f.mode),
                        "log_evidence_err": float("nan"),
                        "evidence_reliable": False,
                    }
                )
            else:
                row.update(log_evidence(f, seed))
        rows[name] = row

    # elpd differences with their standard errors, from the pointwise values
    order = sorted(rows, key=lambda n: -rows[n]["elpd_loo"])
    best = order[0]
    for name in order:
        d = loos[best]["elpd_i"] - loos[name]["elpd_i"]
        rows[name]["elpd_diff"] = -float(d.sum())
        rows[name]["dse"] = float(math.sqrt(d.size * np.var(d)))
    weights = _weights({n: loos[n] for n in order})
    for name in order:
        rows[name]["weight"] = weights["stacking"][name]
        rows[name]["weight_pseudo_bma"] = weights["pseudo_bma"][name]
    bayes_factors = {}
    if "evidence" in criteria:
        for name in order[1:]:
            a, b = rows[best], rows[name]
            bayes_factors[f"{best}/{name}"] = {
                "log_bf": a["log_evidence"] - b["log_evidence"],
                "err": math.hypot(a["log_evidence_err"], b["log_evidence_err"]),
                "reliable": bool(a["evidence_reliable"] and b["evidence_reliable"]),
            }
    ranked = [rows[n] for n in order]
    verdict = _verdict(ranked, bayes_factors, observables)
    return Comparison(
        observables, ranked, bayes_factors, best, verdict, fits, time.perf_counter() - t0, notes
    )


def _weights(loos: dict) -> dict:
    """Stacking and pseudo-BMA weights (ArviZ), from the refit-corrected pointwise elpd."""
    out = {}
    for method, key in (("stacking", "stacking"), ("BB-pseudo-BMA", "pseudo_bma")):
        data = {}
        for name, res in loos.items():
            loo = res["loo"]
            loo.elpd_i = loo.elpd_i.copy(data=res["elpd_i"])
            loo.elpd, loo.se = res["elpd_loo"], res["se"]
            data[name] = loo
        if len(data) == 1:
            out[key] = {n: 1.0 for n in data}
            continue
        table = az.compare(data, method=method)
        out[key] = {n: float(table.loc[n, "weight"]) for n in data}
    return out


def save_comparison(comparison: Comparison, folder, force=False) -> Path:
    """Write comparison.json and every fit's DataTree into ``folder``, atomically."""
    from .cli import _jsonable

    with atomic_path(folder, force=force, directory=True) as tmp:
        (tmp / "comparison.json").write_text(json.dumps(_jsonable(comparison.to_dict()), indent=2))
        for name, f in comparison.fits.items():
            f.datatree.to_netcdf(tmp / f"fit-{name}.nc")
    return Path(folder)


__all__ = [
    "Comparison",
    "ComparisonError",
    "check_comparable",
    "compare",
    "log_evidence",
    "logo",
    "loo_with_refits",
    "save_comparison",
]
