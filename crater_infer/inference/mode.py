"""The posterior mode by damped saddle-free Newton, its Laplace covariance and evidence.

The Newton loop runs in NumPy. Its gradient and Hessian are central differences of the
forward program's log posterior (:meth:`Transforms.log_posterior`) at 1 + 2d + 2d^2
points, one call a step, so a fit compiles no program for its mode; past 21 parameters
they are differences of a compiled gradient (:meth:`Transforms.value_and_grad`) instead.
A compiled Hessian (forward over reverse, inside a loop) took longer to compile than a
whole NUTS kernel.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .pointwise import sites

# How a mode search ends: converged, or one of the ways it fails
CONVERGED = "converged"
NOT_FINITE = "the potential or its gradient is not finite there"
STALLED = "no step lowers the potential any more (the damping ran out)"
OUT_OF_ITERATIONS = "its iterations ran out"
NOT_POSITIVE = "the Hessian at the mode is not positive definite"


@dataclass
class Mode:
    """The posterior mode in unconstrained space and its Laplace covariance; ``outcome``
    says how the search ended (:data:`CONVERGED` or why not), ``converged`` whether it
    found a mode with a positive definite Hessian."""

    flat: np.ndarray
    cov: np.ndarray
    potential: float
    iterations: int
    converged: bool
    unravel: Callable = field(repr=False)
    outcome: str = CONVERGED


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
    outcome: str = CONVERGED


STEP = 1e-4  # central-difference step of gradients, in each coordinate's conditional sd
VALUE_STEP = 3e-3  # of values for the Hessian: less, and their rounding (1e-12 of a sum of
# thousands of terms) shows; more, and their fourth derivative (steps of 1e-3 to 1e-2
# measured against the compiled Hessian: covariances to 1e-7 at 3e-3)
GRADIENT_STEP = 1e-3  # of values for the gradient (the mode to 1e-7 sd of the exact one)


def by_gradients(value_and_grad):
    """(value, gradient, Hessian) at ``x`` from one batched call of ``value_and_grad``:
    the gradient at ``x`` and at ``x +- h_i e_i``, the Hessian their central differences."""

    def second_order(x, h):
        d = x.shape[0]
        shifts = np.diag(h)
        values, grads = value_and_grad(np.concatenate([x[None], x + shifts, x - shifts]))
        H = (grads[1 : d + 1] - grads[d + 1 :]) / (2 * h[:, None])
        return float(values[0]), grads[0], 0.5 * (H + H.T)

    return second_order


def value_points(x, h):
    """The 1 + 2 d + 2 d^2 points of a central-difference gradient and Hessian from values:
    ``x``, ``x +- g_i e_i`` for the gradient (``g = h GRADIENT_STEP / VALUE_STEP``), then
    ``x +- h_i e_i`` and ``x +- h_i e_i +- h_j e_j`` for each pair i < j."""
    shifts, small = np.diag(h), np.diag(h * (GRADIENT_STEP / VALUE_STEP))
    i, j = np.triu_indices(x.shape[0], 1)
    pairs = [x + si * shifts[i] + sj * shifts[j] for si in (1, -1) for sj in (1, -1)]
    return np.concatenate([x[None], x + small, x - small, x + shifts, x - shifts, *pairs])


def from_values(f, h):
    """(gradient, Hessian) from the values ``f`` at :func:`value_points`."""
    d = h.shape[0]
    g = h * (GRADIENT_STEP / VALUE_STEP)
    f0 = f[0]
    gp, gm, fp, fm = (f[1 + n * d : 1 + (n + 1) * d] for n in range(4))
    i, j = np.triu_indices(d, 1)
    k, base = i.size, 1 + 4 * d
    pp, pm, mp, mm = (f[base + n * k : base + (n + 1) * k] for n in range(4))
    H = np.diag((fp - 2 * f0 + fm) / h**2)
    H[i, j] = H[j, i] = (pp - pm - mp + mm) / (4 * h[i] * h[j])
    return (gp - gm) / (2 * g), H


def by_values(potential):
    """(value, gradient, Hessian) at ``x`` from one batched call of ``potential`` at
    :func:`value_points`, with steps of ``VALUE_STEP`` (not ``h``, which is set for
    gradients) conditional sds."""

    def second_order(x, h):
        h = h * (VALUE_STEP / STEP)
        f = potential(value_points(x, h))
        g, H = from_values(f, h)
        return float(f[0]), g, H

    return second_order


def _steps(H, x):
    """Difference steps for the next Hessian: ``STEP`` conditional sds where the curvature
    is known and positive, a relative step otherwise."""
    curv = np.abs(np.diag(H)) if H is not None else np.zeros_like(x)
    relative = 1e-5 * (1.0 + np.abs(x))
    with np.errstate(divide="ignore"):
        h = np.where(curv > 0, STEP / np.sqrt(curv), relative)
    return np.clip(h, 1e-9, 1e-4)


def find_mode(second_order, x0, max_iter=200, tol=1e-9) -> Found:
    """Minimise a potential by damped saddle-free Newton; ``second_order(x, h)`` gives its
    value, gradient and Hessian at ``x`` (:func:`by_values`, :func:`by_gradients`; ``h``
    the difference steps).

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. A rejected step is damped from the Hessian already at hand.
    """
    x = np.asarray(x0, dtype=np.float64)
    value, g, H = np.inf, np.zeros_like(x), None
    step, lam = np.zeros_like(x), 1e-5
    converged, iterations, outcome = False, 0, OUT_OF_ITERATIONS
    # iteration 0 evaluates x0 itself: a zero step from an infinite value, always taken
    for iterations in range(max_iter + 1):
        if iterations > 0:
            decrement = -g @ step
            if not (np.isfinite(decrement) and np.isfinite(value)):
                outcome = NOT_FINITE
                break
            if decrement < tol:
                converged, outcome = True, CONVERGED
                break
        trial = x + step
        with np.errstate(invalid="ignore"):
            v, gt, Ht = second_order(trial, _steps(H, trial))
        if np.isfinite(v) and v <= value + 1e-12 and np.all(np.isfinite(Ht)):
            x, value, g, H = trial, v, gt, Ht
            lam = max(lam / 10, 1e-12)
        else:
            lam *= 10
            if lam > 1e8 or H is None:
                outcome = STALLED if H is not None else NOT_FINITE
                break
        step = _newton(g, H, lam)
    if H is None:
        H = np.full((x.size, x.size), np.nan)
    cov, positive = laplace_cov(H)
    if converged and not positive:
        outcome = NOT_POSITIVE
    return Found(x, H, value, max(iterations - 1, 0), converged, cov, positive, outcome)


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


class Derivatives:
    """The potential's derivatives as the mode finder and NUTS's starting points take them:
    from the forward program's values where a Hessian's 1 + 2 d + 2 d^2 points fill at most one
    call of ``ROWS`` (so a fit compiles no gradient outside NUTS), else from the gradient
    program (or, with ``gradients``, from it in any case: a batch of fits that shares one
    compilation finds each mode in 0.1 s against 0.4 s)."""

    def __init__(self, compiled_model, data, obs, gradients=False):
        self.compiled_model, self.data, self.obs, self.gradients = (
            compiled_model,
            data,
            obs,
            gradients,
        )
        self.by_values = self._by_values(compiled_model.unravel_size)
        # (value, gradient, Hessian) at x, given the gradients' difference steps h
        if self.by_values:
            self.second_order = by_values(self.potential)
        else:
            self.second_order = by_gradients(lambda X: compiled_model.value_and_grad(X, data, obs))

    def _by_values(self, d: int) -> bool:
        """Whether a Hessian in ``d`` coordinates comes from values (its points fill one
        call; a wide campaign's would take a few)."""
        from .transforms import ROWS

        return not self.gradients and 1 + 2 * d + 2 * d * d <= ROWS

    def restricted(self, keep, base):
        """``second_order`` in the coordinates ``keep`` (a mask), the others at ``base``'s."""

        def embed(X):
            full = np.repeat(base[None], np.atleast_2d(X).shape[0], axis=0)
            full[:, keep] = X
            return full

        if self._by_values(int(keep.sum())):
            return by_values(lambda X: self.potential(embed(X)))

        def value_and_grad(X):
            v, g = self.compiled_model.value_and_grad(embed(X), self.data, self.obs)
            return v, np.asarray(g)[:, keep]

        return by_gradients(value_and_grad)

    def potential(self, X):
        return -self.compiled_model.log_posterior(X, self.data, self.obs)

    def first_order(self, X, cov):
        """Values (n,) and gradients (n, d) at the rows of ``X``; ``cov`` the Laplace
        covariance, whose conditional sds scale the difference steps."""
        X = np.atleast_2d(X)
        if not self.by_values:
            return self.compiled_model.value_and_grad(X, self.data, self.obs)
        d = X.shape[1]
        h = GRADIENT_STEP / np.sqrt(np.abs(np.diag(np.linalg.inv(cov))))
        shifts = np.diag(h)
        points = np.concatenate([np.concatenate([x[None], x + shifts, x - shifts]) for x in X])
        f = self.potential(points).reshape(X.shape[0], 2 * d + 1)
        return f[:, 0], (f[:, 1 : d + 1] - f[:, d + 1 :]) / (2 * h)


def posterior_mode(problem, compiled_model, x0=None, data=None, gradients=False) -> Mode:
    """The posterior mode of a problem (or of ``data`` in its place: observations held out)
    and its Laplace covariance (unconstrained space), from ``x0`` or the priors' centre
    (``gradients``: as :class:`Derivatives` takes it).

    With errors in variables the joint posterior has no mode: each latent true input can
    take up its impact's residual, so the density grows without bound as the scatter goes
    to zero (a search ended at sigma_Dc = 2e-4 for a true 0.05, and NUTS in the metric
    there took 1,023 leapfrog steps an iteration). The point is then the mode of the
    constants with every true input at its measured value, and the covariance the inverse
    of the whole posterior's Hessian there: a point in the bulk, and the local shape.
    """
    from jax.flatten_util import ravel_pytree

    flat0, unravel = ravel_pytree(compiled_model.z)
    start = np.asarray(flat0 if x0 is None else x0, dtype=np.float64)
    data = problem.data if data is None else data
    derivatives = Derivatives(compiled_model, data, problem.obs, gradients)
    latent = np.zeros(start.size, dtype=bool)
    for name, (where, _) in sites(compiled_model.z).items():
        latent[where] = name in LATENT_INPUTS
    if latent.any():
        found = _at_measured_inputs(derivatives, start, latent)
    else:
        found = find_mode(derivatives.second_order, start)
    converged = found.converged and found.positive
    return Mode(
        found.x, found.cov, found.value, found.iterations, converged, unravel, found.outcome
    )


LATENT_INPUTS = ("D_z", "h_z")
"""The sites of errors in variables: the standard normal offsets of each drop's true size
and each release height from the measured ones."""


def _at_measured_inputs(derivatives, start, latent) -> Found:
    """The mode over the constants with the latent inputs' offsets at zero, and the whole
    posterior's Hessian and covariance there."""
    keep, x = ~latent, np.where(latent, 0.0, start)
    sub = find_mode(derivatives.restricted(keep, x), start[keep])
    x[keep] = sub.x
    # the Hessian by differences of relative steps, then of steps scaled by its curvature
    _, _, H = derivatives.second_order(x, _steps(None, x))
    value, _, H = derivatives.second_order(x, _steps(H, x))
    cov, positive = laplace_cov(H)
    outcome = NOT_POSITIVE if sub.converged and sub.positive and not positive else sub.outcome
    return Found(
        x, H, value, sub.iterations, sub.converged, cov, positive and sub.positive, outcome
    )


def laplace_log_evidence(mode: Mode) -> float:
    """Laplace estimate of log p(data): -U(mode) + d/2 log(2 pi) + 1/2 log det(cov)."""
    d = mode.flat.shape[0]
    sign, logdet = np.linalg.slogdet(np.asarray(mode.cov))
    return float(-mode.potential + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet)
