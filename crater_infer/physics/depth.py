"""Crater depth and the energy conversion coefficient."""

from ._arrays import f64, jnp


def crater_depth(Dc, alpha):
    r"""Crater depth, rim to floor [m]: :math:`d_c = \alpha D_c`."""
    Dc, alpha = f64(Dc, alpha)
    return alpha * Dc


def energy_conversion(D, Dc):
    r"""Fraction of the impact energy that ejects grains: :math:`f = D^2 / D_c^2` (seed paper)."""
    D, Dc = f64(D, Dc)
    return jnp.exp(2 * (jnp.log(D) - jnp.log(Dc)))
