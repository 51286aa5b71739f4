"""Marginal likelihoods: bridge sampling on posterior draws, with its error.

ArviZ has no evidence estimator. Bridge sampling (Meng & Wong 1996; Gronau et al. 2017)
reuses the NUTS draws: a multivariate normal fitted to half of them is the proposal, the
other half the posterior sample; the optimal bridge is found by fixed-point iteration
in log space. Its relative mean-squared error follows Fruhwirth-Schnatter (2004), with
the autocorrelation of the posterior draws through their effective sample size. The
benchmark ``benchmarks/evidence.py`` measures it against the closed form and the Laplace
approximation (accuracy per second).
"""

import math
from dataclasses import dataclass

import arviz_stats
import numpy as np

from ..inference import FitResult, laplace_log_evidence, unconstrained_draws


def logsumexp(x):
    x = np.asarray(x)
    top = np.max(x)
    return top + np.log(np.sum(np.exp(x - top))) if np.isfinite(top) else top


@dataclass(frozen=True)
class Evidence:
    """log p(data) [nats], its error, and how it was estimated."""

    log_evidence: float
    err: float
    method: str
    iterations: int = 0


def _mvn_logpdf(x, mean, chol):
    z = np.linalg.solve(chol, (x - mean).T)  # chol is lower triangular
    d = mean.shape[0]
    return (
        -0.5 * np.sum(z**2, axis=0)
        - np.sum(np.log(np.diag(chol)))
        - 0.5 * d * math.log(2 * math.pi)
    )


def bridge_sampling(log_post, draws, *, seed=0, tol=1e-12, max_iter=1000) -> Evidence:
    """Bridge-sampling estimate of log of the integral of exp(log_post) over R^d.

    ``log_post`` maps a (n, d) array of unconstrained points to their log unnormalised
    posterior density (Jacobians included); ``draws`` has shape (chains, draws, d).
    """
    draws = np.asarray(draws)
    chains, n, d = draws.shape
    half = n // 2
    fit_part = draws[:, :half].reshape(-1, d)
    est_part = draws[:, half:]
    mean = fit_part.mean(axis=0)
    cov = np.cov(fit_part, rowvar=False).reshape(d, d)
    chol = np.linalg.cholesky(cov + 1e-12 * np.eye(d) * np.trace(cov) / d)
    post = est_part.reshape(-1, d)
    n1 = post.shape[0]
    n2 = n1
    prop = mean + np.random.default_rng(seed).standard_normal((n2, d)) @ chol.T
    l1 = np.asarray(log_post(post) - _mvn_logpdf(post, mean, chol))
    l2 = np.asarray(log_post(prop) - _mvn_logpdf(prop, mean, chol))
    l2 = np.where(np.isfinite(l2), l2, -np.inf)
    lstar = float(np.median(l1))
    s1, s2 = n1 / (n1 + n2), n2 / (n1 + n2)
    log_r, it = 0.0, 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        # r = mean_prop[e^l2 / (s1 e^l2 + s2 r)] / mean_post[1 / (s1 e^l1 + s2 r)], in logs
        num = logsumexp(l2 - lstar - np.logaddexp(np.log(s1) + l2 - lstar, np.log(s2) + log_r))
        den = logsumexp(-np.logaddexp(np.log(s1) + l1 - lstar, np.log(s2) + log_r))
        new = float(num - math.log(n2) - den + math.log(n1))
        if abs(new - log_r) < tol:
            log_r = new
            break
        log_r = new
    r = math.exp(log_r)
    f1 = np.exp(l2 - lstar - np.logaddexp(l2 - lstar, log_r))
    f2 = r / (np.exp(l1 - lstar) + r)
    ess = float(arviz_stats.ess(f2.reshape(chains, -1)))
    tau = max(n1 / max(ess, 1.0), 1.0)
    re2 = np.var(f1) / np.mean(f1) ** 2 / n2 + tau * np.var(f2) / np.mean(f2) ** 2 / n1
    return Evidence(log_r + lstar, float(math.sqrt(re2)), "bridge", it)


def log_evidence(result: FitResult, seed=0):
    """Bridge-sampling log evidence (two independent estimates) and the Laplace one."""
    result.ensure_problem()
    problem, compiled_model = result.problem, result.transforms
    assert problem is not None and compiled_model is not None  # ensure_problem's promise

    def log_post(u):  # the forward program's (no program of its own to compile)
        return compiled_model.log_posterior(u, problem.data, problem.obs)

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
    laplace = laplace_log_evidence(result.built()[2])
    reliable = spread <= 3 * math.sqrt(a.err**2 + b.err**2) + 0.02 and abs(laplace - estimate) < 2
    err = max(stated, spread / 2)
    return {
        "log_evidence": estimate,
        "log_evidence_err": err,
        "log_evidence_laplace": laplace,
        "evidence_reliable": bool(reliable),
    }
