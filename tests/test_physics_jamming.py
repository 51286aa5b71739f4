"""The jamming transition energy: criterion, physical root, failure flag, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from crater_infer import physics as ph

from .helpers import GLASS90, SHIPPED_LAWS, WATER, defaults, impact

SH = ph.get_law("sh")


def solve(
    D=3.1e-3,
    C=1.74,
    beta=0.17,
    A=1.19,
    phi_c=0.55,
    liquid=WATER,
    grain=GLASS90,
    law=SH,
    params=None,
):
    params = params if params is not None else {"C": C, "beta": beta}
    return ph.jamming_energy(law, params, impact(D=D, liquid=liquid, grain=grain), A, phi_c)


def volumes(E, D=3.1e-3, C=1.74, beta=0.17, A=1.19, liquid=WATER, d_grain=90e-6):
    rho, sigma, eta = liquid
    Dc = jnp.exp(ph.log_crater_diameter_sh(E, D, rho, C, beta))
    v_sand = jnp.pi / 6 * d_grain * Dc**2
    v_m = ph.marble_volume(D, Dc, d_grain)
    v_imb = ph.imbibed_volume(E, D, rho, sigma, eta, d_grain, A)
    return v_sand, v_m, v_imb


def test_imbibed_volume_by_hand():
    E, D = 6e-5, 3.1e-3
    rho, sigma, eta = WATER
    by_hand = 0.058 * 1.19 * (eta**2 * sigma) ** -0.25 * rho**0.25 * 90e-6 * D**1.25 * E**0.5
    assert float(ph.imbibed_volume(E, D, rho, sigma, eta, 90e-6, 1.19)) == pytest.approx(
        by_hand, rel=1e-12
    )


@pytest.mark.parametrize("D", [1.4e-3, 2.6e-3, 3.1e-3, 3.9e-3, 4.6e-3])
def test_estar_satisfies_jamming_criterion_with_positive_denominator(D):
    sol = solve(D=D)
    assert bool(sol.ok)
    v_sand, v_m, v_imb = volumes(sol.E_star, D=D)
    assert float(v_m - v_imb) > 0
    assert float(ph.jamming_ratio(v_sand, v_m, v_imb)) == pytest.approx(0.55, rel=1e-9)


def test_estar_is_the_smallest_root():
    sol = solve()
    E = jnp.geomspace(1e-10, float(sol.E_star) * (1 - 1e-6), 20000)
    v_sand, v_m, v_imb = volumes(E)
    ratio = ph.jamming_ratio(v_sand, v_m, v_imb)
    # below E* the denominator stays positive and the ratio stays below phi_c
    assert bool(jnp.all(v_m - v_imb > 0))
    assert bool(jnp.all(ratio < 0.55))
    # the raw ratio has a pole above E*: a solver on the raw form could land there
    E_hi = jnp.geomspace(float(sol.E_star), 1.0, 20000)
    v_sand, v_m, v_imb = volumes(E_hi)
    assert bool(jnp.any(v_m - v_imb < 0))


def test_estar_of_3_1mm_water_drop_near_paper_transition():
    # the paper marks 6.0e-5 J as the transition for a 3.1 mm water drop on 90 um beads
    assert 3e-5 < float(solve().E_star) < 9e-5


def test_estar_grows_with_drop_size():
    E = solve(D=jnp.linspace(1.4e-3, 4.6e-3, 20)).E_star
    assert bool(jnp.all(jnp.diff(E) > 0))


@pytest.mark.parametrize("phi_c", [0.0, 1.0, 1.3, -0.2])
def test_no_physical_root_is_flagged_not_nan(phi_c):
    sol = solve(phi_c=phi_c)
    assert not bool(sol.ok)
    assert float(sol.E_star) == np.inf
    # inf with a zero gradient, never NaN, in every parameter
    grads = jax.grad(lambda a, c, b: solve(A=a, phi_c=phi_c, C=c, beta=b).E_star, (0, 1, 2))(
        1.19, 1.74, 0.17
    )
    assert [float(g) for g in grads] == [0.0, 0.0, 0.0]
    g_phi = jax.grad(lambda f: solve(phi_c=f).E_star)(phi_c)
    assert float(g_phi) == 0.0


def test_negative_A_is_flagged():
    assert not bool(solve(A=-1.0).ok)


@pytest.mark.parametrize("phi_c", [0.55, 0.9, 0.999, 1 - 1e-7])
def test_near_where_pole_and_root_meet(phi_c):
    # as phi_c -> 1 the root approaches the pole of the raw ratio
    sol = solve(phi_c=phi_c)
    assert bool(sol.ok)
    v_sand, v_m, v_imb = volumes(sol.E_star)
    assert float(v_m - v_imb) > 0
    assert float(v_sand - phi_c * (v_m - v_imb)) == pytest.approx(0.0, abs=1e-9 * float(v_m))
    g = jax.grad(lambda p: jnp.log(solve(phi_c=p).E_star))(phi_c)
    assert bool(jnp.isfinite(g))


def test_estar_gradients_against_finite_differences():
    def log_estar(A, phi_c, C, beta):
        return jnp.log(solve(A=A, phi_c=phi_c, C=C, beta=beta).E_star)

    # float64 central differences, eps 1e-6: agreement to 1e-5 relative
    check_grads(
        log_estar,
        (1.19, 0.55, 1.74, 0.17),
        order=1,
        modes=("rev", "fwd"),
        eps=1e-6,
        atol=1e-5,
        rtol=1e-5,
    )


def test_estar_gradient_matches_implicit_function_theorem():
    # dE*/dA = -(dF/dA)/(dF/dE) for the pole-free residual F, computed independently here
    A, phi_c = 1.19, 0.55
    E = float(solve(A=A).E_star)

    def F(E, A):
        v_sand, v_m, v_imb = volumes(E, A=A)
        return v_sand - phi_c * (v_m - v_imb)

    expected = -jax.grad(F, 1)(E, A) / jax.grad(F, 0)(E, A)
    got = jax.grad(lambda a: solve(A=a).E_star)(A)
    assert float(got) == pytest.approx(float(expected), rel=1e-8)


@pytest.mark.parametrize("name", SHIPPED_LAWS)
def test_estar_for_every_law(name):
    law = ph.get_law(name)
    p = defaults(law)
    sol = solve(law=law, params=p)
    assert bool(sol.ok)
    E = sol.E_star
    Dc = law.crater_diameter(p, impact(E))
    v_sand = jnp.pi / 6 * 90e-6 * Dc**2
    v_m = ph.marble_volume(3.1e-3, Dc, 90e-6)
    v_imb = ph.imbibed_volume(E, 3.1e-3, *WATER, 90e-6, 1.19)
    assert float(ph.jamming_ratio(v_sand, v_m, v_imb)) == pytest.approx(0.55, rel=1e-8)


def test_called_on_values_and_traced_the_solve_agrees():
    # on values (a script, one configuration at a time) E* runs one compiled program per
    # law and size; traced (inside a model's program) it is traced with it: one answer
    from crater_infer.physics import jamming

    law = ph.get_law("sh")
    p = {"C": 1.7, "beta": 0.16}
    config = ph.Impact(None, 3e-3, 998.2, 0.0727, 1.0e-3, 90e-6, 2520.0, 0.6)
    direct = ph.jamming_energy(law, p, config, 1.19, 0.55).E_star
    assert (id(law), ("C", "beta")) in jamming._COMPILED
    traced = jax.jit(lambda C: ph.jamming_energy(law, {**p, "C": C}, config, 1.19, 0.55).E_star)
    assert float(direct) == pytest.approx(float(traced(1.7)), rel=1e-12)
    # and its derivative (traced by jax.grad) is the implicit one of the compiled path's
    grad = jax.grad(lambda C: ph.jamming_energy(law, {**p, "C": C}, config, 1.19, 0.55).E_star)
    h = 1e-6
    numeric = (
        ph.jamming_energy(law, {**p, "C": 1.7 + h}, config, 1.19, 0.55).E_star
        - ph.jamming_energy(law, {**p, "C": 1.7 - h}, config, 1.19, 0.55).E_star
    ) / (2 * h)
    assert float(grad(1.7)) == pytest.approx(float(numeric), rel=1e-6)
