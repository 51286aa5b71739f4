"""Imbibition and the jamming transition energy E* (seed paper, Eqs. 4 and 5)."""

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._arrays import f64
from .impact import Impact
from .laws import Law


class JammingSolution(NamedTuple):
    """E* [J] (``inf`` where no physical root exists) and whether it was found."""

    E_star: jax.Array
    ok: jax.Array


class Inputs(NamedTuple):
    """What E* depends on besides the law: the law's parameters (a mapping), the impact's
    configuration (SI) and the bed's imbibition prefactor A and jamming fraction phi_c."""

    params: dict
    D: jax.Array
    rho: jax.Array
    sigma: jax.Array
    eta: jax.Array
    d_grain: jax.Array
    rho_grain: jax.Array
    phi: jax.Array
    A: jax.Array
    phi_c: jax.Array

    def impact(self, E) -> Impact:
        """The impact of these inputs at energy ``E``."""
        return Impact(
            E, self.D, self.rho, self.sigma, self.eta, self.d_grain, self.rho_grain, self.phi
        )


class _Bracket(NamedTuple):
    """The regula falsi's state: the bracket [a, b] in ln E, the residual at each end,
    which end was kept last (1: a, -1: b), the iterations so far and the latest point."""

    a: jax.Array
    b: jax.Array
    fa: jax.Array
    fb: jax.Array
    side: jax.Array | int  # 0 at the start
    it: jax.Array | int
    x: jax.Array


def log_imbibed_volume(E, D, rho, sigma, eta, d_grain, A):
    r"""log of the liquid volume imbibed into the bed during impact [log m^3] (Eq. 4).

    .. math:: V_{imb} = 0.058\, A\, (\eta^2 \sigma)^{-1/4} \rho^{1/4} d_g D^{5/4} E^{1/2}

    (Washburn-Lucas; the numerical constant carries the seed paper's SI units.)
    """
    E, D, rho, sigma, eta, d_grain, A = f64(E, D, rho, sigma, eta, d_grain, A)
    return (
        jnp.log(0.058 * A)
        - 0.25 * (2 * jnp.log(eta) + jnp.log(sigma))
        + 0.25 * jnp.log(rho)
        + jnp.log(d_grain)
        + 1.25 * jnp.log(D)
        + 0.5 * jnp.log(E)
    )


def imbibed_volume(E, D, rho, sigma, eta, d_grain, A):
    """V_imb [m^3] (Eq. 4); see :func:`log_imbibed_volume`."""
    return jnp.exp(log_imbibed_volume(E, D, rho, sigma, eta, d_grain, A))


def jamming_ratio(V_sand, V_m, V_imb):
    r"""The packing fraction of grains in the marble, :math:`V_{sand} / (V_m - V_{imb})` (Eq. 5).

    This is the raw form with its pole at :math:`V_m = V_{imb}`; the solver never uses it.
    """
    return V_sand / (V_m - V_imb)


def _raw_residual(x, law, inputs: Inputs):
    r"""The pole-free jamming criterion in log form, as a function of x = ln E.

    Multiplying Eq. 5 through by :math:`V_m - V_{imb}` gives
    :math:`(1 - \phi_c) V_{sand} + \phi_c V_{imb} = \phi_c V_{drop}`; its log difference
    is monotone increasing in E for growing D_c and has no pole.
    """
    i = inputs
    E = jnp.exp(x)
    log_Dc = law.log_diameter(i.params, i.impact(E))
    log_vsand = jnp.log(jnp.pi / 6 * i.d_grain) + 2 * log_Dc
    log_vimb = log_imbibed_volume(E, i.D, i.rho, i.sigma, i.eta, i.d_grain, i.A)
    lhs = jnp.logaddexp(jnp.log1p(-i.phi_c) + log_vsand, jnp.log(i.phi_c) + log_vimb)
    return lhs - jnp.log(i.phi_c * jnp.pi / 6 * i.D**3)


def _residual(x, law, inputs: Inputs):
    """The criterion as the solver sees it: :func:`_raw_residual`, finite everywhere."""
    raw = _raw_residual(x, law, inputs)
    # Far outside the physical range (a sampler's divergent excursion) the terms can
    # overflow; the solver then sees a finite stand-in of slope 1 whose "root" fails the
    # residual check below, so E* is flagged instead of a NaN reaching the linear solve.
    return jnp.where(jnp.isfinite(raw), raw, x - 2 * _X_LIMIT)


def _bracket(inputs: Inputs):
    """A bracket [lo, hi] in ln E with G(lo) < 0 <= G(hi).

    At ``hi`` the imbibition term alone meets the criterion, so G(hi) >= 0; ``lo`` is
    an energy so small (1e-87 J) that neither term is anywhere near it.
    """
    i = inputs
    log_vdrop = jnp.log(jnp.pi / 6 * i.D**3)
    x_imb = 2 * (log_vdrop - log_imbibed_volume(1.0, i.D, i.rho, i.sigma, i.eta, i.d_grain, i.A))
    return jnp.asarray(-_X_LIMIT), jnp.clip(x_imb, -_X_LIMIT + 1.0, _X_LIMIT)


_X_LIMIT = 200.0
X_TOL = 1e-8
# the bracket's width in ln E at which the iteration stops; the Newton step after it squares
# the error: against 50-digit references (benchmarks/stability.py) widths of 1e-6 to 1e-12
# all end within 1.6e-14 of the root, 1e-4 within 6e-12; 1e-8 keeps two decades of margin
MAX_ITERATIONS = 100  # a bound only: 2000 random configurations took at most 8
_NEWTON_STEPS = 1  # then one Newton step polishes to machine precision


def _find_root(law, inputs):
    """Regula falsi with the Illinois rule on the guaranteed bracket, then a Newton step.

    The Illinois rule (halving the residual at an end kept twice in a row) gives
    superlinear convergence while the root stays bracketed; benchmarks/estar_solver.py
    counts its iterations over 2000 random configurations and checks it against 44
    bisections and three Newton steps. Returns ln E* (no gradient: see ``_root``).
    """
    return solve_counted(law, inputs)[0]


def solve_counted(law, inputs):
    """(ln E*, the number of Illinois iterations it took): :func:`_find_root`'s work.
    ``inputs``: an :class:`Inputs` (or the same fields in a tuple)."""
    inputs = Inputs(*inputs)
    lo0, hi0 = _bracket(inputs)

    def unfinished(c: _Bracket):
        return (c.b - c.a > X_TOL) & (c.it < MAX_ITERATIONS)

    def step(c: _Bracket):
        a, b, fa, fb = c.a, c.b, c.fa, c.fb
        x = (a * fb - b * fa) / (fb - fa)
        x = jnp.where(jnp.isfinite(x) & (x > a) & (x < b), x, 0.5 * (a + b))
        fx = _residual(x, law, inputs)
        above = fx > 0
        a_new, b_new = jnp.where(above, a, x), jnp.where(above, x, b)
        fa_new = jnp.where(above, jnp.where(c.side == 1, 0.5 * fa, fa), fx)
        fb_new = jnp.where(above, fx, jnp.where(c.side == -1, 0.5 * fb, fb))
        exact = fx == 0
        a_new, b_new = jnp.where(exact, x, a_new), jnp.where(exact, x, b_new)
        return _Bracket(a_new, b_new, fa_new, fb_new, jnp.where(above, 1, -1), c.it + 1, x)

    start = _Bracket(lo0, hi0, _residual(lo0, law, inputs), _residual(hi0, law, inputs), 0, 0, hi0)
    end = jax.lax.while_loop(unfinished, step, start)

    def newton(_, x):
        g, dg = jax.jvp(lambda y: _residual(y, law, inputs), (x,), (jnp.ones_like(x),))
        step = x - g / dg
        inside = jnp.isfinite(step) & (step >= lo0) & (step <= hi0)
        return jnp.where(inside, step, x)

    return jax.lax.fori_loop(0, _NEWTON_STEPS, newton, end.x), end.it


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _root(law, inputs: Inputs):
    """ln E* as a function of the parameters, differentiable by the implicit function theorem."""
    return _find_root(law, inputs)


@_root.defjvp
def _root_jvp(law, primals, tangents):
    (inputs,), (t_inputs,) = primals, tangents
    x = _root(law, inputs)
    # G(x*(theta), theta) = 0  =>  dx*/dtheta = -(dG/dtheta) / (dG/dx)
    _, dg_dtheta = jax.jvp(lambda i: _residual(x, law, i), (inputs,), (t_inputs,))
    _, dg_dx = jax.jvp(lambda y: _residual(y, law, inputs), (x,), (jnp.ones_like(x),))
    return x, -dg_dtheta / dg_dx


_SAFE = (1e-3, 1e3, 0.07, 1e-3, 1e-4, 2.5e3, 0.6, 1.0, 0.5)  # D ... phi_c, all physical


def _solve_one(law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c):
    given = (D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c)
    valid = (phi_c > 0) & (phi_c < 1) & (A > 0)
    for v in (*given, *params.values()):
        valid = valid & jnp.isfinite(v)
    # parameters without a crater (C = 0: ln D_c = -inf) are invalid too, found before the
    # solve so that their gradient is masked, not 0 * inf
    probe = Impact(jnp.asarray(1e-6), D, rho, sigma, eta, d_grain, rho_grain, phi)
    valid = valid & jnp.isfinite(jax.lax.stop_gradient(law.log_diameter(params, probe)))
    # double where: invalid inputs (a sampler's overflow, phi_c >= 1) are replaced by
    # harmless ones before the solve, and the result is masked after it
    D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = (
        jnp.where(valid, v, s) for v, s in zip(given, _SAFE)
    )
    params = {k: jnp.where(valid, v, 1.0) for k, v in params.items()}
    inputs = Inputs(params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c)
    x = _root(law, inputs)
    finite = jnp.isfinite(x)
    x = jnp.where(finite, x, 0.0)
    fixed = jax.lax.stop_gradient(inputs)
    at = jax.lax.stop_gradient(x)
    residual, slope = jax.jvp(lambda y: _raw_residual(y, law, fixed), (at,), (jnp.ones_like(at),))
    lo, _ = _bracket(fixed)
    # a physical root: the criterion met there, unmet at the bracket's lower end, crossed
    # upward (the smallest root of a criterion growing with E; for beta < 0 the crater
    # shrinks with E and none of this holds), with a finite crater (C = 0 has none)
    ok = valid & finite & (jnp.abs(residual) < 1e-8)
    ok = ok & (_raw_residual(lo, law, fixed) < 0) & (slope > 0)
    ok = ok & jnp.isfinite(law.log_diameter(params, inputs.impact(jnp.exp(at))))
    return jnp.where(ok, jnp.exp(jnp.where(ok, x, 0.0)), jnp.inf), ok


def jamming_energy(law: Law, params, config: Impact, A, phi_c) -> JammingSolution:
    r"""The jamming transition energy E* [J] for each impact configuration (Eq. 5).

    ``config`` is an :class:`Impact` whose energy is ignored (it may be None): the drop
    size and the liquid's and bed's properties. ``params`` holds the law's parameters.

    E* is the smallest E at which the grains entrained by the marble reach the jamming
    packing fraction,

    .. math:: \frac{V_{sand}}{V_m - V_{imb}} = \phi_c, \qquad V_m - V_{imb} > 0,

    with :math:`V_{sand} = \pi d_g D_c^2 / 6` and D_c from ``law``. It is found on the
    pole-free log form (see ``_residual``), which has a single root: regula falsi with
    the Illinois rule on a guaranteed bracket to ``X_TOL`` in ln E (about 4.5 iterations),
    then a safeguarded Newton step. The pole of
    the raw ratio plays no part. Gradients (of any order) come from the implicit function
    theorem through a ``custom_jvp``, never from the iterations; a scalar root needs no
    linear solver, so a sampler's divergent excursion yields a flagged ``inf``, never an
    exception.

    Where no physical root exists (phi_c outside (0, 1), A <= 0, or the solver fails),
    ``E_star`` is ``inf`` with a zero gradient and ``ok`` is False. Inputs broadcast.
    """
    c = config
    D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = f64(
        c.D, c.rho, c.sigma, c.eta, c.d_grain, c.rho_grain, c.phi, A, phi_c
    )
    names = tuple(params)
    values = f64(*[params[n] for n in names]) if len(names) > 1 else (f64(params[names[0]]),)
    arrays = jnp.broadcast_arrays(D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c, *values)
    shape = arrays[0].shape
    flat = [a.reshape(-1) for a in arrays]
    traced = any(isinstance(a, jax.core.Tracer) for a in flat)
    # inside a model's program it is traced with it; called on values (a lab's script, one
    # configuration at a time) it runs one compiled program per law and size, not op by op
    solve = _solver(law, names) if traced else _compiled_solver(law, names)
    E_star, ok = solve(*flat)
    return JammingSolution(E_star.reshape(shape), ok.reshape(shape))


def _solver(law: Law, names: tuple):
    """E* and ok for flat arrays of (D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c,
    *the law's parameters ``names``)."""

    def one(D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c, *vals):
        return _solve_one(
            law, dict(zip(names, vals)), D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c
        )

    return jax.vmap(one)


_COMPILED: dict = {}  # (id of the law, its parameters' names) -> (the law, its jitted solver)


def _compiled_solver(law: Law, names: tuple):
    """:func:`_solver` compiled once per law and parameters (and by JAX per size)."""
    key = (id(law), names)
    if key not in _COMPILED or _COMPILED[key][0] is not law:
        _COMPILED[key] = (law, jax.jit(_solver(law, names)))
    return _COMPILED[key][1]
