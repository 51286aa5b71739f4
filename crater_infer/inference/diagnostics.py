"""Diagnostics after every fit: the posterior summary, R-hat, ESS, divergences, E-BFMI."""

import math

import arviz as az
import numpy as np

HDI_PROB = 0.94
R_HAT_MAX = 1.01
ESS_MIN = 400
BFMI_MIN = 0.3


def diagnose(dt, names, method, mode_converged):
    """(parameters, diagnostics): the posterior summary and what the checks found."""
    names = [n for n in names if n in dt.posterior]
    summary = az.summary(dt, var_names=names, ci_prob=HDI_PROB, ci_kind="hdi", round_to="none")
    low_col = next(c for c in summary.columns if c.endswith("_lb"))
    high_col = next(c for c in summary.columns if c.endswith("_ub"))
    params = {}
    for name in names:
        row = summary.loc[name]
        params[name] = {
            "mean": float(row["mean"]),
            "sd": float(row["sd"]),
            "hdi_low": float(row[low_col]),
            "hdi_high": float(row[high_col]),
            "r_hat": float(row["r_hat"]),
            "ess_bulk": float(row["ess_bulk"]),
            "ess_tail": float(row["ess_tail"]),
            "mcse_mean": float(row["mcse_mean"]),
        }
    warnings = []
    divergences = 0
    r_hats = [p["r_hat"] for p in params.values() if math.isfinite(p["r_hat"])]
    ess = [p["ess_bulk"] for p in params.values() if math.isfinite(p["ess_bulk"])]
    if not mode_converged:
        warnings.append(
            "the posterior mode search did not converge; the Laplace metric may "
            "be poor: check the priors, or run more warmup"
        )
    if method == "nuts":
        divergences = int(dt.sample_stats["diverging"].sum())
        if divergences:
            warnings.append(
                f"{divergences} divergent transitions: raise target_accept "
                "(--target-accept 0.95) or reparametrise (e.g. drop pooling)"
            )
        if r_hats and max(r_hats) > R_HAT_MAX:
            worst = max(params, key=lambda n: params[n]["r_hat"])
            warnings.append(
                f"r_hat of {worst} is {params[worst]['r_hat']:.3f} > {R_HAT_MAX}: "
                "chains disagree; run more warmup and draws"
            )
        if ess and min(ess) < ESS_MIN:
            worst = min(params, key=lambda n: params[n]["ess_bulk"])
            warnings.append(
                f"bulk ESS of {worst} is {params[worst]['ess_bulk']:.0f} < "
                f"{ESS_MIN}: run more draws"
            )
        bfmi = np.asarray(az.bfmi(dt)["energy"].values).ravel()
        if bfmi.size and np.nanmin(bfmi) < BFMI_MIN:
            warnings.append(
                f"E-BFMI {np.nanmin(bfmi):.2f} < {BFMI_MIN}: the sampler explores "
                "the energy poorly; reparametrise or tighten priors"
            )
    else:
        warnings.append(
            f"{method} is an approximation: intervals are Gaussian in the "
            "unconstrained space; confirm with --method nuts"
        )
    diagnostics = {
        "divergences": divergences,
        "max_r_hat": max(r_hats) if r_hats else float("nan"),
        "min_ess_bulk": min(ess) if ess else float("nan"),
        "max_mcse_over_sd": max(p["mcse_mean"] / p["sd"] for p in params.values() if p["sd"] > 0),
        "warnings": warnings,
    }
    if method == "nuts":
        diagnostics["bfmi_min"] = float(np.nanmin(bfmi))
        diagnostics["mean_leapfrog_steps"] = float(dt.sample_stats["n_steps"].mean())
    return params, diagnostics
