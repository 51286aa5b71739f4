"""ArviZ's chain statistics on plain arrays, without importing SciPy.

R-hat, ESS (bulk, tail, mean), MCSE of the mean, E-BFMI, the HDI and the power-scaling
sensitivity of Vehtari et al. (2021) and Kallioinen et al. (2024), computed as
``arviz_stats.base.array_stats`` computes them, step for step (``tests/test_chain_stats.py``
holds them equal to ArviZ's to 1e-10). A fit needs only these; importing ``arviz_stats``
imports ``scipy.stats``, which parses its docstrings at import (1.2 s of a 5 s fit in a
second process), and SciPy's special functions take 0.2 s more: the three that these
statistics use (the normal quantile, log-sum-exp, the FFT's fast lengths) are here in
NumPy, held to SciPy's by the same tests. Comparisons and figures still use ArviZ itself.

Arrays are ``(..., chain, draw)``: every leading element is reduced on its own.
"""

import numpy as np

__all__ = ["bfmi", "ess", "hdi", "mcse_mean", "power_scale_sensitivity", "psis", "rhat"]

# Wichura's algorithm AS 241 (PPND16, Applied Statistics 37, 1988): the normal quantile as
# rational functions in three ranges, to about 1e-16 relative; coefficients from low order
_CENTRAL = (
    (3.3871328727963666080e0, 1.3314166789178437745e2, 1.9715909503065514427e3,
     1.3731693765509461125e4, 4.5921953931549871457e4, 6.7265770927008700853e4,
     3.3430575583588128105e4, 2.5090809287301226727e3),
    (1.0, 4.2313330701600911252e1, 6.8718700749205790830e2, 5.3941960214247511077e3,
     2.1213794301586595867e4, 3.9307895800092710610e4, 2.8729085735721942674e4,
     5.2264952788528545610e3),
)  # fmt: skip
_INNER = (
    (1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0,
     3.64784832476320460504e0, 1.27045825245236838258e0, 2.41780725177450611770e-1,
     2.27238449892691845833e-2, 7.74545014278341407640e-4),
    (1.0, 2.05319162663775882187e0, 1.67638483018380384940e0, 6.89767334985100004550e-1,
     1.48103976427480074590e-1, 1.51986665636164571966e-2, 5.47593808499534494600e-4,
     1.05075007164441684324e-9),
)  # fmt: skip
_OUTER = (
    (6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0,
     2.96560571828504891230e-1, 2.65321895265761230930e-2, 1.24266094738807843860e-3,
     2.71155556874348757815e-5, 2.01033439929228813265e-7),
    (1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1, 1.48753612908506148525e-2,
     7.86869131145613259100e-4, 1.84631831751005468180e-5, 1.42151175831644588870e-7,
     2.04426310338993978564e-15),
)  # fmt: skip


def _ratio(coefficients, x):
    """A rational function of ``x``: (numerator, denominator) coefficients from low order."""
    top, bottom = (np.zeros_like(x) for _ in range(2))
    for a, b in zip(*(reversed(c) for c in coefficients)):
        top, bottom = top * x + a, bottom * x + b
    return top / bottom


def ndtri(p) -> np.ndarray:
    """The standard normal quantile (SciPy's ``special.ndtri``): -inf at 0, inf at 1, NaN
    outside [0, 1]."""
    p = np.asarray(p, dtype=float)
    q = p - 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        central = q * _ratio(_CENTRAL, 0.180625 - q * q)
        r = np.sqrt(-np.log(np.minimum(p, 1 - p)))
        tail = np.where(r <= 5, _ratio(_INNER, r - 1.6), _ratio(_OUTER, r - 5))
        out = np.where(np.abs(q) <= 0.425, central, np.copysign(tail, q))
    out = np.where(p == 0, -np.inf, np.where(p == 1, np.inf, out))
    return np.where((p >= 0) & (p <= 1), out, np.nan)


def logsumexp(x, axis=None) -> np.ndarray:
    """``log(sum(exp(x)))`` along ``axis``, computed without overflow (SciPy's)."""
    x = np.asarray(x, dtype=float)
    top = np.max(x, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        total = np.log(np.sum(np.exp(x - top), axis=axis, keepdims=True)) + top
    return np.squeeze(total, axis=axis) if axis is not None else total.reshape(())


def next_fast_len(n: int) -> int:
    """The least 5-smooth number (2^a 3^b 5^c) of at least ``n``: SciPy's
    ``fftpack.next_fast_len``, the FFT length ArviZ pads autocovariances to."""
    if n <= 6:
        return max(int(n), 1)
    best = 1 << (n - 1).bit_length()  # a power of two always serves
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            quotient = -(-n // p35)  # the least power of two times p35 reaching n
            best = min(best, p35 << (quotient - 1).bit_length())
            p35 *= 3
        p5 *= 5
    return best


def _rows(ary) -> tuple[np.ndarray, tuple]:
    """(rows, chain, draw) and the shape of the leading elements."""
    ary = np.asarray(ary, dtype=float)
    return ary.reshape(-1, *ary.shape[-2:]), ary.shape[:-2]


def _average_ranks(x: np.ndarray) -> np.ndarray:
    """1-based ranks of a 1-D array, ties given their average (``rankdata``'s "average")."""
    order = np.argsort(x, kind="mergesort")
    ordered = x[order]
    starts = np.r_[True, ordered[1:] != ordered[:-1]]
    group = np.cumsum(starts) - 1
    first = np.flatnonzero(starts)
    last = np.r_[first[1:], x.size] - 1
    ranks = np.empty(x.size)
    ranks[order] = (first[group] + last[group]) / 2 + 1
    return ranks


def _z_scale(ary: np.ndarray) -> np.ndarray:
    """Rank-normalised values (Blom's offset 3/8), over the whole array."""
    ranks = _average_ranks(ary.ravel())
    return ndtri((ranks - 3 / 8) / (ranks.size - 2 * (3 / 8) + 1)).reshape(ary.shape)


def _split(ary: np.ndarray) -> np.ndarray:
    """Each chain in its two halves (an odd draw in the middle left out)."""
    ary = np.atleast_2d(ary)
    half = ary.shape[1] // 2
    return np.vstack((ary[:, :half], ary[:, -half:]))


def _invalid(ary: np.ndarray, min_chains: int) -> bool:
    ary = np.atleast_2d(ary)
    return bool(np.isnan(ary).any()) or ary.shape[0] < min_chains or ary.shape[1] < 4


def _rhat_basic(ary: np.ndarray) -> float:
    n = ary.shape[1]
    between = n * np.var(np.mean(ary, axis=1), ddof=1)
    within = np.mean(np.var(ary, axis=1, ddof=1))
    return float(np.sqrt((between / within + n - 1) / n))


def _rhat_rank(ary: np.ndarray) -> float:
    if _invalid(ary, 2):
        return np.nan
    split = _split(ary)
    bulk = _rhat_basic(_z_scale(split))
    tail = _rhat_basic(_z_scale(abs(split - np.median(split))))
    return max(bulk, tail)


def _autocov(ary: np.ndarray) -> np.ndarray:
    n = ary.shape[-1]
    m = next_fast_len(2 * n)
    centred = ary - ary.mean(axis=-1, keepdims=True)
    f = np.fft.rfft(centred, n=m, axis=-1)
    f *= np.conjugate(f)
    return np.fft.irfft(f, n=m, axis=-1)[..., :n] / n


def _ess_basic(ary: np.ndarray, relative: bool = False) -> float:
    """Geyer's initial monotone sequence estimate on (chain, draw) values."""
    ary = np.asarray(ary, dtype=float)
    if (np.max(ary) - np.min(ary)) < np.finfo(float).resolution:
        return ary.size
    n_chain, n_draw = ary.shape
    acov = _autocov(ary)
    mean_acov = acov.mean(axis=0)
    mean_var = mean_acov[0] * n_draw / (n_draw - 1.0)
    var_plus = mean_var * (n_draw - 1.0) / n_draw
    if n_chain > 1:
        var_plus += np.var(ary.mean(axis=1), ddof=1)
    rho = np.zeros(n_draw)
    even = 1.0
    rho[0] = even
    odd = 1.0 - (mean_var - mean_acov[1]) / var_plus
    rho[1] = odd
    t = 1
    while t < n_draw - 3 and even + odd > 0.0:  # the initial positive sequence
        even = 1.0 - (mean_var - mean_acov[t + 1]) / var_plus
        odd = 1.0 - (mean_var - mean_acov[t + 2]) / var_plus
        if even + odd >= 0:
            rho[t + 1], rho[t + 2] = even, odd
        t += 2
    max_t = t - 2
    if even > 0:
        rho[max_t + 1] = even
    t = 1
    while t <= max_t - 2:  # made monotone
        if rho[t + 1] + rho[t + 2] > rho[t - 1] + rho[t]:
            rho[t + 1] = rho[t + 2] = (rho[t - 1] + rho[t]) / 2.0
        t += 2
    size = n_chain * n_draw
    tau = -1.0 + 2.0 * np.sum(rho[: max_t + 1]) + np.sum(rho[max_t + 1 : max_t + 2])
    tau = max(tau, 1 / np.log10(size))
    if np.isnan(rho).any():
        return np.nan
    return (1 if relative else size) / tau


def _ess_bulk(ary: np.ndarray, relative: bool = False) -> float:
    if _invalid(ary, 1):
        return np.nan
    return _ess_basic(_z_scale(_split(ary)), relative)


def _ess_quantile(ary: np.ndarray, prob: float, relative: bool = False) -> float:
    if _invalid(ary, 1):
        return np.nan
    return _ess_basic(_split(ary <= np.quantile(ary, prob)), relative)


def _ess_tail(ary: np.ndarray, prob: float, relative: bool = False) -> float:
    low, high = sorted((prob, 1 - prob))
    if _invalid(ary, 1):
        return np.nan
    return min(_ess_quantile(ary, low, relative), _ess_quantile(ary, high, relative))


def _ess_mean(ary: np.ndarray) -> float:
    if _invalid(ary, 1):
        return np.nan
    return _ess_basic(_split(ary))


def _each(function, ary, **kwargs) -> np.ndarray:
    rows, shape = _rows(ary)
    return np.array([function(row, **kwargs) for row in rows]).reshape(shape)


def rhat(ary) -> np.ndarray:
    """Rank-normalised split R-hat: the larger of the bulk's and the folded tail's."""
    return _each(_rhat_rank, ary)


def ess(ary, method: str = "bulk", prob: float | None = None) -> np.ndarray:
    """Effective sample size: ``"bulk"`` (rank-normalised), ``"tail"`` (of the ``prob`` and
    ``1 - prob`` quantiles, the smaller) or ``"mean"``."""
    if method == "bulk":
        return _each(_ess_bulk, ary)
    if method == "tail":
        if prob is None:
            raise TypeError("the tail ESS needs prob")
        return _each(_ess_tail, ary, prob=prob)
    if method == "mean":
        return _each(_ess_mean, ary)
    raise ValueError(f"ess method {method!r}: one of bulk, tail, mean")


def _mcse_mean(ary: np.ndarray) -> float:
    if _invalid(ary, 1):
        return np.nan
    return float(np.std(ary, ddof=1) / np.sqrt(_ess_mean(ary)))


def mcse_mean(ary) -> np.ndarray:
    """Monte Carlo standard error of the mean: sd over the square root of the mean's ESS."""
    return _each(_mcse_mean, ary)


def hdi(ary, prob: float) -> np.ndarray:
    """The narrowest interval holding ``prob`` of each element's draws, (..., 2)."""
    rows, shape = _rows(ary)
    flat = np.sort(rows.reshape(rows.shape[0], -1), axis=1)
    n = flat.shape[1]
    inc = min(int(np.floor(prob * n)), n - 1)
    width = flat[:, inc:] - flat[:, : n - inc]
    low = np.argmin(width, axis=1)
    take = np.arange(flat.shape[0])
    return np.stack([flat[take, low], flat[take, low + inc]], axis=-1).reshape(*shape, 2)


def bfmi(energy) -> np.ndarray:
    """E-BFMI of each chain of the sampler's energy (chain, draw)."""
    energy = np.atleast_2d(np.asarray(energy, dtype=float))
    return np.square(np.diff(energy, axis=1)).mean(axis=1) / np.var(energy, axis=1, ddof=1)


# -- power-scaling sensitivity (Kallioinen et al. 2024), as ``arviz_stats.psense``


def _tail_length(n: int, r_eff: float, both: bool = False) -> int:
    """The draws a Pareto tail is fitted to (ArviZ's ``_get_ps_tails``); with ``both``
    tails smoothed, at most half the draws and at least 5."""
    tail = int(np.floor(3 * (n / r_eff) ** 0.5) if n * r_eff > 225 else np.floor(n / 5))
    return max(min(tail, n // 2), 5) if both else tail


def _gpd_fit(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zhang and Stephens' generalised Pareto estimates (kappa, sigma) of each column of
    ``x`` (tail, columns), sorted up each column, with the weakly informative prior on kappa
    (Vehtari et al. 2024): ArviZ's ``_gpdfit``, for all columns at once."""
    t = x.shape[0]
    m = 30 + int(t**0.5)
    quartile = x[int((t / 4 + 0.5) - 1)]
    b = (1 - np.sqrt(m / (np.arange(1, m + 1, dtype=float) - 0.5)))[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):  # a column far from a GPD: below
        b = b / (3 * quartile) + 1 / x[-1]  # (m, columns)
        k = np.mean(np.log1p(-b[:, None, :] * x[None, :, :]), axis=1)
        scale = t * (np.log(-b / k) - k - 1)
        w = np.exp(scale - logsumexp(scale, axis=0))
        w = np.where(w >= 10 * np.finfo(float).eps, w, 0.0)  # negligible weights left out
        w /= w.sum(axis=0)
        b_post = np.sum(b * w, axis=0)
        kappa = np.mean(np.log1p(-b_post * x), axis=0)
        sigma = -kappa / b_post
    kappa = (t * kappa + 10 * 0.5) / (t + 10)
    sigma = np.where(np.isnan(kappa), np.nan, sigma)
    kappa = np.where(np.isnan(kappa), np.inf, kappa)
    far = quartile <= x[0]  # far from a generalised Pareto distribution: no estimate
    return np.where(far, np.nan, kappa), np.where(far, np.nan, sigma)


COLUMNS = 256
"""Columns smoothed at once (their GPD fits hold tail x 44 x COLUMNS values)."""


def _smoothed(log_w: np.ndarray, n_tail: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised log weights of each column of ``log_w`` (draws, columns) with their right
    tail Pareto-smoothed, and each tail's shape k: ArviZ's ``_ps_tail``, every column at
    once (sorted as rows, where NumPy sorts fastest)."""
    rows = np.ascontiguousarray(log_w.T)
    rows -= np.max(rows, axis=1, keepdims=True)
    n = rows.shape[1]
    if n_tail < 5:
        raise ValueError("n_draws_tail must be at least 5")
    ordered = np.argsort(rows, axis=1)
    at = np.arange(rows.shape[0])[:, None]
    tail_ids = ordered[:, n - n_tail :]
    tail = rows[at, tail_ids]  # ascending along each row
    if np.any(abs(tail[:, -1] - tail[:, 0]) < np.finfo(float).tiny):
        raise ValueError("All tail values are the same")
    cutoff = np.exp(rows[at[:, 0], ordered[:, n - n_tail - 1]])
    kappa, sigma = np.empty(rows.shape[0]), np.empty(rows.shape[0])
    for j in range(0, rows.shape[0], COLUMNS):
        part = slice(j, j + COLUMNS)
        kappa[part], sigma[part] = _gpd_fit(np.exp(tail[part].T) - cutoff[part])
    p = np.arange(0.5, n_tail) / n_tail
    smooth = np.isfinite(kappa)
    k, sg, c = kappa[smooth, None], sigma[smooth, None], cutoff[smooth, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        exponential = k == 0
        safe = np.where(exponential, 1.0, k)
        q = np.where(
            exponential,
            c - sg * np.log1p(-p),
            c + sg * np.expm1(-safe * np.log1p(-p)) / safe,
        )
        q = np.where(sg > 0, q, np.nan)
        smoothed = np.log(q)
    top = tail[smooth, -1:]
    rows[at[smooth], tail_ids[smooth]] = np.where(smoothed > top, top, smoothed)
    total = np.log(np.sum(np.exp(rows), axis=1, keepdims=True))  # each row's largest is 0
    return (rows - total).T, kappa


def psis(log_likelihood, r_eff: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Pareto-smoothed importance sampling (Vehtari et al. 2024) of leave-one-out: the
    normalised log weights (draws, observations) and each observation's Pareto k, from the
    pointwise log likelihood (draws, observations). ArviZ's ``psislw``, column for column,
    without its loop over observations."""
    ll = np.asarray(log_likelihood, dtype=float)
    n = ll.shape[0]
    return _smoothed(-ll, _tail_length(n, r_eff))


def _power_weights(log_component: np.ndarray, alpha: float) -> np.ndarray:
    """Importance weights of the posterior with one component raised to ``alpha``."""
    flat = np.ravel(log_component)
    r_eff = _ess_tail(flat, prob=0.05, relative=True)
    log_w, _ = _smoothed((alpha - 1) * flat[:, None], _tail_length(flat.size, r_eff, both=True))
    w = np.exp(log_w[:, 0])
    return w / w.sum()


def _cjs(x: np.ndarray, weights: np.ndarray) -> float:
    """Cumulative Jensen-Shannon distance between the draws and the reweighted draws."""
    order = np.argsort(x)
    x, weights = x[order], weights[order]
    width = np.diff(x)
    cdf_p = np.linspace(1 / len(x), 1 - 1 / len(x), len(x) - 1)
    cdf_q = np.cumsum(weights / np.sum(weights))[:-1]
    int_p, int_q = np.dot(cdf_p, width), np.dot(cdf_q, width)
    log_p = np.log2(cdf_p, out=np.zeros_like(cdf_p), where=cdf_p != 0)
    log_q = np.log2(cdf_q, out=np.zeros_like(cdf_q), where=cdf_q != 0)
    mid = 0.5 * (cdf_p + cdf_q)
    log_mid = np.log2(mid, out=np.zeros_like(mid), where=mid != 0)
    pq = np.sum(width * (cdf_p * (log_p - log_mid))) + 0.5 / np.log(2) * (int_q - int_p)
    qp = np.sum(width * (cdf_q * (log_q - log_mid))) + 0.5 / np.log(2) * (int_p - int_q)
    return float(np.sqrt((max(0, pq) + max(0, qp)) / (int_p + int_q)))


def power_scale_sensitivity(draws, log_component, alphas=(0.99, 1.01)) -> np.ndarray:
    """Power-scaling sensitivity of each element of ``draws`` (..., chain, draw) to one
    component of the posterior (the log prior or log likelihood summed, (chain, draw)): the
    derivative of the cumulative Jensen-Shannon distance at alpha = 1, by finite
    differences at ``alphas``."""
    low, high = (_power_weights(log_component, a) for a in alphas)
    rows, shape = _rows(draws)
    out = []
    for row in rows:
        x = np.ravel(row)
        cjs_low = max(_cjs(x, low), _cjs(-x, low))
        cjs_high = max(_cjs(x, high), _cjs(-x, high))
        out.append((-cjs_low / np.log2(alphas[0]) + cjs_high / np.log2(alphas[1])) / 2)
    return np.array(out).reshape(shape)
