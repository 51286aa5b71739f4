"""Physics layer: values against hand computation, invariants, limits."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from crater_infer import physics as ph

WATER = dict(rho=998.2, sigma=0.07274, eta=1.002e-3)
GLASS90 = dict(d_grain=90e-6, rho_grain=2520.0, phi=0.60)
PAPER = ph.PAPER_CONSTANTS


def test_derived_prefactor_is_1_86():
    # (pi/8 * 0.2^2 * 0.6 * 2.52)^(-1/6), by hand: pi/8 = 0.392699; * 0.04 * 0.6 * 2.52 = 0.0237504
    C = ph.prefactor_sh_derived(0.20, 0.60, 2.52, 1.0)
    assert float(C) == pytest.approx(0.0237504 ** (-1 / 6), rel=1e-5)
    assert float(C) == pytest.approx(1.86, abs=0.006)  # the paper quotes 1.86 +- 0.04 (1.865)


@pytest.mark.parametrize("E", [1e-6, 6e-5, 1e-3])
def test_sh_diameter_of_a_3_1mm_water_drop(E):
    D, rho, g = 3.1e-3, WATER["rho"], 9.81
    by_hand = 1.74 * (rho * g) ** -0.17 * D**0.32 * E**0.17
    Dc = jnp.exp(ph.log_crater_diameter_sh(E, D, rho, 1.74, 0.17))
    assert float(Dc) == pytest.approx(by_hand, rel=1e-12)


def test_sh_diameter_at_6e_5_J_is_11_mm():
    # Pi = 6e-5 / (998.2 * 9.81 * 0.0031^4) = 66.35; 1.74 * 66.35^0.17 * 3.1 mm = 11.0 mm
    Dc = float(jnp.exp(ph.log_crater_diameter_sh(6e-5, 3.1e-3, WATER["rho"], 1.74, 0.17)))
    assert Dc == pytest.approx(11.006e-3, rel=1e-3)


@pytest.mark.parametrize("lam", [1e-3, 2.0, 1e6])
def test_energy_scaling_symmetry(lam):
    D, rho, C, beta = 2.6e-3, 1100.0, 1.6, 0.18
    a = ph.log_crater_diameter_sh(1e-5, D, rho, C, beta)
    b = ph.log_crater_diameter_sh(lam * 1e-5, D, rho, C, beta)
    assert float(b - a) == pytest.approx(beta * math.log(lam), rel=1e-12)


def test_sh_free_equals_sh_when_gamma_is_one_minus_four_beta():
    args = (3e-5, 2.2e-3, 1126.1)
    a = ph.log_crater_diameter_sh(*args, 1.7, 0.165)
    b = ph.log_crater_diameter_sh_free(*args, 1.7, 0.165, 1 - 4 * 0.165)
    assert float(a) == pytest.approx(float(b), rel=1e-13)


def test_sh_derived_is_sh_with_beta_one_sixth():
    C = ph.prefactor_sh_derived(0.2, 0.6, 2520.0, WATER["rho"])
    a = ph.log_crater_diameter_sh_derived(1e-5, 3.1e-3, WATER["rho"], 0.2, 0.6, 2520.0)
    b = ph.log_crater_diameter_sh(1e-5, 3.1e-3, WATER["rho"], C, 1 / 6)
    assert float(a) == pytest.approx(float(b), rel=1e-13)


def test_quarter_law_by_hand():
    Dc = jnp.exp(ph.log_crater_diameter_quarter(1e-4, 2520.0, 0.9))
    assert float(Dc) == pytest.approx(0.9 * (1e-4 / (2520 * 9.81)) ** 0.25, rel=1e-12)


def test_laan_spreading_limits_and_value():
    We, Re = 300.0, 8000.0
    P = We * Re**-0.4
    expected = Re**0.2 * P**0.5 / (1.24 + P**0.5)
    assert float(jnp.exp(ph.log_spreading_ratio_laan(We, Re))) == pytest.approx(expected, rel=1e-12)
    # viscous limit P >> 1: Re^(1/5); capillary limit P << 1: We^(1/2) / 1.24
    assert float(jnp.exp(ph.log_spreading_ratio_laan(1e12, 10.0))) == pytest.approx(
        10**0.2, rel=1e-3
    )
    small = float(jnp.exp(ph.log_spreading_ratio_laan(1e-6, 1e4)))
    assert small == pytest.approx((1e-6) ** 0.5 / 1.24, rel=1e-3)


def test_clanet_spreading():
    assert float(jnp.exp(ph.log_spreading_ratio_clanet(256.0))) == pytest.approx(0.9 * 4, rel=1e-12)


def test_power_e_and_depth_and_conversion():
    Dc = jnp.exp(ph.log_crater_diameter_power_e(1e-4, 0.05, 0.18))
    assert float(Dc) == pytest.approx(0.05 * 1e-4**0.18, rel=1e-12)
    assert float(ph.crater_depth(0.01, 0.2)) == pytest.approx(0.002)
    assert float(ph.energy_conversion(3.1e-3, 11e-3)) == pytest.approx((3.1 / 11) ** 2, rel=1e-12)


def test_kinematics_and_groups():
    D, U = 3.1e-3, 2.0
    m = WATER["rho"] * math.pi * D**3 / 6
    E = float(ph.impact_energy(U, D, WATER["rho"]))
    assert E == pytest.approx(0.5 * m * U**2, rel=1e-12)
    assert float(ph.velocity_from_energy(E, D, WATER["rho"])) == pytest.approx(U, rel=1e-12)
    assert float(ph.weber(U, D, WATER["rho"], WATER["sigma"])) == pytest.approx(
        WATER["rho"] * U**2 * D / WATER["sigma"]
    )
    assert float(ph.reynolds(U, D, WATER["rho"], WATER["eta"])) == pytest.approx(
        WATER["rho"] * U * D / WATER["eta"]
    )
    assert float(ph.inverse_froude(U, D)) == pytest.approx(9.81 * D / (2 * U**2))
    assert float(ph.pi_group(E, D, WATER["rho"])) == pytest.approx(E / (WATER["rho"] * 9.81 * D**4))


def test_terminal_velocity_reproduces_gunn_kinzer_table():
    from crater_infer.base.paths import data_dir

    table = np.loadtxt(
        data_dir() / "gunn_kinzer_1949_terminal_velocity.csv",
        delimiter=",",
        comments="#",
        skiprows=5,
    )
    ut = ph.terminal_velocity(table[:, 0] * 1e-3, ph.kinematics.RHO_WATER)
    np.testing.assert_allclose(np.asarray(ut), table[:, 1], rtol=1e-12)
    # monotone between table points
    D = jnp.geomspace(1e-5, 2e-2, 2000)
    assert bool(jnp.all(jnp.diff(ph.terminal_velocity(D)) >= 0))


def test_terminal_velocity_is_the_monotone_cubic_with_a_continuous_slope():
    from scipy.interpolate import PchipInterpolator

    log_d, log_ut, _ = ph.kinematics._terminal_velocity_table()
    x = np.linspace(log_d[0], log_d[-1], 20001)
    got = np.log(np.asarray(ph.terminal_velocity(np.exp(x))))
    np.testing.assert_allclose(got, PchipInterpolator(log_d, log_ut)(x), rtol=0, atol=1e-12)
    # the energy of a 12 m fall: its slope in D the same either side of each table diameter
    # (a linear interpolation's kinks made the posterior of a latent drop size kinked)
    slope = jax.vmap(jax.grad(lambda D: ph.energy_from_height(12.0, D)))
    for D in np.exp(log_d[1:-1]):
        left, right = slope(jnp.array([D * (1 - 1e-9), D * (1 + 1e-9)]))
        assert abs(float(left - right)) <= 1e-6 * abs(float(right)), D


@pytest.mark.parametrize("D", [1.4e-3, 3.1e-3, 4.6e-3])
def test_velocity_from_height_limits(D):
    ut = float(ph.terminal_velocity(D))
    for h in (1e-6, 1e-4, 1.8e-3):
        assert float(ph.velocity_from_height(h, D)) == pytest.approx(
            math.sqrt(2 * 9.81 * h), rel=2e-3
        )
    assert float(ph.velocity_from_height(1e3, D)) == pytest.approx(ut, rel=1e-12)
    h = float(ph.height_from_velocity(0.7 * ut, D))
    assert float(ph.velocity_from_height(h, D)) == pytest.approx(0.7 * ut, rel=1e-12)


def test_4_6mm_drop_after_12m_is_close_to_terminal():
    D = 4.6e-3
    ratio = float(ph.velocity_from_height(12.0, D) / ph.terminal_velocity(D))
    assert 0.96 < ratio < 0.99  # the paper says 98% (quadratic drag gives 97%)


def _log_dg(D, Dc, sigma=WATER["sigma"], width=0.5, C1=1.1, C2=1.55):
    return ph.log_residue_diameter(D, Dc, 90e-6, WATER["rho"], 2520.0, sigma, C1, C2, width)


def test_marble_small_limit():
    # a 0.1 mm drop is far below the capillary length (about 2.7 mm)
    D, Dc = 1e-5, 2e-5
    v_m = math.pi / 6 * (D**3 + 90e-6 * Dc**2)
    d_m = (6 * v_m / math.pi) ** (1 / 3)
    assert float(jnp.exp(_log_dg(D, Dc, width=0.2))) == pytest.approx(1.1 * d_m, rel=1e-6)


def test_marble_large_limit():
    D, Dc = 0.5, 0.6  # half-metre "drop": D_m >> kappa^-1
    v_drop, v_sand = math.pi / 6 * D**3, math.pi / 6 * 90e-6 * Dc**2
    rho_m = (WATER["rho"] * v_drop + 2520 * v_sand) / (v_drop + v_sand)
    kinv = math.sqrt(WATER["sigma"] / (rho_m * 9.81))
    expected = 1.55 * math.sqrt(3 * (v_drop + v_sand) / (math.pi * kinv))
    assert float(jnp.exp(_log_dg(D, Dc, width=0.2))) == pytest.approx(expected, rel=1e-6)


def _limits(D, Dc):
    """(D_m, kappa^-1, small limit, large limit) by hand, in plain floats."""
    v_drop, v_sand = math.pi / 6 * D**3, math.pi / 6 * 90e-6 * Dc**2
    v_m = v_drop + v_sand
    rho_m = (WATER["rho"] * v_drop + 2520 * v_sand) / v_m
    kinv = math.sqrt(WATER["sigma"] / (rho_m * 9.81))
    d_m = (6 * v_m / math.pi) ** (1 / 3)
    return d_m, kinv, 1.1 * d_m, 1.55 * math.sqrt(3 * v_m / (math.pi * kinv))


def test_marble_crossover_is_geometric_mean_at_capillary_length_and_monotone():
    from scipy.optimize import brentq

    # the drop size whose marble is exactly one capillary length across (Dc = 2 D)
    D = brentq(lambda d: math.log(_limits(d, 2 * d)[0] / _limits(d, 2 * d)[1]), 1e-4, 1e-1)
    d_m, kinv, small, large = _limits(D, 2 * D)
    assert d_m == pytest.approx(kinv, rel=1e-10)
    # w = 1/2 there: ln D_g is the mean of the two limits' logs, for any width
    for width in (0.5, 0.1, 1e-3):
        got = float(jnp.exp(_log_dg(D, 2 * D, width=width)))
        assert got == pytest.approx(math.sqrt(small * large), rel=1e-10)
    ldg = _log_dg(jnp.geomspace(1e-4, 1e-1, 500), 2 * jnp.geomspace(1e-4, 1e-1, 500))
    assert bool(jnp.all(jnp.diff(ldg) > 0))
    assert bool(jnp.all(jnp.isfinite(ldg)))


def test_sharp_crossover_is_finite_with_gradients():
    D = jnp.geomspace(1e-4, 1e-2, 301)
    g = jax.vmap(jax.grad(lambda d: _log_dg(d, 3 * d, width=1e-4)))(D)
    assert bool(jnp.all(jnp.isfinite(g)))
