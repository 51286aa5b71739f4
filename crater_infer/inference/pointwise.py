"""The likelihood of each observation, and new observations, in NumPy from the forward
program's locations, scales and logits (:mod:`crater_infer.models.forward`).

Cheaper here than compiled: a handful of array operations over values the forward
program computed once, with no gradient. The densities are those of the NumPyro model's
observation sites (a log-normal or log-Student-t size, a Bernoulli label), which a test
holds equal to NumPyro's.
"""

import math

import numpy as np

LOG_2PI = math.log(2 * math.pi)


def log_likelihood(block: str, y, loc=None, scale=None, logits=None, spec=None):
    """log p(y | the forecast) of each observation (the last axis), for every draw."""
    y = np.asarray(y, dtype=float)
    if block == "morphology":
        logits = np.asarray(logits)
        return y * logits - np.logaddexp(0.0, logits)
    log_y = np.log(y)
    r = (log_y - loc) / scale
    if spec is not None and spec.likelihood == "student":
        nu = spec.nu
        norm = math.lgamma((nu + 1) / 2) - math.lgamma(nu / 2) - 0.5 * math.log(nu * math.pi)
        return norm - np.log(scale) - (nu + 1) / 2 * np.log1p(r * r / nu) - log_y
    return -0.5 * r * r - np.log(scale) - 0.5 * LOG_2PI - log_y


def new_observations(block: str, rng, loc=None, scale=None, logits=None, spec=None):
    """A new observation of each (draw, observation): a size with the fitted scatter, or
    a label drawn with its probability of lying below E*."""
    if block == "morphology":
        logits = np.asarray(logits)
        below = np.exp(-np.logaddexp(0.0, -logits))  # the logistic function, overflow-free
        return (rng.random(logits.shape) < below).astype(np.int64)
    loc = np.asarray(loc)
    if spec is not None and spec.likelihood == "student":
        noise = rng.standard_t(spec.nu, loc.shape)
    else:
        noise = rng.standard_normal(loc.shape)
    with np.errstate(over="ignore"):  # a draw from a wide prior may pass float64's range
        return np.exp(loc + np.asarray(scale) * noise)


def prior_samples(names, priors: dict, n: int, rng) -> dict:
    """``n`` draws of each named parameter from its prior (fixed ones left out)."""
    out = {}
    for name in names:
        spec = priors[name]
        kind = spec["dist"]
        if kind == "lognormal":
            with np.errstate(over="ignore"):
                out[name] = np.exp(rng.normal(spec["loc"], spec["scale"], n))
        elif kind == "normal":
            out[name] = rng.normal(spec["loc"], spec["scale"], n)
        elif kind == "uniform":
            out[name] = rng.uniform(spec["low"], spec["high"], n)
        elif kind == "halfnormal":
            out[name] = np.abs(rng.normal(0.0, spec["scale"], n))
        elif kind == "truncnormal":
            out[name] = _truncated_normal(spec, n, rng)
    return out


def _truncated_normal(spec, n, rng):
    """Draws of a normal truncated to [low, high], by rejection (the truncation keeps at
    least a part in a thousand of the mass: a prior, not a tail)."""
    kept = np.empty(0)
    for _ in range(10_000):
        x = rng.normal(spec["loc"], spec["scale"], max(n, 64))
        kept = np.concatenate([kept, x[(x >= spec["low"]) & (x <= spec["high"])]])
        if kept.size >= n:
            return kept[:n]
    raise ValueError("the truncated normal prior keeps almost none of its normal's mass")


def log_prior_density(spec: dict, x):
    """The log density of a prior at ``x`` (NumPy arrays; -inf outside its support): the
    NumPyro distribution's ``log_prob``, without compiling anything."""
    x = np.asarray(x, dtype=float)
    kind = spec["dist"]
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "lognormal":
            z = (np.log(x) - spec["loc"]) / spec["scale"]
            out = -0.5 * z * z - math.log(spec["scale"]) - 0.5 * LOG_2PI - np.log(x)
            return np.where(x > 0, out, -np.inf)
        if kind == "normal":
            z = (x - spec["loc"]) / spec["scale"]
            return -0.5 * z * z - math.log(spec["scale"]) - 0.5 * LOG_2PI
        if kind == "uniform":
            inside = (x >= spec["low"]) & (x <= spec["high"])
            return np.where(inside, -math.log(spec["high"] - spec["low"]), -np.inf)
        if kind == "halfnormal":
            z = x / spec["scale"]
            out = math.log(2.0) - 0.5 * z * z - math.log(spec["scale"]) - 0.5 * LOG_2PI
            return np.where(x >= 0, out, -np.inf)
        if kind == "truncnormal":
            m, s = spec["loc"], spec["scale"]
            mass = _ndtr((spec["high"] - m) / s) - _ndtr((spec["low"] - m) / s)
            z = (x - m) / s
            out = -0.5 * z * z - math.log(s) - 0.5 * LOG_2PI - math.log(mass)
            return np.where((x >= spec["low"]) & (x <= spec["high"]), out, -np.inf)
    raise ValueError(f"no density for a {kind} prior")


def _ndtr(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def _softplus(x):
    return np.logaddexp(0.0, x)


def sites(z: dict) -> dict:
    """Each sampled site's slice and shape in the flat unconstrained vector (the sites in
    sorted order, as ``jax.flatten_util.ravel_pytree`` lays a dict out)."""
    out, start = {}, 0
    for name in sorted(z):
        shape = np.shape(z[name])
        size = int(np.prod(shape, dtype=int))
        out[name] = (slice(start, start + size), shape)
        start += size
    return out


def _interval(spec):
    if spec["dist"] in ("uniform", "truncnormal"):
        return spec["low"], spec["high"]
    return None


def unconstrain(values: dict, priors: dict, z: dict) -> np.ndarray:
    """Flat unconstrained vectors (draws, d) of constrained draws (each site's NumPyro
    bijection inverted: log for a positive prior, the logit of an interval's fraction)."""
    layout = sites(z)
    n = np.shape(next(iter(values.values())))[0]
    flat = np.empty((n, sum(s.stop - s.start for s, _ in layout.values())))
    for name, (where, _) in layout.items():
        x = np.asarray(values[name], dtype=float).reshape(n, -1)
        spec = priors.get(name, {"dist": "normal"})
        bounds = _interval(spec)
        if bounds is not None:
            f = (x - bounds[0]) / (bounds[1] - bounds[0])
            flat[:, where] = np.log(f) - np.log1p(-f)
        elif spec["dist"] in ("lognormal", "halfnormal"):
            flat[:, where] = np.log(x)
        else:
            flat[:, where] = x
    return flat


def constrain(flat, priors: dict, z: dict) -> dict:
    """Constrained values of flat unconstrained vectors (draws, d), each site of its own
    shape: the inverse of :func:`unconstrain` (NumPyro's bijections: exp for a positive
    prior, the logistic function onto an interval)."""
    flat = np.atleast_2d(np.asarray(flat, dtype=float))
    out = {}
    for name, (where, shape) in sites(z).items():
        u = flat[:, where]
        spec = priors.get(name, {"dist": "normal"})
        bounds = _interval(spec)
        with np.errstate(over="ignore"):
            if bounds is not None:
                x = bounds[0] + (bounds[1] - bounds[0]) * np.exp(-_softplus(-u))
            elif spec["dist"] in ("lognormal", "halfnormal"):
                x = np.exp(u)
            else:
                x = u
        out[name] = x.reshape((flat.shape[0], *shape))
    return out


def log_jacobian(flat, priors: dict, z: dict) -> np.ndarray:
    """log |d constrained / d unconstrained| of flat vectors (draws, d), summed per draw."""
    flat = np.atleast_2d(flat)
    out = np.zeros(flat.shape[0])
    for name, (where, _) in sites(z).items():
        u = flat[:, where]
        spec = priors.get(name, {"dist": "normal"})
        bounds = _interval(spec)
        if bounds is not None:
            out += np.sum(math.log(bounds[1] - bounds[0]) - _softplus(-u) - _softplus(u), axis=1)
        elif spec["dist"] in ("lognormal", "halfnormal"):
            out += np.sum(u, axis=1)
    return out
