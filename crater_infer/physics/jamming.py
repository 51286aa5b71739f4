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


def _initial_guess(args):
    """ln E where the first of the two volume terms alone meets the criterion (G >= 0 there)."""
    law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c = args
    log_vdrop = jnp.log(jnp.pi / 6 * D**3)
    x_imb = 2 * (log_vdrop - log_imbibed_volume(1.0, D, rho, sigma, eta, d_grain, A))

    def log_vsand(x):
        E = jnp.exp(x)
        return 2 * law.log_dc(params, E, D, rho, sigma, eta, rho_grain, phi)

    value, slope = jax.jvp(log_vsand, (x_imb,), (jnp.ones_like(x_imb),))
    target = jnp.log(phi_c) - jnp.log1p(-phi_c) + log_vdrop - jnp.log(jnp.pi / 6 * d_grain)
    safe_slope = jnp.where(slope > 1e-6, slope, 1.0)
    x_sand = jnp.where(slope > 1e-6, x_imb + (target - value) / safe_slope, jnp.inf)
    return jnp.clip(jnp.minimum(x_imb, x_sand), -200.0, 200.0)


_SOLVER = optx.Newton(rtol=1e-12, atol=1e-12)


def _solve_one(law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c):
    valid = (phi_c > 0) & (phi_c < 1) & (A > 0)
    phi_c = jnp.where(valid, phi_c, 0.5)
    A = jnp.where(valid, A, 1.0)
    args = (law, params, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c)
    x0 = jax.lax.stop_gradient(_initial_guess(args))
    sol = optx.root_find(_residual, _SOLVER, x0, args, max_steps=100, throw=False)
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

    with :math:`V_{sand} = \pi d_g D_c^2 / 6` and D_c from ``law``. It is found by
    Newton's method on the pole-free log form (see ``_residual``), from a start on the
    root's high side, so it cannot land on the pole. Gradients come from the implicit
    function theorem (optimistix's implicit adjoint), never from the iterations.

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
