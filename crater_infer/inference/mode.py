"""The posterior mode by damped saddle-free Newton, its Laplace covariance and evidence."""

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


def find_mode(potential, x0, args=(), max_iter=200, tol=1e-9) -> tuple:
    """Minimise ``potential`` (a function of a flat vector) by damped saddle-free Newton.

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. ``potential(x, *args)``. The whole iteration is one traceable
    loop (``jax.lax.while_loop``): under ``jax.jit``, or as a compiled program with the
    data as arguments (:meth:`Transforms.mode_program`), it runs without returning to
    Python. Returns (x, H, value, iterations, converged, covariance, positive definite).
    """
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    lam0 = jnp.asarray(1e-6)
    fx, g, H, step = newton_step(potential, x0, lam0, args)
    # (x, value, gradient, Hessian, step, lam, iterations, finished, converged)
    no = jnp.asarray(False)
    start = (x0, fx, g, H, step, lam0, jnp.asarray(0), no, no)

    def unfinished(c):
        return ~c[7] & (c[6] < max_iter)

    def iteration(c):
        x, fx, g, H, step, lam, it, _, _ = c
        it = it + 1
        decrement = -g @ step
        converged = jnp.isfinite(decrement) & (decrement < tol)
        stop = ~jnp.isfinite(decrement) | converged

        def attempt(_):
            new = newton_step(potential, x + step, lam / 10, args)
            accept = jnp.isfinite(new[0]) & (new[0] <= fx + 1e-12)

            def take(_):
                return (x + step, *new, jnp.maximum(lam / 10, 1e-12), no)

            def damp(_):
                lam_up = lam * 10
                again = newton_step(potential, x, lam_up, args)
                return (x, *again, lam_up, lam_up > 1e8)

            return jax.lax.cond(accept, take, damp, None)

        def keep(_):
            return (x, fx, g, H, step, lam, ~no)

        x, fx, g, H, step, lam, done = jax.lax.cond(stop, keep, attempt, None)
        return (x, fx, g, H, step, lam, it, done, converged)

    x, fx, g, H, step, lam, it, _, converged = jax.lax.while_loop(unfinished, iteration, start)
    cov, positive = laplace_cov(H)
    return x, H, fx, it, converged, cov, positive


def newton_step(potential, x, lam, args):
    """The Newton step of ``potential`` at ``x``: (value, gradient, Hessian, step)."""
    grad = jax.grad(potential)
    H = jax.jacfwd(grad)(x, *args)
    g = grad(x, *args)
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    step = -V @ ((V.T @ g) / (jnp.abs(w) + lam * jnp.max(jnp.abs(w)) + 1e-300))
    return potential(x, *args), g, H, step


def laplace_cov(H):
    """The inverse of a Hessian made positive definite (eigenvalues floored), and whether
    it was positive definite already."""
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    positive = jnp.all(w > 0)
    floor = jnp.max(jnp.abs(w)) * 1e-12
    w = jnp.where(w > floor, w, jnp.maximum(jnp.abs(w), floor))
    return (V / w) @ V.T, positive


def posterior_mode(problem, info) -> Mode:
    """The posterior mode of a problem and its Laplace covariance (unconstrained space)."""
    flat0, unravel = ravel_pytree(info.z)
    program = info.mode_program(problem.data, problem.obs)
    x, H, fx, it, converged, cov, pd = program(flat0, (problem.data, problem.obs))
    return Mode(x, cov, float(fx), int(it), bool(converged) and bool(pd), unravel)


def laplace_log_evidence(mode: Mode) -> float:
    """Laplace estimate of log p(data): -U(mode) + d/2 log(2 pi) + 1/2 log det(cov)."""
    d = mode.flat.shape[0]
    sign, logdet = jnp.linalg.slogdet(mode.cov)
    return float(-mode.potential + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet)
