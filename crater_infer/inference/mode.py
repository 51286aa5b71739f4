"""The posterior mode by damped saddle-free Newton, its Laplace covariance and evidence.

The Newton loop runs in NumPy on one compiled program, the potential's value and gradient
at a batch of points (:meth:`Transforms.value_and_grad`): each Hessian is the central
differences of the gradient along every coordinate, one call for all of them. A compiled
Hessian (forward over reverse, inside the loop) costs about twice the gradient's compile
time, and a fit compiles the gradient once for the mode, NUTS's starting points and
refits.
"""

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Mode:
    """The posterior mode in unconstrained space and its Laplace covariance."""

    flat: np.ndarray
    cov: np.ndarray
    potential: float
    iterations: int
    converged: bool
    unravel: callable = field(repr=False)


@dataclass
class Found:
    """What :func:`find_mode` returns."""

    x: np.ndarray
    hessian: np.ndarray
    value: float
    iterations: int
    converged: bool
    cov: np.ndarray
    positive: bool


STEP = 1e-4  # central-difference step, in units of each coordinate's conditional sd


def second_order(value_and_grad, x, h):
    """(value, gradient, Hessian) at ``x`` from one batched call: the gradient at ``x`` and
    at ``x +- h_i e_i``, the Hessian their central differences (symmetrised)."""
    d = x.shape[0]
    shifts = np.diag(h)
    points = np.concatenate([x[None], x + shifts, x - shifts])
    values, grads = value_and_grad(points)
    H = (grads[1 : d + 1] - grads[d + 1 :]) / (2 * h[:, None])
    return float(values[0]), grads[0], 0.5 * (H + H.T)


def _steps(H, x):
    """Difference steps for the next Hessian: ``STEP`` conditional sds where the curvature
    is known and positive, a relative step otherwise."""
    curv = np.abs(np.diag(H)) if H is not None else np.zeros_like(x)
    relative = 1e-5 * (1.0 + np.abs(x))
    with np.errstate(divide="ignore"):
        h = np.where(curv > 0, STEP / np.sqrt(curv), relative)
    return np.clip(h, 1e-9, 1e-2)


def find_mode(value_and_grad, x0, max_iter=200, tol=1e-9) -> Found:
    """Minimise a potential by damped saddle-free Newton; ``value_and_grad(points)`` gives
    its values and gradients at the rows of ``points`` (n, d).

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. A rejected step is damped from the Hessian already at hand.
    """
    x = np.asarray(x0, dtype=np.float64)
    value, g, H = np.inf, np.zeros_like(x), None
    step, lam = np.zeros_like(x), 1e-5
    converged, iterations = False, 0
    # iteration 0 evaluates x0 itself: a zero step from an infinite value, always taken
    for iterations in range(max_iter + 1):
        if iterations > 0:
            decrement = -g @ step
            if not (np.isfinite(decrement) and np.isfinite(value)):
                break
            if decrement < tol:
                converged = True
                break
        trial = x + step
        v, gt, Ht = second_order(value_and_grad, trial, _steps(H, trial))
        if np.isfinite(v) and v <= value + 1e-12 and np.all(np.isfinite(Ht)):
            x, value, g, H = trial, v, gt, Ht
            lam = max(lam / 10, 1e-12)
        else:
            lam *= 10
            if lam > 1e8 or H is None:
                break
        step = _newton(g, H, lam)
    if H is None:
        H = np.full((x.size, x.size), np.nan)
    cov, positive = laplace_cov(H)
    return Found(x, H, value, max(iterations - 1, 0), converged, cov, positive)


def _newton(g, H, lam):
    """The saddle-free Newton step at damping ``lam``."""
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    return -V @ ((V.T @ g) / (np.abs(w) + lam * np.max(np.abs(w)) + 1e-300))


def laplace_cov(H):
    """The inverse of a Hessian made positive definite (eigenvalues floored), and whether
    it was positive definite already."""
    if not np.all(np.isfinite(H)):
        return np.full_like(H, np.nan), False
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    positive = bool(np.all(w > 0))
    floor = np.max(np.abs(w)) * 1e-12
    w = np.where(w > floor, w, np.maximum(np.abs(w), floor))
    return (V / w) @ V.T, positive


def posterior_mode(problem, info, x0=None, data=None) -> Mode:
    """The posterior mode of a problem (or of ``data`` in its place: observations held out)
    and its Laplace covariance (unconstrained space), from ``x0`` or the priors' centre."""
    from jax.flatten_util import ravel_pytree

    flat0, unravel = ravel_pytree(info.z)
    data = problem.data if data is None else data
    start = np.asarray(flat0 if x0 is None else x0, dtype=np.float64)
    found = find_mode(lambda X: info.value_and_grad(X, data, problem.obs), start)
    return Mode(
        found.x,
        found.cov,
        found.value,
        found.iterations,
        found.converged and found.positive,
        unravel,
    )


def laplace_log_evidence(mode: Mode) -> float:
    """Laplace estimate of log p(data): -U(mode) + d/2 log(2 pi) + 1/2 log det(cov)."""
    d = mode.flat.shape[0]
    sign, logdet = np.linalg.slogdet(np.asarray(mode.cov))
    return float(-mode.potential + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet)
