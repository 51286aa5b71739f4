"""Stiff and extreme cases: values and gradients finite; float32 handled; jit/vmap safe."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from crater_infer import physics as ph

from .helpers import SHIPPED_LAWS, defaults

E_GRID = jnp.geomspace(1e-12, 1e15, 28)
D_GRID = jnp.geomspace(1e-4, 1e-2, 9)
ETA_GRID = jnp.geomspace(1e-4, 2.0, 7)


def _grid():
    E, D, eta = jnp.meshgrid(E_GRID, D_GRID, ETA_GRID, indexing="ij")
    return E.ravel(), D.ravel(), eta.ravel()


@pytest.mark.parametrize("name", SHIPPED_LAWS)
def test_every_law_finite_with_finite_gradients_over_extremes(name):
    law = ph.get_law(name)
    p = defaults(law)
    E, D, eta = _grid()

    def f(p, E, D, eta):
        return law.log_diameter(p, ph.Impact(E, D, 1000.0, 0.07, eta, 90e-6, 2520.0, 0.6))

    value = jax.jit(jax.vmap(f, in_axes=(None, 0, 0, 0)))(p, E, D, eta)
    assert bool(jnp.all(jnp.isfinite(value)))
    grads = jax.vmap(jax.grad(f, argnums=(0, 1, 2, 3)), in_axes=(None, 0, 0, 0))(p, E, D, eta)
    for g in jax.tree.leaves(grads):
        assert bool(jnp.all(jnp.isfinite(g)))


def test_residue_and_imbibition_finite_over_extremes():
    E, D, eta = _grid()
    Dc = jnp.exp(ph.log_crater_diameter_sh(E, D, 1000.0, 1.74, 0.17))
    for width in (0.5, 1e-3):
        f = lambda D, Dc: ph.log_residue_diameter(
            D, Dc, 90e-6, 1000.0, 2520.0, 0.07, 1.1, 1.55, width
        )
        assert bool(jnp.all(jnp.isfinite(f(D, Dc))))
        g = jax.vmap(jax.grad(f, argnums=(0, 1)))(D, Dc)
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in g)
    v = ph.log_imbibed_volume(E, D, 1000.0, 0.07, eta, 90e-6, 1.19)
    assert bool(jnp.all(jnp.isfinite(v)))


def test_estar_over_drop_sizes_and_viscosities_finite_with_gradients():
    D, eta = jnp.meshgrid(D_GRID, ETA_GRID, indexing="ij")
    D, eta = D.ravel(), eta.ravel()

    def log_estar(A, phi_c, C, beta):
        sol = ph.jamming_energy(
            ph.get_law("sh"),
            {"C": C, "beta": beta},
            ph.Impact(None, D, 1000.0, 0.07, eta, 90e-6, 2520.0, 0.6),
            A,
            phi_c,
        )
        return jnp.log(sol.E_star), sol.ok

    value, ok = log_estar(1.19, 0.55, 1.74, 0.17)
    assert bool(jnp.all(ok)) and bool(jnp.all(jnp.isfinite(value)))
    jac = jax.jacfwd(lambda *a: log_estar(*a)[0], argnums=(0, 1, 2, 3))(1.19, 0.55, 1.74, 0.17)
    assert all(bool(jnp.all(jnp.isfinite(j))) for j in jac)


def test_estar_gradients_at_a_viscous_extreme():
    def f(A, phi_c, C, beta):
        return jnp.log(
            ph.jamming_energy(
                ph.get_law("sh"),
                {"C": C, "beta": beta},
                ph.Impact.of(
                    D=1e-4,
                    rho=1260.0,
                    sigma=0.063,
                    eta=2.0,
                    d_grain=725e-6,
                    rho_grain=2520.0,
                    phi=0.6,
                ),
                A,
                phi_c,
            ).E_star
        )

    check_grads(
        f, (1.19, 0.55, 1.74, 0.17), order=1, modes=("rev",), eps=1e-6, atol=1e-5, rtol=1e-5
    )


def test_float32_input_is_computed_in_float64():
    E32 = np.float32(6e-5)
    out = ph.log_crater_diameter_sh(E32, np.float32(3.1e-3), np.float32(998.2), 1.74, 0.17)
    assert out.dtype == jnp.float64
    ref = ph.log_crater_diameter_sh(
        float(E32), float(np.float32(3.1e-3)), float(np.float32(998.2)), 1.74, 0.17
    )
    assert float(out) == float(ref)


def test_float32_mode_is_refused_with_a_clear_message():
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(RuntimeError, match="float64 mode is off"):
            ph.log_crater_diameter_sh(6e-5, 3.1e-3, 998.2, 1.74, 0.17)
    finally:
        jax.config.update("jax_enable_x64", True)


def test_estar_is_flagged_where_the_law_has_no_crater_or_shrinks_with_energy():
    from .helpers import impact

    sh = ph.get_law("sh")

    def estar(C, beta):
        return ph.jamming_energy(sh, {"C": C, "beta": beta}, impact(), 1.19, 0.55).E_star

    for C, beta in ((0.0, 0.17), (1.74, -0.05), (1.74, -0.3)):
        sol = ph.jamming_energy(sh, {"C": C, "beta": beta}, impact(), 1.19, 0.55)
        assert not bool(sol.ok) and float(sol.E_star) == np.inf, (C, beta)
        grads = jax.grad(estar, argnums=(0, 1))(C, beta)
        assert [float(g) for g in grads] == [0.0, 0.0], (C, beta)


def test_spreading_law_limits_instead_of_nan():
    law = ph.get_law("spreading")

    def log_dc(E, eta):
        return law.log_diameter(
            {"k": 0.9},
            ph.Impact.of(
                E=E,
                D=3.1e-3,
                rho=998.2,
                sigma=0.0727,
                eta=eta,
                d_grain=9e-5,
                rho_grain=2520.0,
                phi=0.6,
            ),
        )

    assert float(log_dc(0.0, 1e-3)) == -np.inf  # as every other law at E = 0
    # the inviscid limit: D_max / D -> We^(1/2) / A
    We = 998.2 * (2 * 6e-5 / (998.2 * np.pi / 6 * 3.1e-3**3)) * 3.1e-3 / 0.0727
    expected = np.log(0.9 * 3.1e-3 * np.sqrt(We) / ph.A_LAAN)
    assert float(log_dc(6e-5, 0.0)) == pytest.approx(expected, rel=1e-12)
    assert float(log_dc(6e-5, 1e-40)) == pytest.approx(expected, rel=1e-6)


def test_kinematics_gradients_at_the_ends():
    g = jax.grad(lambda h: ph.energy_from_height(h, 3.1e-3, 998.2))(0.0)
    m = 998.2 * np.pi / 6 * 3.1e-3**3
    assert float(g) == pytest.approx(m * 9.81, rel=1e-12)  # dE/dh = m g at rest
    assert float(ph.energy_from_height(0.5, 3.1e-3, 998.2)) == pytest.approx(
        float(ph.impact_energy(ph.velocity_from_height(0.5, 3.1e-3, 998.2), 3.1e-3, 998.2)),
        rel=1e-12,
    )
    ut = float(ph.terminal_velocity(3.1e-3))
    for U in (ut, 1.5 * ut):
        assert float(ph.height_from_velocity(U, 3.1e-3)) == np.inf
        assert float(jax.grad(lambda u: ph.height_from_velocity(u, 3.1e-3))(U)) == 0.0


def test_residue_of_an_overflowing_crater_is_not_nan():
    # a sampler's excursion: ln D_c = 800 overflows D_c itself, but not ln D_g
    def f(log_dc):
        return ph.log_residue_diameter_from_log(
            3.1e-3, log_dc, 9e-5, 998.2, 2520.0, 0.0727, 1.1, 1.55
        )

    for log_dc in (400.0, 800.0, 1e5):
        assert np.isfinite(float(f(log_dc))) and np.isfinite(float(jax.grad(f)(log_dc)))
    Dc = 0.011
    assert float(f(np.log(Dc))) == pytest.approx(
        float(ph.log_residue_diameter(3.1e-3, Dc, 9e-5, 998.2, 2520.0, 0.0727, 1.1, 1.55)),
        rel=1e-13,
    )
