"""The posterior mode by damped saddle-free Newton, its Laplace covariance and evidence."""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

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


class _Search(NamedTuple):
    """The mode finder's state: the point, its value, gradient, Hessian and Newton step at
    damping ``lam``, the iterations taken, and whether it has finished and converged."""

    x: jax.Array
    value: jax.Array
    grad: jax.Array
    hessian: jax.Array
    step: jax.Array
    lam: jax.Array
    iterations: jax.Array
    finished: jax.Array
    converged: jax.Array


class Found(NamedTuple):
    """What :func:`find_mode` returns."""

    x: jax.Array
    hessian: jax.Array
    value: jax.Array
    iterations: jax.Array
    converged: jax.Array
    cov: jax.Array
    positive: jax.Array


def find_mode(potential, x0, args=(), max_iter=200, tol=1e-9) -> Found:
    """Minimise ``potential`` (a function of a flat vector) by damped saddle-free Newton.

    Each step solves with the Hessian's eigenvalues replaced by their absolute values
    plus a damping ``lam`` (Levenberg-Marquardt), so it is affine invariant where the
    posterior is Gaussian (a tiny exponent sd is no harder than a large one) and safe
    where it is not. ``potential(x, *args)``. The whole iteration is one traceable
    loop (``jax.lax.while_loop``): under ``jax.jit``, or as a compiled program with the
    data as arguments (:meth:`Transforms.mode_program`), it runs without returning to
    Python. The Hessian is evaluated at one place in the loop (a rejected step is damped
    from the Hessian already at hand), so the compiled program holds one copy of it.
    """
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    no, zero = jnp.asarray(False), jnp.zeros_like(x0)
    # iteration 0 evaluates x0 itself: a zero step from an infinite value, always taken
    start = _Search(
        x0,
        jnp.asarray(jnp.inf),
        zero,
        jnp.zeros((x0.size, x0.size)),
        zero,
        jnp.asarray(1e-5),
        jnp.asarray(0),
        no,
        no,
    )

    def unfinished(c):
        return ~c.finished & (c.iterations <= max_iter)

    def iteration(c):
        decrement = -c.grad @ c.step
        started = c.iterations > 0
        finite = jnp.isfinite(decrement) & jnp.isfinite(c.value)
        converged = started & finite & (decrement < tol)
        stop = started & ~finite | converged

        def attempt(_):
            value, g, H = _second_order(potential, c.x + c.step, args)
            accept = jnp.isfinite(value) & (value <= c.value + 1e-12)
            lam = jnp.where(accept, jnp.maximum(c.lam / 10, 1e-12), c.lam * 10)
            taken = (c.x + c.step, value, g, H)
            x, value, g, H = jax.tree.map(
                lambda a, b: jnp.where(accept, a, b), taken, (c.x, c.value, c.grad, c.hessian)
            )
            return x, value, g, H, _newton(g, H, lam), lam, ~accept & (lam > 1e8)

        def keep(_):
            return c.x, c.value, c.grad, c.hessian, c.step, c.lam, ~no

        x, value, g, H, step, lam, done = jax.lax.cond(stop, keep, attempt, None)
        return _Search(x, value, g, H, step, lam, c.iterations + 1, done, converged)

    c = jax.lax.while_loop(unfinished, iteration, start)
    cov, positive = laplace_cov(c.hessian)
    return Found(c.x, c.hessian, c.value, c.iterations - 1, c.converged, cov, positive)


def _second_order(potential, x, args):
    """(value, gradient, Hessian) of ``potential`` at ``x``."""
    grad = jax.grad(potential)
    return potential(x, *args), grad(x, *args), jax.jacfwd(grad)(x, *args)


def _newton(g, H, lam):
    """The saddle-free Newton step at damping ``lam``."""
    w, V = jnp.linalg.eigh(0.5 * (H + H.T))
    return -V @ ((V.T @ g) / (jnp.abs(w) + lam * jnp.max(jnp.abs(w)) + 1e-300))


def newton_step(potential, x, lam, args):
    """The Newton step of ``potential`` at ``x``: (value, gradient, Hessian, step)."""
    value, g, H = _second_order(potential, x, args)
    return value, g, H, _newton(g, H, lam)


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
