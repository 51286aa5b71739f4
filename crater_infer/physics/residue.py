"""The granular residue left by a liquid marble (seed paper, Eq. 3)."""

from ._arrays import f64, jax, jnp
from .kinematics import G

MARBLE_WIDTH = 0.5  # default crossover width, in units of ln(D_m kappa)


def marble_volume(D, Dc, d_grain):
    r"""Volume of the liquid marble [m^3]: drop plus the grains it entrains.

    .. math:: V_m = \frac{\pi D^3}{6} + \frac{\pi d_g D_c^2}{6}
    """
    D, Dc, d_grain = f64(D, Dc, d_grain)
    return jnp.pi / 6 * (D**3 + d_grain * Dc**2)


def capillary_length(sigma, rho_m, g=G):
    r"""Capillary length [m]: :math:`\kappa^{-1} = \sqrt{\sigma / (\rho_m g)}`."""
    sigma, rho_m = f64(sigma, rho_m)
    return jnp.sqrt(sigma / (rho_m * g))


def log_residue_diameter(D, Dc, d_grain, rho, rho_grain, sigma, C1, C2, width=MARBLE_WIDTH, g=G):
    r"""log of the residue diameter D_g [log m] below the jamming energy.

    The two limits of the seed paper,

    .. math:: D_g = C_1 D_m \quad (D_m \ll \kappa^{-1}), \qquad
              D_g = C_2 \sqrt{3 V_m / (\pi \kappa^{-1})} \quad (D_m \gg \kappa^{-1}),

    with :math:`D_m = (6 V_m/\pi)^{1/3}` and :math:`\kappa^{-1}` the capillary length of
    the liquid-grain mixture (density :math:`\rho_m`, the volume-weighted mean of the
    liquid and the grains it entrains), are joined by a logistic blend in log space,

    .. math:: \ln D_g = (1 - w) \ln D_g^{small} + w \ln D_g^{large}, \quad
              w = \mathrm{sigmoid}\!\left(\ln(D_m \kappa) / \mathrm{width}\right).

    The blend is centred on :math:`D_m = \kappa^{-1}` and recovers each limit
    exponentially fast: w is below 0.02 for :math:`D_m < \kappa^{-1} e^{-4\,\mathrm{width}}`
    and above 0.98 for :math:`D_m > \kappa^{-1} e^{4\,\mathrm{width}}`. The default
    width 0.5 spreads the crossover over about a decade of D_m either side; any positive
    width, however small, stays differentiable.
    """
    D, Dc = f64(D, Dc)
    return log_residue_diameter_from_log(
        D, jnp.log(Dc), d_grain, rho, rho_grain, sigma, C1, C2, width, g
    )


def log_residue_diameter_from_log(
    D, log_Dc, d_grain, rho, rho_grain, sigma, C1, C2, width=MARBLE_WIDTH, g=G
):
    """:func:`log_residue_diameter` from ln D_c, every volume in log space.

    No volume or density is formed in linear space, so a crater diameter that overflows
    (a sampler's excursion) gives a finite or infinite ln D_g, never NaN.
    """
    D, log_Dc, d_grain, rho, rho_grain, sigma, C1, C2, width = f64(
        D, log_Dc, d_grain, rho, rho_grain, sigma, C1, C2, width
    )
    log_sixth_pi = jnp.log(jnp.pi / 6)
    log_v_drop = log_sixth_pi + 3 * jnp.log(D)
    log_v_sand = log_sixth_pi + jnp.log(d_grain) + 2 * log_Dc
    log_v_m = jnp.logaddexp(log_v_drop, log_v_sand)
    # the mixture density, a weighted mean with weights v_drop / v_m and v_sand / v_m
    rho_m = rho * jnp.exp(log_v_drop - log_v_m) + rho_grain * jnp.exp(log_v_sand - log_v_m)
    log_dm = (log_v_m - log_sixth_pi) / 3
    log_kinv = 0.5 * (jnp.log(sigma) - jnp.log(rho_m * g))
    log_small = jnp.log(C1) + log_dm
    log_large = jnp.log(C2) + 0.5 * (jnp.log(3 / jnp.pi) + log_v_m - log_kinv)
    w = jax.nn.sigmoid((log_dm - log_kinv) / width)
    return log_small + w * (log_large - log_small)
