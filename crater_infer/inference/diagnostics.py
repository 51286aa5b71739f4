"""Diagnostics after every fit: the posterior summary, R-hat, ESS, divergences, E-BFMI."""

import json
import math
from pathlib import Path

import numpy as np

from .. import physics as ph
from ..base.options import option
from ..campaign.schema import MEANINGS
from .findings import Diagnosis, Diagnostics, Finding, Kind

HDI_PROB = 0.94
R_HAT_MAX = 1.01  # above it a warning
R_HAT_FAIL = 1.05  # above it the chains plainly disagree: the fit fails its checks
DIVERGENT_FAIL = 0.01  # divergent transitions in more than 1% of the draws: it fails
ESS_MIN = 400  # recommended bulk ESS; below it a warning
ESS_FAIL = 100  # below it the fit fails its checks
BFMI_MIN = 0.3


def _method(name: str):
    from .samplers import METHODS

    return METHODS[name]


def summarise(dt, names) -> dict:
    """Mean, sd, 94% HDI, median and central 94% interval, R-hat, ESS and MCSE of each
    variable (each element of a vector).

    ArviZ's statistics (those of ``arviz_stats.summary``, the same numbers, by
    :mod:`.chain_stats`), computed on one (element, chain, draw) array of every element in
    place of variable by variable through xarray: 40 ms against 100-250 ms a fit.
    """
    from arviz_base import rcParams
    from arviz_base.labels import BaseLabeller

    from . import chain_stats

    label = BaseLabeller().make_label_flat
    post = dt.posterior
    rows, columns = [], []
    for var in names:
        da = post[var].transpose("chain", "draw", ...)
        dims, values = da.dims[2:], np.asarray(da.values, dtype=float)
        for index in np.ndindex(values.shape[2:]):
            sel = {d: da[d].values[i] for d, i in zip(dims, index)}
            rows.append(label(var, sel, dict(zip(dims, index))) if dims else str(var))
            columns.append(values[(slice(None), slice(None), *index)])
    ary = np.stack(columns)  # (element, chain, draw)
    hdi = chain_stats.hdi(ary, HDI_PROB)
    flat = ary.reshape(ary.shape[0], -1)
    low, median, high = np.quantile(flat, [(1 - HDI_PROB) / 2, 0.5, (1 + HDI_PROB) / 2], axis=1)
    stats = {
        "mean": np.mean(flat, axis=1),
        "sd": np.std(flat, axis=1, ddof=1),
        "hdi_low": hdi[..., 0],
        "hdi_high": hdi[..., 1],
        "median": median,
        "eti_low": low,  # the central (equal-tailed) 94% interval: what every table shows
        "eti_high": high,
        "r_hat": chain_stats.rhat(ary),
        "ess_bulk": chain_stats.ess(ary, method="bulk"),
        "ess_tail": chain_stats.ess(ary, method="tail", prob=rcParams["stats.ci_prob"]),
        "mcse_mean": chain_stats.mcse_mean(ary),
    }
    return {name: {k: float(v[i]) for k, v in stats.items()} for i, name in enumerate(rows)}


def _unfounded(dt, params) -> list[Finding]:
    """Failures of a posterior the data cannot found: an observable with fewer
    observations than the constants it alone informs (its scatter cannot be told from
    them: one D_c, and sigma_Dc is anything), and a parameter whose draws or sd are not
    finite."""
    out = []
    law = ph.get_law(dt.attrs["model"]) if dt.attrs.get("model") in ph.LAWS else None
    observed = dt["observed_data"] if "observed_data" in dt.children else {}
    for b in observed:
        o = ph.OBSERVABLES.get(b)
        if o is None or o.scatter is None:
            continue
        values = np.asarray(observed[b].values, dtype=float)
        n = int(np.isfinite(values).sum())
        own = [*o.params, *(law.params if law is not None and b == "Dc" else ())]
        if n < len(own):
            out.append(
                Finding(
                    Kind.TOO_FEW,
                    f"{n} observation(s) of {b} for its {len(own)} constants "
                    f"({', '.join(own)}): its scatter {o.scatter} cannot be told from the "
                    f"law, and no interval means anything; measure at least {len(own) + 1}",
                    observable=b,
                )
            )
    for name, p in params.items():
        if not (math.isfinite(p["mean"]) and math.isfinite(p["sd"])):
            out.append(
                Finding(
                    Kind.NOT_FINITE,
                    f"the posterior of {name} is not finite (mean {p['mean']:.3g}, sd "
                    f"{p['sd']:.3g}): the data do not pin it; measure more, or fix it",
                    parameter=name,
                )
            )
    return out


def diagnose(
    dt, names, method, mode_converged, sensitive=True, mode_outcome=""
) -> tuple[dict, Diagnostics]:
    """(parameters, diagnostics): the posterior summary and what the checks found
    (``sensitive``: with the power-scaling sensitivity to the prior and the likelihood)."""
    params = summarise(dt, [n for n in names if n in dt.posterior])
    warnings: list[Finding] = []
    failures: list[Finding] = []
    pooled = any(str(n).startswith("tau_") for n in dt.posterior.data_vars)
    divergences = 0
    r_hats = [p["r_hat"] for p in params.values() if math.isfinite(p["r_hat"])]
    ess = [p["ess_bulk"] for p in params.values() if math.isfinite(p["ess_bulk"])]
    if not mode_converged:
        why = f" ({mode_outcome})" if mode_outcome and mode_outcome != "converged" else ""
        failures.append(
            Finding(
                Kind.MODE,
                f"the posterior mode search did not converge{why}; the Laplace metric may "
                "be poor: check the priors, or run more warmup",
            )
        )
    failures += _unfounded(dt, params)
    mcmc = _method(method).mcmc
    if mcmc:
        divergences = int(dt.sample_stats["diverging"].sum())
        if divergences:
            # a few divergences are a warning; more than 1% of the draws, a failed fit
            n_draws = dt.posterior.sizes["chain"] * dt.posterior.sizes["draw"]
            (failures if divergences > DIVERGENT_FAIL * n_draws else warnings).append(
                Finding(
                    Kind.DIVERGENCES,
                    f"{divergences} divergent transitions: raise target_accept "
                    f"({option('target_accept', 0.95)})"
                    + (" or drop the partial pooling" if pooled else " or tighten the priors"),
                )
            )
        if dt.posterior.sizes["chain"] == 1:
            warnings.append(
                Finding(
                    Kind.ONE_CHAIN,
                    "one chain: R-hat, whether chains agree, is undefined and was not "
                    f"checked; run 2 or more chains ({option('chains', 4)})",
                )
            )
        if r_hats and max(r_hats) > R_HAT_MAX:
            worst = max(params, key=lambda n: params[n]["r_hat"])
            (failures if max(r_hats) > R_HAT_FAIL else warnings).append(
                Finding(
                    Kind.R_HAT,
                    f"r_hat of {worst} is {params[worst]['r_hat']:.3f} > {R_HAT_MAX}: "
                    "chains disagree; run more warmup and draws",
                    parameter=worst,
                )
            )
        if ess and min(ess) < ESS_MIN:
            worst = min(params, key=lambda n: params[n]["ess_bulk"])
            # below ESS_FAIL nothing is estimated; up to ESS_MIN the fit is usable but rough
            (failures if min(ess) < ESS_FAIL else warnings).append(
                Finding(
                    Kind.ESS,
                    f"bulk ESS of {worst} is {params[worst]['ess_bulk']:.0f} < "
                    f"{ESS_MIN}: run more draws",
                    parameter=worst,
                )
            )
        from .chain_stats import bfmi as chain_bfmi

        bfmi = chain_bfmi(dt.sample_stats["energy"].transpose("chain", "draw").values)
        if bfmi.size and np.nanmin(bfmi) < BFMI_MIN:
            warnings.append(
                Finding(
                    Kind.BFMI,
                    f"E-BFMI {np.nanmin(bfmi):.2f} < {BFMI_MIN}: the sampler explores "
                    "the energy poorly; reparametrise or tighten priors",
                )
            )
    else:
        warnings.append(
            Finding(
                Kind.APPROXIMATION,
                f"{method} is an approximation: intervals are Gaussian in the "
                f"unconstrained space; confirm with {option('method', 'nuts')}",
            )
        )
    found = sensitivity(dt) if sensitive else {}
    warnings += sensitivity_checks(found)
    diagnostics = Diagnostics(
        failures=failures,  # any: the fit failed a check; fit exits 3
        warnings=warnings,
        divergences=divergences,
        max_r_hat=max(r_hats) if r_hats else float("nan"),
        min_ess_bulk=min(ess) if ess else float("nan"),
        max_mcse_over_sd=max(p["mcse_mean"] / p["sd"] for p in params.values() if p["sd"] > 0),
        sensitivity=found,  # power-scaling sensitivity of each constant (see sensitivity)
    )
    if mcmc:
        diagnostics.bfmi_min = float(np.nanmin(bfmi))
        diagnostics.mean_leapfrog_steps = float(dt.sample_stats["n_steps"].mean())
    return params, diagnostics


PILE_UP = 0.01  # an HDI end within 1% of a prior's range from its bound piles against it
CONFLICT_Z = 3.0  # a posterior mean beyond 3 prior sds from the prior's centre conflicts
OBS_PER_PARAMETER = 3  # fewer observations than this per sampled parameter: unidentified


def model_checks(parameters: dict, priors: dict, n_obs: int) -> list[Finding]:
    """Warnings beyond the sampler: posteriors against a prior bound, prior-data conflict,
    more parameters than the observations can identify."""
    out = []
    sampled = [n for n in parameters if n in priors and priors[n]["dist"] != "fixed"]
    for name in sampled:
        p, prior = parameters[name], priors[name]
        if "low" in prior and "high" in prior:
            span = prior["high"] - prior["low"]
            for end, bound, value in (
                ("lower", prior["low"], p["hdi_low"]),
                ("upper", prior["high"], p["hdi_high"]),
            ):
                if abs(value - bound) < PILE_UP * span:
                    out.append(
                        Finding(
                            Kind.PRIOR_BOUND,
                            f"the posterior of {name} piles against its prior's {end} bound "
                            f"{bound:g} (94% HDI {p['hdi_low']:.4g} to {p['hdi_high']:.4g}): "
                            "the data pull beyond it; widen the prior if the physics allows, "
                            "or check the model",
                            parameter=name,
                        )
                    )
        centre, scale = _prior_location(prior)
        if prior["dist"] == "lognormal" and p["mean"] > 0:
            z = abs(math.log(p["mean"]) - prior["loc"]) / prior["scale"]
            if z > CONFLICT_Z:
                out.append(
                    Finding(
                        Kind.FAR_FROM_PRIOR,
                        f"prior-data conflict for {name}: its posterior mean {p['mean']:.4g} "
                        f"lies {z:.1f} prior sds (in log) from the prior's median "
                        f"{math.exp(prior['loc']):.4g}; check the prior or the data",
                        parameter=name,
                    )
                )
        elif scale and abs(p["mean"] - centre) > CONFLICT_Z * scale:
            out.append(
                Finding(
                    Kind.FAR_FROM_PRIOR,
                    f"prior-data conflict for {name}: its posterior mean {p['mean']:.4g} lies "
                    f"{abs(p['mean'] - centre) / scale:.1f} prior sds from the prior's centre "
                    f"{centre:.4g}; check the prior (its reason: {prior.get('reason', '')}) "
                    "or the data",
                    parameter=name,
                )
            )
    if n_obs < OBS_PER_PARAMETER * len(sampled):
        out.append(
            Finding(
                Kind.UNIDENTIFIED,
                f"{len(sampled)} parameters from {n_obs} observations: the data cannot "
                "identify them all and the posterior largely repeats the priors; measure "
                'more, fix some constants (dist = "fixed"), or fit fewer observables',
            )
        )
    return out


def _prior_location(prior: dict):
    """(centre, sd) of a normal prior; (None, None) for the others (bounds are checked)."""
    if prior["dist"] in ("normal", "truncnormal"):
        return prior["loc"], prior["scale"]
    return None, None


TREND_P = 1e-4  # a residual trend this unlikely under a law that fits is reported
INPUTS = ("E", "D", "eta", "sigma", "d_grain", "rho_grain")


def _ranks(x):
    order = np.argsort(x, kind="stable")
    ranks = np.empty(x.size)
    ranks[order] = np.arange(x.size)
    return ranks


WILD_P = 1e-3  # a residual this unlikely among all of an observable's values is named


def _residuals(dt, b):
    """(log values, predictive draws' logs, standardised residuals) of observable ``b``, or
    None where they cannot be formed (too few values, degenerate draws)."""
    y = np.log(np.asarray(dt.observed_data[b].values, dtype=float))
    pp = np.log(np.asarray(dt.posterior_predictive[b].values, dtype=float)).reshape(-1, y.size)
    sd = pp.std(axis=0)
    if y.size < 10 or not np.all(np.isfinite(pp)) or np.any(sd == 0):
        return None
    return y, pp, (y - pp.mean(axis=0)) / sd


def _wild(res) -> np.ndarray:
    """Indices of the residuals beyond the Bonferroni bound: under a law that fits, one
    of the ``res.size`` values lies this far with probability ``WILD_P``."""
    bound = -_normal_quantile(WILD_P / (2 * res.size))
    return np.flatnonzero(np.abs(res) > bound)


def _normal_quantile(p: float) -> float:
    from statistics import NormalDist

    return NormalDist().inv_cdf(p)


def _spearman_p(x, res) -> tuple[float, float]:
    rho = float(np.corrcoef(_ranks(x), _ranks(res))[0, 1])
    return rho, math.erfc(abs(rho) * math.sqrt((res.size - 1) / 2))


def misfit_checks(dt, observables) -> list[Finding]:
    """Warnings naming the values a law cannot explain, and where a diameter's (or
    depth's, residue's) residuals trend with an input.

    The standardised residual of each observation against its posterior predictive (in
    logs) is named, with its file row, when it lies beyond the Bonferroni bound of
    ``WILD_P`` (4.4 sd among 100 values): a typo, or an impact unlike the others. The
    residuals should not depend on E, D, viscosity, surface tension, grain size or density
    if the law captures how the observable does; a Spearman rank correlation whose
    two-sided p-value is below ``TREND_P`` is reported, and said to come from the named
    values when without them there is none. (On the shipped campaigns, the true law shows
    no trend with p below 0.07; a wrong one, trends with p below 1e-10.)
    """
    out = []
    source = _impacts_file(dt.attrs.get("campaign_source", ""))
    const = dt.constant_data
    campaigns = json.loads(dt.attrs.get("campaign_campaigns", "") or "{}")
    from ..campaign.outliers import odd_drop_sizes

    odd_drops = odd_drop_sizes(const["D"].values) if "D" in const else {}
    for b in (b for b in ph.sizes() if b in observables):
        found = _residuals(dt, b)
        if found is None:
            continue
        y, pp, res = found
        rows = np.asarray(dt.constant_data[f"{b}_impact"].values)
        wild = _wild(res)
        file_rows = (
            dt.constant_data["file_row"].values[rows]
            if "file_row" in dt.constant_data
            else rows + 2
        )
        lo, hi = np.quantile(pp[:, wild], [0.03, 0.97], axis=0) if wild.size else ((), ())
        named = []
        robust = dt.attrs.get("likelihood") == "student"
        advice = (
            "the Student-t likelihood of this fit lets it pull the constants little: correct "
            "the cell all the same"
            if robust
            else f"Correct the cell, or fit with {option('likelihood', 'student')}: its heavy "
            "tails let a few wild values pull the constants little (the scatter of the rest "
            "stays theirs)"
        )
        for k, i in enumerate(wild):
            named.append(f"row {int(file_rows[i])}")
            where = source
            if "impact_campaign" in const:  # several campaigns: the row's own
                where = _impacts_file(
                    campaigns.get(str(const["impact_campaign"].values[rows[i]]), "")
                )
            why = f"a typo, or an impact unlike the others? {advice}"
            if int(rows[i]) in odd_drops:  # the drop size is the cell to correct
                D, median = float(const["D"].values[rows[i]]), odd_drops[int(rows[i])]
                why = (
                    f"its drop size D ({_mm(D)}) is far from every other drop of the campaign "
                    f"(median {_mm(median)}): correct D, not {b}, which follows from it"
                )
            out.append(
                Finding(
                    Kind.WILD_VALUE,
                    f"misfit: {where}, row {int(file_rows[i])}: {b} {_mm(np.exp(y[i]))} where "
                    f"the {dt.attrs.get('model', 'fitted')} law expects "
                    f"{_mm(np.exp(pp[:, i].mean()))} (94%: {_mm(np.exp(lo[k]))} to "
                    f"{_mm(np.exp(hi[k]))}), {abs(res[i]):.1f} sd away: {why}",
                    observable=b,
                    row=int(file_rows[i]),
                )
            )
        calm = np.setdiff1d(np.arange(y.size), wild)
        for name in INPUTS:
            x = np.log(np.asarray(dt.constant_data[name].values, dtype=float)[rows])
            if np.ptp(x) == 0:
                continue
            rho, p = _spearman_p(x, res)
            if p >= TREND_P:
                continue
            if wild.size and calm.size >= 10 and _spearman_p(x[calm], res[calm])[1] >= TREND_P:
                out.append(
                    Finding(
                        Kind.TREND_THROUGH_WILD,
                        f"misfit: the residuals of {b} trend with {MEANINGS[name]} (Spearman "
                        f"{rho:+.2f}, p = {p:.1g}) only through {', '.join(named)} (above): "
                        "without them there is no trend; look at those rows before the law",
                        observable=b,
                    )
                )
                continue
            if wild.size and not robust:  # wild values drag the constants: the others trend
                out.append(
                    Finding(
                        Kind.TREND_DRAGGED,
                        f"misfit: the residuals of {b} trend with {MEANINGS[name]} (Spearman "
                        f"{rho:+.2f}, p = {p:.1g}), and {', '.join(named)} (above), which the "
                        "law cannot explain, can drag the constants enough to make the others "
                        f"trend: correct {'it' if wild.size == 1 else 'them'} or fit with "
                        f"{option('likelihood', 'student')} first, then compare the law with "
                        "its rivals",
                        observable=b,
                    )
                )
                continue
            out.append(
                Finding(
                    Kind.TREND,
                    f"misfit: the residuals of {b} trend with {MEANINGS[name]} (Spearman "
                    f"{rho:+.2f}, p = {p:.1g}): the law misses how {b} depends on {name}; "
                    "compare it with its rivals (crater-infer compare)",
                    observable=b,
                )
            )
    return out


def _impacts_file(source: str) -> str:
    """The impacts table of a campaign given as ``source`` (its CSV, or its folder)."""
    path = Path(source)
    return str(path / "impacts.csv") if source and path.is_dir() else source or "the campaign"


def _mm(metres: float) -> str:
    return f"{metres * 1e3:.3g} mm"


SENSITIVITY = 0.05
"""Power-scaling sensitivity (Kallioinen et al. 2024) at or above which a posterior moves
with the prior (or the likelihood): the threshold of ``arviz_stats.psense_summary``."""


def log_prior(dt, priors: dict) -> dict:
    """Each sampled constant's log prior density at each posterior draw (chain, draw)."""
    from .pointwise import log_prior_density

    out = {}
    for name, spec in priors.items():
        if spec["dist"] == "fixed" or name not in dt.posterior or dt.posterior[name].ndim != 2:
            continue
        out[name] = log_prior_density(spec, dt.posterior[name].values)
    return out


def add_log_prior(dt, priors: dict) -> None:
    """Put each sampled constant's log prior density in the DataTree's ``log_prior`` group
    (what power-scaling the prior needs)."""
    import xarray as xr

    post = dt.posterior
    values = {n: (("chain", "draw"), v) for n, v in log_prior(dt, priors).items()}
    if values:
        dt["log_prior"] = xr.Dataset(values, coords={"chain": post.chain, "draw": post.draw})


def _component(dt, group: str) -> np.ndarray:
    """A group's log densities summed over every variable and observation, (chain, draw):
    the component of the posterior that power-scaling raises."""
    ds = dt[group].dataset
    total = 0.0
    for v in ds.data_vars:
        da = ds[v].transpose("chain", "draw", ...)
        total = total + da.values.reshape(*da.shape[:2], -1).sum(axis=-1)
    return np.asarray(total)


def sensitivity(dt) -> dict:
    """Power-scaling sensitivity of each constant's posterior to the prior and to the
    likelihood (``arviz_stats.psense``'s numbers, by :mod:`.chain_stats`: Pareto-smoothed
    importance weights, no refit),
    with a diagnosis: ``prior-data conflict`` (both above :data:`SENSITIVITY`), ``prior
    dominates`` (the prior above, the likelihood below: the data say little), ``weak data``
    (both below: a flat prior, such as a uniform one, cannot be power-scaled, and the data
    move the posterior little), else ``ok``."""
    from .chain_stats import power_scale_sensitivity

    if "log_prior" not in dt.children or dt.attrs.get("pointwise_thinning", 1) != 1:
        return {}
    names = [n for n in dt["log_prior"].data_vars if n in dt.posterior]
    if not names:
        return {}

    draws = np.stack([dt.posterior[n].transpose("chain", "draw").values for n in names])
    prior = power_scale_sensitivity(draws, _component(dt, "log_prior"))
    like = power_scale_sensitivity(draws, _component(dt, "log_likelihood"))
    out = {}
    for n, p, lk in zip(names, prior.tolist(), like.tolist()):
        if p >= SENSITIVITY:
            verdict = Diagnosis.CONFLICT if lk >= SENSITIVITY else Diagnosis.PRIOR_DOMINATES
        else:
            verdict = Diagnosis.WEAK_DATA if lk < SENSITIVITY else Diagnosis.OK
        out[n] = {"prior": p, "likelihood": lk, "diagnosis": verdict}
    return out


_SAYS = {
    Diagnosis.CONFLICT: "its posterior moves with its prior and with the data (the prior "
    "and the data may disagree, or the data pin it down only in part)",
    Diagnosis.PRIOR_DOMINATES: "its posterior follows its prior: the data say little about it",
    Diagnosis.WEAK_DATA: "the data move its posterior little (it stays near its prior)",
}


def sensitivity_checks(found: dict) -> list[Finding]:
    """A warning naming each constant whose posterior the prior moves, or the data do not."""
    out = []
    for name, s in found.items():
        diagnosis = Diagnosis(s["diagnosis"])
        if diagnosis is Diagnosis.OK:
            continue
        out.append(
            Finding(
                diagnosis.kind,
                f"prior sensitivity of {name}: {_SAYS[diagnosis]} (power-scaling "
                f"sensitivity to the prior {s['prior']:.3f}, to the likelihood "
                f"{s['likelihood']:.3f}; threshold {SENSITIVITY}): measure what informs it, "
                "or state its prior in campaign.toml",
                parameter=name,
            )
        )
    return out
