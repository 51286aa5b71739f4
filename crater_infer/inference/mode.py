"""The posterior mode by damped saddle-free Newton, its Laplace covariance and evidence."""

import functools
import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree


@dataclass
class Mode:
    """The posterior mode in unconstrained space and its Laplace covariance."""

    flat: jax.Array
    cov: jax.Array
    potential: float
    iterations: int
    converged: bool
    unravel: callable = field(repr=False)


def find_mode(potential, x0, args=(), max_iter=200, tol=1e-9, *, terms=None) -> tuple:
    """Minimise ``potential`` (a function of a flat vector) by damped saddle-free Newton.

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. ``potential(x, *args)``; ``args`` are traced, so one compilation
    serves every data set of the same shapes. ``terms(x, lam, args)`` is the compiled
    step (by default :func:`newton_step` of ``potential`` under ``jax.jit``), kept by the
    caller to reuse it. Returns (x, H, value, iterations, converged).
    """
    _newton_terms = terms or jax.jit(functools.partial(newton_step, potential))
    x = jnp.asarray(x0, dtype=jnp.float64)
    lam, converged, it = 1e-6, False, 0
    fx, g, H, step = _newton_terms(x, lam, args)
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        decrement = float(-g @ step)
        if not math.isfinite(decrement):
            break
        if decrement < tol:
            converged = True
            break
        f_new, g_new, H_new, step_new = _newton_terms(x + step, lam / 10, args)
        if bool(jnp.isfinite(f_new)) and float(f_new) <= float(fx) + 1e-12:
            x, fx, g, H, step = x + step, f_new, g_new, H_new, step_new
            lam = max(lam / 10, 1e-12)
        else:
            lam *= 10
            if lam > 1e8:
                break
            fx, g, H, step = _newton_terms(x, lam, args)
    return x, H, float(fx), it, converged


def newton_step(potential, x, lam, args):
    """The Newton step of ``potential`` at ``x``: (value, gradient, Hessian, step)."""
    grad = jax.grad(potential)
    H = jax.jacfwd(grad)(x, *args)
    g = grad(x, *args)
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    step = -V @ ((V.T @ g) / (jnp.abs(w) + lam * jnp.max(jnp.abs(w)) + 1e-300))
    return potential(x, *args), g, H, step


def laplace_cov(H):
    """The inverse of a Hessian made positive definite (eigenvalues floored)."""
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    positive = bool(jnp.all(w > 0))
    floor = jnp.max(jnp.abs(w)) * 1e-12
    w = jnp.where(w > floor, w, jnp.maximum(jnp.abs(w), floor))
    return (V / w) @ V.T, positive


def posterior_mode(problem, info) -> Mode:
    """The posterior mode of a problem and its Laplace covariance (unconstrained space)."""
    flat0, unravel = ravel_pytree(info.z)
    x, H, fx, it, converged = find_mode(
        info.flat_potential,
        flat0,
        (problem.data, problem.obs),
        terms=info.newton(problem.data, problem.obs),
    )
    cov, pd = laplace_cov(H)
    return Mode(x, cov, fx, it, converged and pd, unravel)


def laplace_log_evidence(mode: Mode) -> float:
    """Laplace estimate of log p(data): -U(mode) + d/2 log(2 pi) + 1/2 log det(cov)."""
    d = mode.flat.shape[0]
    sign, logdet = jnp.linalg.slogdet(mode.cov)
    return float(-mode.potential + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet)
