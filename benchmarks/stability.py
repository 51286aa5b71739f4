"""Numerical stability of the physics against 50-digit references (mpmath).

Every shipped law, the depth, the residue and E*, evaluated in float64 by the package over
the grid E 1e-12 to 1e15 J, D 0.1 to 10 mm, viscosity 1e-4 to 2 Pa s, surface tension
0.02 to 0.08 N/m, on a fine and a coarse bed; E* also with phi_c up to 1 - 1e-7 (where
the root meets the pole of the raw jamming ratio), and the residue through its sharpest
marble crossover. The references are the formulas of PHYSICS.md written afresh in mpmath
(not the package's code), at 50 digits. Reported: the largest relative error of each
quantity and of its gradients (against mpmath's derivatives), any NaN or inf, what
float32 inputs cost, and the E* solver's error against its tolerance and iterations.

    python -m benchmarks.stability          # prints JSON; error_vs_runtime puts it in RESULTS.md
"""

import itertools
import json
import time

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np

import crater_infer  # noqa: F401  (float64)
from crater_infer import physics as ph
from crater_infer.physics import jamming

mp.mp.dps = 50
G = mp.mpf("9.81")
PI = mp.pi

E_GRID = np.logspace(-12, 15, 28)
D_GRID = np.array([0.1e-3, 0.5e-3, 1e-3, 3e-3, 10e-3])
ETA_GRID = np.array([1e-4, 1e-3, 0.1, 2.0])
SIGMA_GRID = np.array([0.02, 0.05, 0.08])
RHO = 1000.0
BEDS = ((45e-6, 2520.0, 0.62), (725e-6, 2500.0, 0.58))  # (d_grain, rho_grain, phi)
SHARED = ph.PAPER_CONSTANTS


H_ROOT = mp.mpf("1e-15")  # mpmath's derivative step for E*: far above the bisection's 3e-46


def _m(x):
    return x if isinstance(x, mp.mpf) else mp.mpf(float(x))


# ----- the references, from PHYSICS.md -------------------------------------------------


def mp_log_dc(law, p, E, D, rho, sigma, eta, d_grain, rho_grain, phi):
    E, D, rho, sigma, eta = map(_m, (E, D, rho, sigma, eta))
    rho_grain, phi = _m(rho_grain), _m(phi)
    p = {k: _m(v) for k, v in p.items()}
    if law in ("sh", "sh-derived"):
        if law == "sh":
            C, beta = p["C"], p["beta"]
        else:
            C, beta = (
                (PI / 8 * p["alpha"] ** 2 * phi * rho_grain / rho) ** (-mp.mpf(1) / 6),
                1 / mp.mpf(6),
            )
        return mp.log(C * (rho * G) ** (-beta) * D ** (1 - 4 * beta) * E**beta)
    if law == "sh-free":
        return mp.log(p["C"] * (rho * G) ** (-p["beta"]) * D ** p["gamma"] * E ** p["beta"])
    if law == "quarter":
        return mp.log(p["K"] * (E / (rho_grain * G)) ** (mp.mpf(1) / 4))
    if law == "power-e":
        return mp.log(p["K"] * E ** p["b"])
    U = mp.sqrt(2 * E / (rho * PI * D**3 / 6))
    We = rho * U**2 * D / sigma
    if law == "spreading-clanet":
        return mp.log(p["k"] * D * mp.mpf("0.9") * We ** (mp.mpf(1) / 4))
    Re = rho * U * D / eta
    P = We * Re ** (-mp.mpf(2) / 5)
    ratio = Re ** (mp.mpf(1) / 5) * mp.sqrt(P) / (mp.mpf("1.24") + mp.sqrt(P))
    return mp.log(p["k"] * D * ratio)


def mp_log_dg(D, log_Dc, d_grain, rho, rho_grain, sigma, C1, C2, width):
    D, d_grain, rho, rho_grain, sigma = map(_m, (D, d_grain, rho, rho_grain, sigma))
    Dc = mp.exp(log_Dc)
    v_drop, v_sand = PI / 6 * D**3, PI / 6 * d_grain * Dc**2
    v_m = v_drop + v_sand
    rho_m = (rho * v_drop + rho_grain * v_sand) / v_m
    d_m = (6 * v_m / PI) ** (mp.mpf(1) / 3)
    kinv = mp.sqrt(sigma / (rho_m * G))
    small = mp.log(_m(C1) * d_m)
    large = mp.log(_m(C2) * mp.sqrt(3 * v_m / (PI * kinv)))
    w = 1 / (1 + mp.exp(-mp.log(d_m / kinv) / _m(width)))
    return small + w * (large - small)


def mp_log_estar(law, p, D, rho, sigma, eta, d_grain, rho_grain, phi, A, phi_c):
    """ln E*: the smallest root of (1 - phi_c) V_sand + phi_c V_imb = phi_c V_drop."""
    D, rho, sigma, eta, d_grain = map(_m, (D, rho, sigma, eta, d_grain))
    A, phi_c = _m(A), _m(phi_c)

    def g(x):
        E = mp.exp(x)
        dc = mp.exp(mp_log_dc(law, p, E, D, rho, sigma, eta, d_grain, rho_grain, phi))
        v_sand = PI / 6 * d_grain * dc**2
        v_imb = mp.mpf("0.058") * A * (eta**2 * sigma) ** (-mp.mpf(1) / 4)
        v_imb *= rho ** (mp.mpf(1) / 4) * d_grain * D ** (mp.mpf(5) / 4) * mp.sqrt(E)
        lhs = (1 - phi_c) * v_sand + phi_c * v_imb
        return mp.log(lhs) - mp.log(phi_c * PI / 6 * D**3)

    # bisection to 1e-40 in ln E on [-200, 200]: g grows with E (the laws' D_c does)
    lo, hi = mp.mpf(-200), mp.mpf(200)
    for _ in range(160):
        mid = (lo + hi) / 2
        if g(mid) > 0:
            hi = mid
        else:
            lo = mid
    return (lo + hi) / 2


# ----- the package, vectorised over the grid -------------------------------------------


def _params(law):
    return {n: p.default for n, p in ph.get_law(law).params.items()}


def _grid(d_grain, rho_grain, phi):
    E, D, eta, sigma = (a.ravel() for a in np.meshgrid(E_GRID, D_GRID, ETA_GRID, SIGMA_GRID))
    n = E.size
    return ph.Impact(
        E,
        D,
        np.full(n, RHO),
        sigma,
        eta,
        np.full(n, d_grain),
        np.full(n, rho_grain),
        np.full(n, phi),
    )


def _rel(a, b):
    """Relative error of exp(a) against exp(b), for logs a (float64) and b (mpmath)."""
    return abs(float(mp.expm1(_m(a) - b)))


def laws_and_observables(sample_every=7):
    """Largest relative errors of D_c, d_c, D_g and their gradients, per law, over the grid."""
    out = {}
    width = ph.MARBLE_WIDTH
    for law_name in ph.LAWS:
        law = ph.get_law(law_name)
        if law.origin != ph.laws.SHIPPED:
            continue
        p = _params(law_name)
        worst = {"Dc": 0.0, "dc": 0.0, "Dg": 0.0, "grad": 0.0, "float32_inputs": 0.0}
        nonfinite = 0
        for bed in BEDS:
            x = _grid(*bed)
            full = {**p, **SHARED}
            obs = ph.log_observables(law, full, x)
            logs = {k: np.asarray(v) for k, v in obs.items()}
            nonfinite += sum(int((~np.isfinite(v)).sum()) for v in logs.values())
            # float32 inputs: the package computes in float64 from the rounded values
            x32 = ph.Impact(*(np.asarray(np.asarray(f, np.float32), np.float64) for f in x))
            log32 = np.asarray(law.log_diameter(p, x32))

            def one(q, xi):
                return law.log_diameter(q, xi)

            grads = jax.vmap(jax.grad(one), in_axes=(None, 0))(
                {k: jnp.asarray(v) for k, v in p.items()}, x
            )
            for i in range(x.E.size):
                args = [float(f[i]) for f in x]
                ref = mp_log_dc(law_name, p, *args)
                worst["Dc"] = max(worst["Dc"], _rel(logs["Dc"][i], ref))
                worst["dc"] = max(
                    worst["dc"], _rel(logs["dc"][i], mp.log(_m(SHARED["alpha"])) + ref)
                )
                worst["float32_inputs"] = max(worst["float32_inputs"], _rel(log32[i], ref))
                ref_g = mp_log_dg(
                    args[1],
                    ref,
                    args[5],
                    args[2],
                    args[6],
                    args[3],
                    SHARED["C1"],
                    SHARED["C2"],
                    width,
                )
                worst["Dg"] = max(worst["Dg"], _rel(logs["Dg"][i], ref_g))
                if i % sample_every:
                    continue
                for name in p:

                    def f(v, name=name):
                        return mp_log_dc(law_name, {**p, name: v}, *args)

                    d_ref = mp.diff(f, _m(p[name]))
                    d_got = float(grads[name][i])
                    nonfinite += int(not np.isfinite(d_got))
                    scale = max(abs(float(d_ref)), 1.0)
                    worst["grad"] = max(worst["grad"], abs(d_got - float(d_ref)) / scale)
        out[law_name] = {
            **worst,
            "nonfinite": nonfinite,
            "points": 2 * E_GRID.size * D_GRID.size * ETA_GRID.size * SIGMA_GRID.size,
        }
    return out


def sharpest_crossover():
    """The residue through the marble crossover at widths down to 1e-3 (of ln(D_m kappa))."""
    worst, nonfinite = 0.0, 0
    D = np.geomspace(0.5e-3, 10e-3, 400)
    for width in (0.5, 0.05, 1e-3):
        log_Dc = np.log(np.full_like(D, 8e-3))
        got = np.asarray(
            ph.residue.log_residue_diameter_from_log(
                D, log_Dc, 90e-6, RHO, 2520.0, 0.072, SHARED["C1"], SHARED["C2"], width
            )
        )
        g = np.asarray(
            jax.vmap(
                jax.grad(
                    lambda d, w=width: ph.residue.log_residue_diameter_from_log(
                        d, jnp.log(8e-3), 90e-6, RHO, 2520.0, 0.072, SHARED["C1"], SHARED["C2"], w
                    )
                )
            )(D)
        )
        nonfinite += int((~np.isfinite(got)).sum() + (~np.isfinite(g)).sum())
        for i in range(D.size):
            ref = mp_log_dg(
                D[i], mp.log(_m(8e-3)), 90e-6, RHO, 2520.0, 0.072, SHARED["C1"], SHARED["C2"], width
            )
            worst = max(worst, _rel(got[i], ref))
    return {"Dg_rel": worst, "nonfinite": nonfinite, "widths": [0.5, 0.05, 1e-3]}


def _estar_configs():
    for D, eta, sigma, bed, phi_c in itertools.product(
        (0.1e-3, 1e-3, 3e-3, 10e-3),
        (1e-4, 1e-3, 0.1, 2.0),
        (0.02, 0.08),
        BEDS,
        (0.3, 0.55, 0.9, 0.999, 1 - 1e-7),
    ):
        yield (D, RHO, sigma, eta, *bed, phi_c)


def estar(laws=("sh", "quarter", "spreading", "power-e")):
    """E* and its gradients against a 160-step bisection at 50 digits."""
    out = {}
    configs = list(_estar_configs())
    cols = list(zip(*configs))
    for law_name in laws:
        law = ph.get_law(law_name)
        p = _params(law_name)
        config = ph.Impact(None, *(np.asarray(cols[i], dtype=float) for i in range(7)))
        phi_c = np.asarray(cols[7])

        def log_estar(q, A, pc):
            return jnp.log(ph.jamming_energy(law, q, config, A, pc).E_star)

        sol = ph.jamming_energy(law, p, config, SHARED["A"], phi_c)
        got = np.log(np.asarray(sol.E_star))
        jac = jax.jacfwd(log_estar, argnums=(0, 1, 2))(
            {k: jnp.asarray(v) for k, v in p.items()}, jnp.asarray(SHARED["A"]), jnp.asarray(phi_c)
        )
        worst, worst_g, nonfinite, flagged = 0.0, 0.0, 0, int((~np.asarray(sol.ok)).sum())
        for i, c in enumerate(configs):
            ref = mp_log_estar(law_name, p, *c[:7], SHARED["A"], c[7])
            if not np.isfinite(got[i]):
                nonfinite += 1
                continue
            worst = max(worst, _rel(got[i], ref))
            if i % 9:
                continue
            got_g = {
                **{n: float(jac[0][n][i]) for n in p},
                "A": float(jac[1][i]),
                "phi_c": float(jac[2][i, i]),
            }
            for name, d_got in got_g.items():

                def f(v, name=name):
                    q = {**p, name: v} if name in p else p
                    A = v if name == "A" else SHARED["A"]
                    pc = v if name == "phi_c" else c[7]
                    return mp_log_estar(law_name, q, *c[:7], A, pc)

                at = p[name] if name in p else (SHARED["A"] if name == "A" else c[7])
                d_ref = float(mp.diff(f, _m(at), h=H_ROOT))
                nonfinite += int(not np.isfinite(d_got))
                worst_g = max(worst_g, abs(d_got - d_ref) / max(abs(d_ref), 1.0))
        out[law_name] = {
            "Estar_rel": worst,
            "grad_rel": worst_g,
            "nonfinite": nonfinite,
            "flagged": flagged,
            "configs": len(configs),
        }
    return out


def solver_tolerance(tolerances=(1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12)):
    """The E* solver's error (against mpmath) and iterations at each bracket tolerance."""
    configs = list(_estar_configs())[::3]
    p = _params("sh")
    refs = [mp_log_estar("sh", p, *c[:7], SHARED["A"], c[7]) for c in configs]
    law = ph.get_law("sh")
    rows = []
    saved = jamming.X_TOL
    try:
        for tol in tolerances:
            jamming.X_TOL = tol  # read when the loop is traced: a fresh trace per tolerance

            def one(c):
                rest = ({k: jnp.asarray(v) for k, v in p.items()}, *c[:7], SHARED["A"], c[7])
                return jamming.solve_counted(law, rest)

            solve = jax.jit(jax.vmap(one))
            cols = tuple(jnp.asarray(np.asarray(col, dtype=float)) for col in zip(*configs))
            x, it = solve(cols)
            x, it = np.asarray(x), np.asarray(it)
            err = max(abs(float(_m(x[i]) - refs[i])) for i in range(len(configs)))
            rows.append(
                {
                    "x_tol": tol,
                    "max_abs_error_lnE": err,
                    "mean_iterations": float(it.mean()),
                    "max_iterations": int(it.max()),
                }
            )
    finally:
        jamming.X_TOL = saved
    return {"rows": rows, "package_x_tol": saved, "configs": len(configs)}


def run():
    t0 = time.perf_counter()
    out = {
        "laws": laws_and_observables(),
        "crossover": sharpest_crossover(),
        "estar": estar(),
        "solver": solver_tolerance(),
    }
    out["seconds"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
