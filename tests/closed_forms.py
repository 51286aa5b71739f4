"""The closed forms the tests and benchmarks hold the package to: the conjugate
posterior of the log-linear Schmidt-Holsapple law with known scatter, and the exact log
evidence and leave-one-out elpd of sh and quarter (Gaussian in log D_c, known sigma)."""

import math

import numpy as np

from .helpers import sh_log_pi

SIGMA = 0.05
PRIORS = {
    "sh": {
        "C": {"dist": "lognormal", "loc": math.log(1.8), "scale": 0.3},
        "beta": {"dist": "normal", "loc": 0.2, "scale": 0.05},
        "sigma_Dc": {"dist": "fixed", "value": SIGMA},
    },
    "quarter": {
        "K": {"dist": "lognormal", "loc": math.log(1.5), "scale": 0.7},
        "sigma_Dc": {"dist": "fixed", "value": SIGMA},
    },
}


def regression(ds, law):
    """(y, X, prior mean, prior sd) of the log-linear form of a law."""
    if law == "sh":
        x = sh_log_pi(ds)
        return (
            np.log(ds.Dc.values / ds.D.values),
            np.column_stack([np.ones_like(x), x]),
            np.array([math.log(1.8), 0.2]),
            np.array([0.3, 0.05]),
        )
    y = np.log(ds.Dc.values) - 0.25 * np.log(ds.E.values / (ds.rho_grain.values * 9.81))
    return y, np.ones((y.size, 1)), np.array([math.log(1.5)]), np.array([0.7])


def exact(ds, law, pointwise=False):
    """Closed-form log evidence and leave-one-out elpd on the D_c scale (known sigma)."""
    y, X, m0, s0 = regression(ds, law)
    jac = -np.log(ds.Dc.values)  # from log D_c to D_c
    S0 = np.diag(s0**2)
    cov = SIGMA**2 * np.eye(y.size) + X @ S0 @ X.T
    r = y - X @ m0
    sign, logdet = np.linalg.slogdet(cov)
    log_z = -0.5 * (r @ np.linalg.solve(cov, r) + logdet + y.size * math.log(2 * math.pi))
    P0 = np.linalg.inv(S0)
    P = P0 + X.T @ X / SIGMA**2
    h = P0 @ m0 + X.T @ y / SIGMA**2
    elpd_i = np.empty(y.size)
    for i in range(y.size):
        Pi = P - np.outer(X[i], X[i]) / SIGMA**2
        mi = np.linalg.solve(Pi, h - X[i] * y[i] / SIGMA**2)
        var = SIGMA**2 + X[i] @ np.linalg.solve(Pi, X[i])
        elpd_i[i] = -0.5 * ((y[i] - X[i] @ mi) ** 2 / var + math.log(2 * math.pi * var)) + jac[i]
    if pointwise:
        return log_z + jac.sum(), elpd_i
    return log_z + jac.sum(), float(elpd_i.sum())


def conjugate_posterior(ds, prior_mean, prior_sd, sigma):
    """Closed-form Gaussian posterior of (log C, beta) with known noise sd."""
    x = sh_log_pi(ds)
    y = np.log(ds.Dc.values / ds.D.values)
    X = np.column_stack([np.ones_like(x), x])
    P0 = np.diag(1 / np.asarray(prior_sd) ** 2)
    S = np.linalg.inv(P0 + X.T @ X / sigma**2)
    m = S @ (P0 @ np.asarray(prior_mean) + X.T @ y / sigma**2)
    return m, np.sqrt(np.diag(S))


CONJUGATE_PRIORS = {
    "C": {"dist": "lognormal", "loc": math.log(1.8), "scale": 0.3},
    "beta": {"dist": "normal", "loc": 0.2, "scale": 0.05},
    "sigma_Dc": {"dist": "fixed", "value": 0.05},
}
