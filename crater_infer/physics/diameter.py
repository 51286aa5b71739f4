"""Crater-diameter laws. Each returns log D_c [log m]; ``crater_diameter`` exponentiates.

Power laws live in log space, so every law is finite and differentiable over the
whole range from drop impacts (1e-7 J) to asteroid strikes (1e15 J).
"""

from ._arrays import f64, jnp
from .kinematics import G, log_pi_group, velocity_from_energy, weber

A_LAAN = 1.24  # fitted constant of the Laan et al. (2014) spreading interpolation


def log_crater_diameter_sh(E, D, rho, C, beta, g=G):
    r"""Schmidt-Holsapple scaling with :math:`\gamma = 1 - 4\beta` (seed paper, Eq. 1).

    .. math:: D_c = C (\rho g)^{-\beta} D^{1-4\beta} E^{\beta} = C D \Pi^{\beta},
              \quad \Pi = E / (\rho g D^4)

    E [J], D [m], rho [kg/m^3]; C and beta dimensionless.
    """
    E, D, rho, C, beta = f64(E, D, rho, C, beta)
    return jnp.log(C) + jnp.log(D) + beta * log_pi_group(E, D, rho, g)


def log_crater_diameter_sh_free(E, D, rho, C, beta, gamma, g=G):
    r"""Schmidt-Holsapple scaling with a free drop-size exponent (SI units).

    .. math:: D_c = C (\rho g)^{-\beta} D^{\gamma} E^{\beta}

    Dimensionally consistent only when :math:`\gamma = 1 - 4\beta`; fitting gamma tests that.
    """
    E, D, rho, C, beta, gamma = f64(E, D, rho, C, beta, gamma)
    return jnp.log(C) - beta * jnp.log(rho * g) + gamma * jnp.log(D) + beta * jnp.log(E)


def prefactor_sh_derived(alpha, phi, rho_grain, rho):
    r"""Prefactor of S-H scaling derived from energy partition (seed paper, Eq. 2).

    .. math:: C = \left(\frac{\pi}{8} \alpha^2 \phi \frac{\rho_g}{\rho}\right)^{-1/6}

    1.86 for alpha = 0.20, phi = 0.60, rho_g/rho = 2.52.
    """
    alpha, phi, rho_grain, rho = f64(alpha, phi, rho_grain, rho)
    return jnp.exp(-jnp.log(jnp.pi / 8 * alpha**2 * phi * rho_grain / rho) / 6)


def log_crater_diameter_sh_derived(E, D, rho, alpha, phi, rho_grain, g=G):
    r"""S-H scaling from energy partition: beta = 1/6, C from alpha, phi and the densities (Eq. 2).

    The ejection energy :math:`fE` with :math:`f = D^2/D_c^2` lifts a paraboloid crater
    of volume :math:`\pi \alpha D_c^3/8` at packing phi through its depth
    :math:`\alpha D_c`.
    """
    C = prefactor_sh_derived(alpha, phi, rho_grain, rho)
    return log_crater_diameter_sh(E, D, rho, C, 1.0 / 6.0, g)


def log_crater_diameter_quarter(E, rho_grain, K, g=G):
    r"""The 1/4-power energy law of low-speed solid spheres (Uehara et al. 2003).

    .. math:: D_c = K \left(\frac{E}{\rho_g g}\right)^{1/4}
    """
    E, rho_grain, K = f64(E, rho_grain, K)
    return jnp.log(K) + 0.25 * (jnp.log(E) - jnp.log(rho_grain * g))


def log_spreading_ratio_laan(We, Re, A=A_LAAN):
    r"""log of :math:`D_{max}/D` by the viscous-capillary interpolation of Laan et al. (2014).

    .. math:: \frac{D_{max}}{D} = \frac{Re^{1/5} P^{1/2}}{A + P^{1/2}},
              \quad P = We\, Re^{-2/5}
    """
    We, Re = f64(We, Re)
    log_we = jnp.log(We)
    return _log_laan(log_we, log_we - 0.4 * jnp.log(Re), A)


def _log_laan(log_we, log_p, A=A_LAAN):
    # Re^(1/5) P^(1/2) = We^(1/2): written so, it is -inf (not NaN) at We = 0, and finite
    # in the inviscid limit Re -> inf (where D_max/D -> We^(1/2) / A)
    return 0.5 * log_we - jnp.logaddexp(jnp.log(A), 0.5 * log_p)


def log_spreading_ratio_clanet(We):
    r"""log of :math:`D_{max}/D = 0.9\, We^{1/4}` (Clanet et al. 2004)."""
    We = f64(We)
    return jnp.log(0.9) + 0.25 * jnp.log(We)


def log_crater_diameter_spreading(E, D, rho, sigma, eta, k):
    r"""Crater diameter proportional to the maximal spreading diameter (Laan et al. 2014).

    .. math:: D_c = k\, D_{max}(We, Re)
    """
    E, D, rho, sigma, eta, k = f64(E, D, rho, sigma, eta, k)
    # in logs: ln U = (ln 2E - ln m) / 2, We = rho U^2 D / sigma, P = We Re^(-2/5); each a
    # sum of logarithms, so E = 0 or eta = 0 give a limit, never -inf + inf
    log_u = 0.5 * (jnp.log(2 * E) - jnp.log(jnp.pi / 6 * rho * D**3))
    log_we = jnp.log(rho) + 2 * log_u + jnp.log(D) - jnp.log(sigma)
    log_p = 0.6 * (jnp.log(rho) + jnp.log(D)) + 1.6 * log_u - jnp.log(sigma) + 0.4 * jnp.log(eta)
    return jnp.log(k) + jnp.log(D) + _log_laan(log_we, log_p)


def log_crater_diameter_spreading_clanet(E, D, rho, sigma, k):
    r"""Crater diameter proportional to Clanet's spreading diameter, :math:`0.9 k D We^{1/4}`."""
    E, D, rho, sigma, k = f64(E, D, rho, sigma, k)
    U = velocity_from_energy(E, D, rho)
    return jnp.log(k) + jnp.log(D) + log_spreading_ratio_clanet(weber(U, D, rho, sigma))


def log_crater_diameter_power_e(E, K, b):
    r"""A free power law in energy alone, :math:`D_c = K\, (E / 1\,\mathrm{J})^{b}` (K in m).

    The descriptive baseline (Nefzaoui & Skurtys 2012 found b = 0.18).
    """
    E, K, b = f64(E, K, b)
    return jnp.log(K) + b * jnp.log(E)
