"""Impact kinematics: mass, energy, velocity from release height, dimensionless groups.

All functions take SI arrays and broadcast.
"""

from functools import lru_cache

import numpy as np

from ..base.paths import data_dir
from ._arrays import f64, namespace

G = 9.81  # gravitational acceleration [m/s^2]
RHO_WATER = 998.2  # [kg/m^3], the liquid of the terminal-velocity table


@lru_cache(maxsize=1)
def _terminal_velocity_table():
    """(ln D, ln U_t, the monotone cubic's coefficients on each interval): the Gunn &
    Kinzer (1949) table, read on first use.

    Extended below 0.078 mm by Stokes' law (U_t ~ D^2) and above 5.8 mm (where drops
    break up) by a constant.
    """
    gk = np.loadtxt(
        data_dir() / "gunn_kinzer_1949_terminal_velocity.csv",
        delimiter=",",
        comments="#",
        skiprows=5,
    )
    log_d = np.log(np.concatenate([[1e-7], gk[:, 0] * 1e-3, [1.0]]))
    log_ut = np.log(
        np.concatenate([[gk[0, 1] * (1e-7 / (gk[0, 0] * 1e-3)) ** 2], gk[:, 1], [gk[-1, 1]]])
    )
    return log_d, log_ut, _pchip_coefficients(log_d, log_ut, _pchip_slopes(log_d, log_ut))


def _pchip_slopes(x, y):
    """The slopes at the knots of the monotone cubic through (x, y) (Fritsch & Carlson
    1980, as SciPy's PchipInterpolator takes them): the weighted harmonic mean of the two
    secants where they have one sign, zero where they differ, one-sided at the ends."""
    h, secant = np.diff(x), np.diff(y) / np.diff(x)
    slopes = np.zeros_like(y)
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    same = secant[:-1] * secant[1:] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = (w1 + w2) / (w1 / secant[:-1] + w2 / secant[1:])
    slopes[1:-1] = np.where(same, mean, 0.0)
    for end, (i, j) in ((0, (0, 1)), (-1, (-1, -2))):  # the three-point end rule, limited
        d = ((2 * h[i] + h[j]) * secant[i] - h[i] * secant[j]) / (h[i] + h[j])
        if np.sign(d) != np.sign(secant[i]):
            d = 0.0
        elif np.sign(secant[i]) != np.sign(secant[j]) and abs(d) > 3 * abs(secant[i]):
            d = 3 * secant[i]
        slopes[end] = d
    return slopes


def _pchip_coefficients(x, y, slopes):
    """(c1, c2, c3) of the cubic on each interval, y_i + t (c1 + t (c2 + t c3)) at
    t = x - x_i (the nested form: a flat piece is flat to the bit)."""
    h, secant = np.diff(x), np.diff(y) / np.diff(x)
    c2 = (3 * secant - 2 * slopes[:-1] - slopes[1:]) / h
    c3 = (slopes[:-1] + slopes[1:] - 2 * secant) / h**2
    return slopes[:-1], c2, c3


def _pchip(x, knots, values, coefficients, xp):
    """The monotone cubic's value at ``x``, held at the end values outside the knots."""
    c1, c2, c3 = (xp.asarray(c) for c in coefficients)
    knots, values = xp.asarray(knots), xp.asarray(values)
    x = xp.clip(x, knots[0], knots[-1])
    i = xp.clip(xp.searchsorted(knots, x, side="right") - 1, 0, knots.shape[0] - 2)
    dx = x - knots[i]
    return values[i] + dx * (c1[i] + dx * (c2[i] + dx * c3[i]))


def drop_mass(D, rho):
    r"""Mass of a spherical drop [kg]: :math:`m = \rho \pi D^3 / 6`."""
    D, rho = f64(D, rho)
    xp = namespace(D)
    return rho * xp.pi * D**3 / 6


def impact_energy(U, D, rho):
    r"""Kinetic energy at impact [J]: :math:`E = \tfrac12 m U^2`."""
    U, D, rho = f64(U, D, rho)
    return 0.5 * drop_mass(D, rho) * U**2


def velocity_from_energy(E, D, rho):
    r"""Impact velocity [m/s] of a drop of energy E [J]: :math:`U = \sqrt{2E/m}`."""
    E, D, rho = f64(E, D, rho)
    xp = namespace(E)
    return xp.sqrt(2 * E / drop_mass(D, rho))


def terminal_velocity(D, rho=RHO_WATER):
    r"""Terminal fall velocity in still air [m/s] of a drop of diameter D [m].

    The monotone cubic (Fritsch & Carlson 1980) through Gunn & Kinzer (1949, Table 2) in
    ln D and ln U_t, for water drops 0.078 to 5.8 mm, extended by Stokes' law below and by
    a constant above. Its slope is continuous, so the energy of a release height has a
    continuous gradient in D (a linear interpolation's kinks at the table's diameters
    stall NUTS where drop sizes are latent). A liquid of
    another density is scaled with quadratic drag at the same drag coefficient,
    :math:`U_t \propto \sqrt{\rho}` (an approximation: drop shape depends on surface
    tension too).
    """
    D, rho = f64(D, rho)
    xp = namespace(D)
    knots, values, coefficients = _terminal_velocity_table()
    log_ut = _pchip(xp.log(D), knots, values, coefficients, xp)
    return xp.exp(log_ut) * xp.sqrt(rho / RHO_WATER)


def velocity_from_height(h, D, rho=RHO_WATER, g=G):
    r"""Impact velocity [m/s] after a fall from rest through height h [m] with quadratic drag.

    .. math:: U(h) = U_t \sqrt{1 - e^{-2 g h / U_t^2}}

    which tends to :math:`\sqrt{2 g h}` for small h and to :math:`U_t` for large h.
    """
    h, D, rho = f64(h, D, rho)
    xp = namespace(h)
    ut = terminal_velocity(D, rho)
    return ut * xp.sqrt(-xp.expm1(-2 * g * h / ut**2))


def energy_from_height(h, D, rho=RHO_WATER, g=G):
    r"""Impact energy [J] after a fall from rest through height h [m] with quadratic drag.

    .. math:: E = \tfrac12 m U_t^2 \left(1 - e^{-2 g h / U_t^2}\right)

    the same as ``impact_energy(velocity_from_height(h, ...))`` without the square root,
    so its gradient is finite at h = 0 (where it is m g).
    """
    h, D, rho = f64(h, D, rho)
    xp = namespace(h)
    ut = terminal_velocity(D, rho)
    return 0.5 * drop_mass(D, rho) * ut**2 * -xp.expm1(-2 * g * h / ut**2)


def height_from_velocity(U, D, rho=RHO_WATER, g=G):
    """Release height [m] that gives impact velocity U [m/s]; inf at or above U_t.

    Its gradient is finite below U_t and zero at and above it (where the height is inf).
    """
    U, D, rho = f64(U, D, rho)
    xp = namespace(U)
    ut = terminal_velocity(D, rho)
    x = (U / ut) ** 2
    reached = x >= 1
    safe = xp.where(reached, 0.5, xp.maximum(x, 0.0))  # double where: no inf * 0 in grad
    return xp.where(reached, xp.inf, -(ut**2) / (2 * g) * xp.log1p(-safe))


def weber(U, D, rho, sigma):
    r"""Weber number :math:`We = \rho U^2 D / \sigma`."""
    U, D, rho, sigma = f64(U, D, rho, sigma)
    return rho * U**2 * D / sigma


def reynolds(U, D, rho, eta):
    r"""Reynolds number :math:`Re = \rho U D / \eta`."""
    U, D, rho, eta = f64(U, D, rho, eta)
    return rho * U * D / eta


def inverse_froude(U, D, g=G):
    r"""Inverse Froude number :math:`Fr^{-1} = g D / (2 U^2)`."""
    U, D = f64(U, D)
    return g * D / (2 * U**2)


def log_pi_group(E, D, rho, g=G):
    r"""log of the gravity-scaled energy :math:`\Pi = E / (\rho g D^4)`."""
    E, D, rho = f64(E, D, rho)
    xp = namespace(E)
    return xp.log(E) - xp.log(rho * g) - 4 * xp.log(D)


def pi_group(E, D, rho, g=G):
    r""":math:`\Pi = E / (\rho g D^4)`."""
    log_pi = log_pi_group(E, D, rho, g)
    return namespace(log_pi).exp(log_pi)
