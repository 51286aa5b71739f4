"""Imbibition and the jamming transition energy E* (seed paper, Eqs. 4 and 5)."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optimistix as optx

from ._arrays import f64
from .laws import Law


class JammingSolution(NamedTuple):
    """E* [J] (``inf`` where no physical root exists) and whether it was found."""

    E_star: jax.Array
    ok: jax.Array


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


def _residual(x, args):
    r"""The pole-free jamming criterion in log form, as a function of x = ln E.

    Multiplying Eq. 5 through by :math:`V_m - V_{imb}` gives
    :math:`(1 - \phi_c) V_{sand} + \phi_c V_{imb} = \phi_c V_{drop}`; its log difference
    is monotone increasing in E for growing D_c and has no pole.
    """
    law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = args
    E = jnp.exp(x)
    log_dc = law.log_dc(params, E, D, rho, sigma, eta, rho_grain, phi)
    log_vsand = jnp.log(jnp.pi / 6 * d_grain) + 2 * log_dc
    log_vimb = log_imbibed_volume(E, D, rho, sigma, eta, d_grain, A)
    lhs = jnp.logaddexp(jnp.log1p(-phi_c) + log_vsand, jnp.log(phi_c) + log_vimb)
    return lhs - jnp.log(phi_c * jnp.pi / 6 * D**3)


def _bracket(args):
    """A bracket [lo, hi] in ln E with G(lo) < 0 <= G(hi).

    At ``hi`` the imbibition term alone meets the criterion, so G(hi) >= 0; ``lo`` is
    an energy so small (1e-87 J) that neither term is anywhere near it.
    """
    law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = args
    log_vdrop = jnp.log(jnp.pi / 6 * D**3)
    x_imb = 2 * (log_vdrop - log_imbibed_volume(1.0, D, rho, sigma, eta, d_grain, A))
    return jnp.asarray(-_X_LIMIT), jnp.clip(x_imb, -_X_LIMIT + 1.0, _X_LIMIT)


_X_LIMIT = 200.0
# Bisection narrows the bracket to 1e-3 in ln E (about 18 halvings): Newton's method alone
# can cycle where G changes curvature (the spreading law's capillary-viscous crossover).
_BISECTION = optx.Bisection(rtol=0.0, atol=1e-3, flip=False)  # G increases with E
_SOLVER = optx.Newton(rtol=1e-12, atol=1e-12)


def _solve_one(law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c):
    valid = (phi_c > 0) & (phi_c < 1) & (A > 0)
    phi_c = jnp.where(valid, phi_c, 0.5)
    A = jnp.where(valid, A, 1.0)
    args = (law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c)
    fixed = jax.lax.stop_gradient(args[1:])
    lo, hi = _bracket((law, *fixed))
    coarse = optx.root_find(_residual, _BISECTION, 0.5 * (lo + hi), (law, *fixed),
                            options={"lower": lo, "upper": hi}, max_steps=64, throw=False)
    x0 = jax.lax.stop_gradient(coarse.value)
    sol = optx.root_find(_residual, _SOLVER, x0, args, max_steps=50, throw=False)
    x = sol.value
    finite = jnp.isfinite(x)
    x = jnp.where(finite, x, 0.0)
    ok = valid & finite & (sol.result == optx.RESULTS.successful)
    ok = ok & (jnp.abs(_residual(x, args)) < 1e-8)
    return jnp.where(ok, jnp.exp(jnp.where(ok, x, 0.0)), jnp.inf), ok


def jamming_energy(
    law: Law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c
) -> JammingSolution:
    r"""The jamming transition energy E* [J] for each impact configuration (Eq. 5).

    E* is the smallest E at which the grains entrained by the marble reach the jamming
    packing fraction,

    .. math:: \frac{V_{sand}}{V_m - V_{imb}} = \phi_c, \qquad V_m - V_{imb} > 0,

    with :math:`V_{sand} = \pi d_g D_c^2 / 6` and D_c from ``law``. It is found on the
    pole-free log form (see ``_residual``), which has a single root: bisection
    (optimistix) on a guaranteed bracket to 1e-3 in ln E, then Newton's method to 1e-12.
    The pole of the raw ratio lies outside the bracket's reach by construction. Gradients
    come from the implicit function theorem (optimistix's implicit adjoint on the Newton
    solve), never from the iterations.

    Where no physical root exists (phi_c outside (0, 1), A <= 0, or the solver fails),
    ``E_star`` is ``inf`` with a zero gradient and ``ok`` is False. Inputs broadcast.
    """
    D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = f64(
        D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c
    )
    names = tuple(params)
    values = f64(*[params[n] for n in names]) if len(names) > 1 else (f64(params[names[0]]),)
    arrays = jnp.broadcast_arrays(D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c, *values)
    shape = arrays[0].shape
    flat = [a.reshape(-1) for a in arrays]

    def one(D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c, *vals):
        return _solve_one(
            law, dict(zip(names, vals)), D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c
        )

    E_star, ok = jax.vmap(one)(*flat)
    return JammingSolution(E_star.reshape(shape), ok.reshape(shape))
