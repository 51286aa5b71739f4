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
        return law.log_dc(p, ph.Impact(E, D, 1000.0, 0.07, eta, 90e-6, 2520.0, 0.6))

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
