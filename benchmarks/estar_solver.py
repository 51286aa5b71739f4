"""The E* solver: iterations, agreement with a plain bisection, and cost.

Draws 2000 configurations (D 0.1 to 10 mm, viscosity 1e-4 to 2 Pa s, surface tension
0.02 to 0.08 N/m, grains 45 to 725 um, C, beta, A and phi_c across their priors) and
solves each for ln E* with the package's solver (Illinois regula falsi, then a Newton
step) and with 44 bisections and three Newton steps (the reference). Run:

    python -m benchmarks.estar_solver     # writes benchmarks/results/estar_solver.json
"""

import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import crater_infer  # noqa: F401  (float64)
from crater_infer import physics as ph
from crater_infer.physics import jamming as J

HERE = Path(__file__).resolve().parent


def bisection_root(law, rest, bisections=44, newton_steps=3):
    """The reference: bisection on the solver's bracket, then Newton steps."""
    inputs = J.Inputs(*rest)
    lo0, hi0 = J._bracket(inputs)

    def halve(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        above = J._residual(mid, law, inputs) > 0
        return jnp.where(above, lo, mid), jnp.where(above, mid, hi)

    lo, hi = jax.lax.fori_loop(0, bisections, halve, (lo0, hi0))

    def newton(_, x):
        g, dg = jax.jvp(lambda y: J._residual(y, law, inputs), (x,), (jnp.ones_like(x),))
        return x - g / dg

    return jax.lax.fori_loop(0, newton_steps, newton, 0.5 * (lo + hi))


def _time(f, *args, repeat=20):
    f(*args).block_until_ready()
    t = time.perf_counter()
    for _ in range(repeat):
        f(*args).block_until_ready()
    return (time.perf_counter() - t) / repeat


def main(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    u = lambda lo, hi: jnp.asarray(rng.uniform(lo, hi, n))
    logu = lambda lo, hi: jnp.exp(u(np.log(lo), np.log(hi)))
    D, eta, sigma, d_grain = logu(1e-4, 1e-2), logu(1e-4, 2.0), u(0.02, 0.08), logu(45e-6, 725e-6)
    C, beta, A, phi_c = logu(0.5, 5.0), u(1 / 7, 1 / 4), logu(np.e**-1, np.e), u(0.50, 0.64)
    law = ph.get_law("sh")

    def rest(i):
        return (
            {"C": C[i], "beta": beta[i]},
            D[i],
            1000.0,
            sigma[i],
            eta[i],
            d_grain[i],
            2520.0,
            0.6,
            A[i],
            phi_c[i],
        )

    idx = jnp.arange(n)
    package = jax.jit(jax.vmap(lambda i: J._find_root(law, rest(i))))
    reference = jax.jit(jax.vmap(lambda i: bisection_root(law, rest(i))))
    counts = np.asarray(jax.jit(jax.vmap(lambda i: J.solve_counted(law, rest(i))[1]))(idx))
    x_pkg, x_ref = np.asarray(package(idx)), np.asarray(reference(idx))
    result = {
        "benchmark": "estar_solver",
        "configurations": n,
        "max_abs_diff_ln_estar": float(np.max(np.abs(x_pkg - x_ref))),
        "iterations_mean": float(counts.mean()),
        "iterations_max": int(counts.max()),
        "package_ms": 1e3 * _time(package, idx),
        "bisection_ms": 1e3 * _time(reference, idx),
        "machine": "2 cores, CPU, float64",
    }
    print(json.dumps(result, indent=2))
    (HERE / "results" / "estar_solver.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
