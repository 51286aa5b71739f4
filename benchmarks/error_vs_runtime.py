"""Error against run time: crater_infer's methods and budgets beside the peers, same run.

Sections (each method runs in a fresh process: its first call is cold, later calls
with other seeds or budgets are warm):

- conjugate: the log-linear ``sh`` and ``quarter`` laws with known noise and Gaussian
  priors on 300 simulated impacts, where the posterior, elpd_loo and the log evidence are
  exact; NUTS at several budgets, SVI and Laplace; and on ``sh`` the peers: PyMC's and
  NumPyro's default NUTS, nutpie, emcee and ``scipy.optimize.curve_fit`` on log-log data;
- full: every observable of data/zhao2015-design, against a long reference run;
- sizes: D_c-only campaigns of 100 to 100,000 impacts at the default settings (time,
  peak memory, R-hat);
- overhead: ``benchmarks.overhead`` (fresh and second process, a second campaign in one
  process, predict) and ``crater-infer compare data/quarter-demo``, cold;
- stability: ``benchmarks.stability`` (the physics against 50-digit mpmath).

Writes ``benchmarks/RESULTS.md``, ``benchmarks/results/error_vs_runtime.json`` and
``benchmarks/error_vs_runtime.png``. Peers come from the ``bench`` extra
(``pip install -e ".[bench]"``); a peer that is not installed is reported as such.

    python -m benchmarks.error_vs_runtime            # everything (about 25 minutes)
    python -m benchmarks.error_vs_runtime --quick --out DIR   # a smoke run (about a minute)
"""

import argparse
import contextlib
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
from tests.closed_forms import PRIORS, SIGMA, regression  # noqa: E402  (the tests' problem)
from tests.closed_forms import exact as closed_forms  # noqa: E402

TARGET_ERROR = 0.05  # in exact posterior sd


# ----- the conjugate problem ---------------------------------------------------------


def conjugate_campaign(folder, n=300, seed=7):
    """300 impacts (3 liquids x 2 beds x 2 drop sizes x 25 heights), D_c only, no errors."""
    from crater_infer import load_campaign
    from crater_infer.campaign.simulate import Block, Design, simulate, write_campaign

    per = max(2, n // 12)
    design = Design(
        "conjugate",
        (
            Block(
                ("water", "ethanol", "glycerol-50wt"),
                ("glass-90um", "glass-427um"),
                (2.0e-3, 3.5e-3),
                tuple(np.geomspace(5e-3, 3.0, per)),
            ),
        ),
    )
    impacts, _, truth = simulate("sh", design=design, seed=seed, noise={"sigma_Dc": SIGMA})
    keep = [c for c in impacts.columns if not c.startswith(("dc", "Dg", "morph", "Dc_err"))]
    write_campaign(Path(folder) / "conjugate", impacts[keep], None, {"title": "conjugate"})
    return load_campaign(Path(folder) / "conjugate")


def exact(ds, law):
    """Exact posterior means and sds (of ln C and beta, or ln K), elpd_loo and log evidence."""
    y, X, m0, s0 = regression(ds, law)
    P0 = np.diag(1 / s0**2)
    cov = np.linalg.inv(P0 + X.T @ X / SIGMA**2)
    mean = cov @ (P0 @ m0 + X.T @ y / SIGMA**2)
    log_z, elpd = closed_forms(ds, law)
    return {
        "names": ("log_C", "beta") if law == "sh" else ("log_K",),
        "mean": mean.tolist(),
        "sd": np.sqrt(np.diag(cov)).tolist(),
        "elpd_loo": float(elpd),
        "log_evidence": float(log_z),
    }


def errors(draws, truth):
    """Worst error of the posterior means and sds, in exact sd, of draws (n, d)."""
    draws = np.asarray(draws).reshape(-1, len(truth["names"]))
    m, s = np.asarray(truth["mean"]), np.asarray(truth["sd"])
    return {
        "mean_error": float(np.max(np.abs(draws.mean(0) - m) / s)),
        "sd_error": float(np.max(np.abs(draws.std(0, ddof=1) - s) / s)),
    }


def _min_ess(draws):
    """Smallest bulk ESS over the columns of (chains, draws, d), by ArviZ."""
    import arviz as az

    draws = np.asarray(draws)
    return float(min(az.ess(draws[..., j]) for j in range(draws.shape[-1])))


# ----- workers: each runs in its own process ----------------------------------------


def work_crater(law, method, chains, draws, warmup, mcse, seeds):
    import crater_infer as ci
    from crater_infer.comparison import log_evidence, loo_with_refits

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        ds = conjugate_campaign(tmp)
        truth = exact(ds, law)
        for i, seed in enumerate(seeds):
            t0 = time.perf_counter()
            f = ci.fit(
                ds,
                law,
                method=method,
                chains=chains,
                draws=draws,
                warmup=warmup,
                mcse=mcse,
                seed=seed,
                priors=PRIORS[law],
            )
            t_fit = time.perf_counter() - t0
            post = f.datatree.posterior
            names = ("C", "beta") if law == "sh" else ("K",)
            cols = [np.asarray(post[n].values) for n in names]
            cols[0] = np.log(cols[0])
            stacked = np.stack(cols, axis=-1)
            row = {
                "seed": seed,
                "warm": i > 0,
                "wall_s": t_fit,
                "runtime_s": f.runtime,
                "draws_drawn": int(f.datatree.posterior.sizes["draw"]),
                **errors(stacked, truth),
                "min_ess_bulk": _min_ess(stacked),
            }
            t0 = time.perf_counter()
            loo = loo_with_refits(f)
            row["elpd_loo_error"] = abs(loo.elpd_loo - truth["elpd_loo"])
            row["loo_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            if method == "laplace":
                row["log_evidence_error"] = abs(
                    f.extra["log_evidence_laplace"] - truth["log_evidence"]
                )
            elif method == "nuts":
                ev = log_evidence(f, seed)
                row["log_evidence_error"] = abs(ev["log_evidence"] - truth["log_evidence"])
                row["log_evidence_err_stated"] = ev["log_evidence_err"]
            row["evidence_s"] = time.perf_counter() - t0
            out.append(row)
    return out


def _peer_data():
    with tempfile.TemporaryDirectory() as tmp:
        ds = conjugate_campaign(tmp)
    y, X, m0, s0 = regression(ds, "sh")
    return ds, y, X[:, 1], m0, s0


def work_pymc(budgets, seeds, nutpie=False):
    import pymc as pm

    ds, y, x, m0, s0 = _peer_data()
    truth = exact(ds, "sh")
    with pm.Model() as model:
        log_c = pm.Normal("log_C", m0[0], s0[0])
        beta = pm.Normal("beta", m0[1], s0[1])
        pm.Normal("y", log_c + beta * x, SIGMA, observed=y)
    out = []
    if nutpie:
        import nutpie as npie
    for draws, tune in budgets:
        for i, seed in enumerate(seeds):
            t0 = time.perf_counter()
            if nutpie:
                compiled = npie.compile_pymc_model(model)
                idata = npie.sample(compiled, draws=draws, tune=tune, seed=seed, progress_bar=False)
            else:
                with model:
                    idata = pm.sample(
                        draws=draws,
                        tune=tune,
                        random_seed=seed,
                        progressbar=False,
                        compute_convergence_checks=False,
                    )
            wall = time.perf_counter() - t0
            post = idata.posterior
            stacked = np.stack(
                [np.asarray(post["log_C"].values), np.asarray(post["beta"].values)], -1
            )
            out.append(
                {
                    "draws": draws,
                    "tune": tune,
                    "chains": int(stacked.shape[0]),
                    "seed": seed,
                    "warm": i > 0,
                    "wall_s": wall,
                    **errors(stacked, truth),
                    "min_ess_bulk": _min_ess(stacked),
                }
            )
    return out


def work_numpyro(budgets, seeds):
    import jax
    import numpyro
    import numpyro.distributions as dist
    from numpyro.infer import MCMC, NUTS

    jax.config.update("jax_enable_x64", True)
    numpyro.set_host_device_count(1)
    ds, y, x, m0, s0 = _peer_data()
    truth = exact(ds, "sh")

    def model(x, y=None):
        log_c = numpyro.sample("log_C", dist.Normal(m0[0], s0[0]))
        beta = numpyro.sample("beta", dist.Normal(m0[1], s0[1]))
        numpyro.sample("y", dist.Normal(log_c + beta * x, SIGMA), obs=y)

    out = []
    for draws, tune in budgets:
        for i, seed in enumerate(seeds):
            t0 = time.perf_counter()
            mcmc = MCMC(
                NUTS(model),
                num_warmup=tune,
                num_samples=draws,
                num_chains=4,
                progress_bar=False,
                chain_method="vectorized",
            )
            mcmc.run(jax.random.PRNGKey(seed), x, y)
            s = mcmc.get_samples(group_by_chain=True)
            stacked = np.stack([np.asarray(s["log_C"]), np.asarray(s["beta"])], -1)
            wall = time.perf_counter() - t0
            out.append(
                {
                    "draws": draws,
                    "tune": tune,
                    "chains": 4,
                    "seed": seed,
                    "warm": i > 0,
                    "wall_s": wall,
                    **errors(stacked, truth),
                    "min_ess_bulk": _min_ess(stacked),
                }
            )
    return out


def work_emcee(budgets, seeds):
    import emcee

    ds, y, x, m0, s0 = _peer_data()
    truth = exact(ds, "sh")

    def log_prob(t):
        r = y - t[0] - t[1] * x
        return -0.5 * (r @ r) / SIGMA**2 - 0.5 * np.sum(((t - m0) / s0) ** 2)

    out = []
    for steps in budgets:
        for i, seed in enumerate(seeds):
            rng = np.random.default_rng(seed)
            t0 = time.perf_counter()
            sampler = emcee.EnsembleSampler(32, 2, log_prob)
            sampler.run_mcmc(m0 + 1e-3 * rng.standard_normal((32, 2)), steps, progress=False)
            chain = sampler.get_chain(discard=steps // 2)  # (steps, walkers, 2)
            wall = time.perf_counter() - t0
            stacked = np.swapaxes(chain, 0, 1)
            # walkers are not independent chains: ESS from emcee's autocorrelation time
            try:
                tau = float(np.max(sampler.get_autocorr_time(discard=steps // 2, quiet=True)))
            except Exception:  # noqa: BLE001  (too short a chain for an estimate)
                tau = float("nan")
            out.append(
                {
                    "steps": steps,
                    "walkers": 32,
                    "seed": seed,
                    "warm": i > 0,
                    "wall_s": wall,
                    **errors(stacked, truth),
                    "min_ess_bulk": chain.shape[0] * chain.shape[1] / tau,
                }
            )
    return out


def work_curve_fit(seeds):
    from scipy.optimize import curve_fit

    ds, y, x, m0, s0 = _peer_data()
    truth = exact(ds, "sh")
    out = []
    for i, seed in enumerate(seeds):
        t0 = time.perf_counter()
        popt, pcov = curve_fit(lambda x, a, b: a + b * x, x, y, p0=m0)
        wall = time.perf_counter() - t0
        m, s = np.asarray(truth["mean"]), np.asarray(truth["sd"])
        sd = np.sqrt(np.diag(pcov))
        out.append(
            {
                "seed": seed,
                "warm": i > 0,
                "wall_s": wall,
                "mean_error": float(np.max(np.abs(popt - m) / s)),
                "sd_error": float(np.max(np.abs(sd - s) / s)),
                "sd_ratio": (sd / s).tolist(),
            }
        )
    return out


def work_full(budgets, reference, seeds):
    import crater_infer as ci

    campaign = ROOT / "data" / "zhao2015-design"
    t0 = time.perf_counter()
    ref = ci.fit(campaign, "sh", chains=4, draws=reference, warmup=1000, seed=999, mcse=None)
    ref_s = time.perf_counter() - t0
    names = [n for n in ref.parameters]
    post = ref.datatree.posterior
    ref_draws = np.stack([np.asarray(post[n].values).reshape(-1) for n in names], -1)
    truth = {"names": names, "mean": ref_draws.mean(0), "sd": ref_draws.std(0, ddof=1)}
    out = {
        "reference": {
            "draws": reference,
            "wall_s": ref_s,
            "parameters": names,
            "max_r_hat": ref.diagnostics.max_r_hat,
        },
        "rows": [],
    }
    for method, draws, warmup, mcse in budgets:
        for i, seed in enumerate(seeds):
            t0 = time.perf_counter()
            f = ci.fit(
                campaign, "sh", method=method, draws=draws, warmup=warmup, mcse=mcse, seed=seed
            )
            wall = time.perf_counter() - t0
            p = f.datatree.posterior
            d = np.stack([np.asarray(p[n].values).reshape(-1) for n in names], -1)
            out["rows"].append(
                {
                    "method": method,
                    "draws": draws,
                    "warmup": warmup,
                    "mcse": mcse,
                    "draws_drawn": int(f.datatree.posterior.sizes["draw"]),
                    "seed": seed,
                    "second_call": i > 0,
                    "wall_s": wall,
                    **errors(d, truth),
                    "max_r_hat": f.diagnostics.max_r_hat,
                }
            )
    return out


SIZE_FIT = """
import json, resource, sys, tempfile, time
from pathlib import Path
import numpy as np
n = int(sys.argv[1])
from crater_infer import load_campaign
from crater_infer.campaign.simulate import Block, Design, simulate, write_campaign
from crater_infer.inference import fit
liquids = ("water", "ethanol", "glycerol-50wt")
grains = ("glass-90um", "glass-215um", "glass-427um")
D = (1.5e-3, 2.5e-3, 3.5e-3, 4.5e-3)
per = max(1, round(n / 36))
design = Design("size", (Block(liquids, grains, D, tuple(np.geomspace(5e-3, 3.0, per))),))
impacts, _, truth = simulate("sh", design=design, seed=1)
impacts = impacts[[c for c in impacts.columns if not c.startswith(("dc", "Dg", "morph"))]]
with tempfile.TemporaryDirectory() as tmp:
    write_campaign(Path(tmp) / "c", impacts, None, {"title": "size"})
    ds = load_campaign(Path(tmp) / "c")
t0 = time.perf_counter()
f = fit(ds, "sh")
wall = time.perf_counter() - t0
print(json.dumps({"n": int(ds.sizes["impact"]), "wall_s": wall, "runtime_s": f.runtime,
                  "max_r_hat": f.diagnostics.max_r_hat,
                  "min_ess_bulk": min(p["ess_bulk"] for p in f.parameters.values()),
                  "pointwise_thinning": int(f.datatree.attrs["pointwise_thinning"]),
                  "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))
"""


# ----- the driver ---------------------------------------------------------------------


CACHE = None  # --cache: the spawned processes' compiled-program cache (default: empty ones)


@contextlib.contextmanager
def _cache_folder():
    """The compiled-program cache of one spawned process: an empty folder of its own (what a
    newcomer meets), or the one ``--cache`` named (a smoke run checks the driver, not
    cold timings)."""
    if CACHE is not None:
        yield str(CACHE)
        return
    with tempfile.TemporaryDirectory() as cache:
        yield cache


def _spawn(worker, *args, env=None):
    """Run ``work_<worker>(*args)`` in a fresh process with empty caches; its JSON result."""
    with _cache_folder() as cache:
        env = {
            **os.environ,
            "CRATER_INFER_JAX_CACHE": cache,
            "PYTENSOR_FLAGS": f"compiledir={cache}/pytensor",
            "NUMBA_CACHE_DIR": f"{cache}/numba",
            **(env or {}),
        }
        code = (
            f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); "
            f"from benchmarks.error_vs_runtime import work_{worker}; "
            f"print('@@' + json.dumps(work_{worker}(*json.loads(sys.argv[1]))))"
        )
        out = subprocess.run(
            [sys.executable, "-c", code, json.dumps(args)],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
        )
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("@@")]
    if out.returncode or not lines:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(lines[-1][2:])


def _installed(module):
    import importlib.util

    return importlib.util.find_spec(module) is not None


def conjugate(quick):
    seeds = [1, 2]
    rows = []
    laws = ("sh",) if quick else ("sh", "quarter")
    # (method, chains, draws, warmup, mcse): fixed budgets (mcse None) and the default
    cases = (
        [("laplace", 4, 1000, 0, None)]  # the driver's path: each method's is the same
        if quick
        else [
            ("laplace", 4, 1000, 0, None),
            ("svi", 4, 1000, 0, None),
            ("nuts", 4, 250, 200, None),
            ("nuts", 4, 1000, 200, None),
            ("nuts", 4, 4000, 500, None),
            ("nuts", 4, 1000, 200, 0.02),  # the defaults
        ]
    )
    for law in laws:
        for method, chains, draws, warmup, mcse in cases:
            got = _spawn("crater", law, method, chains, draws, warmup, mcse, seeds)
            rows.append(
                {
                    "law": law,
                    "method": method,
                    "chains": chains,
                    "draws": draws,
                    "warmup": warmup,
                    "mcse": mcse,
                    "runs": got,
                }
            )
            print(f"conjugate {law} {method} {draws} {mcse}: {_brief(got)}", flush=True)
    return rows


def peers(quick):
    seeds = [1, 2]
    out = {}
    if _installed("emcee"):
        out["emcee"] = _spawn(
            "emcee", [500, 2000] if quick else [500, 1000, 2000, 4000, 9000], seeds
        )
    else:
        out["emcee"] = {"error": "not installed (pip install -e '.[bench]')"}
    if _installed("scipy"):
        out["curve_fit"] = _spawn("curve_fit", seeds)
    if quick:
        return out
    for name, worker, budgets, extra in (
        ("pymc", "pymc", [[1000, 1000], [250, 250]], {}),
        ("nutpie", "pymc", [[1000, 1000], [250, 250]], {"nutpie": True}),
        ("numpyro_default", "numpyro", [[1000, 1000], [250, 250]], {}),
    ):
        module = {"pymc": "pymc", "nutpie": "nutpie", "numpyro_default": "numpyro"}[name]
        if not _installed(module):
            out[name] = {"error": f"{module} not installed (pip install -e '.[bench]')"}
            continue
        args = (budgets, seeds, True) if extra else (budgets, seeds)
        out[name] = _spawn(worker, *args)
        print(f"peer {name}: {_brief(out[name])}", flush=True)
    return out


def full(quick):
    if quick:
        return None
    budgets = [
        ["laplace", 1000, 0, None],
        ["svi", 1000, 0, None],
        ["nuts", 250, 100, None],
        ["nuts", 1000, 100, None],
        ["nuts", 1000, 200, None],
        ["nuts", 1000, 500, None],
        ["nuts", 4000, 500, None],
        ["nuts", 1000, 200, 0.02],  # the defaults
    ]
    got = _spawn("full", budgets, 10000, [1, 2])
    print(f"full: {_brief(got.get('rows', got))}", flush=True)
    return got


def sizes(quick):
    out = []
    for n in [100] if quick else [100, 1000, 10000, 100000]:
        with _cache_folder() as cache:
            env = {**os.environ, "CRATER_INFER_JAX_CACHE": cache}
            p = subprocess.run(
                [sys.executable, "-c", SIZE_FIT, str(n)],
                capture_output=True,
                text=True,
                env=env,
                cwd=ROOT,
            )
        if p.returncode:
            out.append({"n": n, "error": (p.stderr.strip().splitlines() or ["failed"])[-1]})
        else:
            out.append(json.loads(p.stdout.strip().splitlines()[-1]))
        print(f"size {n}: {out[-1]}", flush=True)
    return out


def overhead(quick):
    if quick:
        return None
    from benchmarks import overhead as oh

    with tempfile.NamedTemporaryFile(suffix=".json") as tmp:
        oh.main(tmp.name)
        got = json.loads(Path(tmp.name).read_text())
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "CRATER_INFER_JAX_CACHE": cache}
        cmd = [
            sys.executable,
            "-m",
            "crater_infer.cli",
            "compare",
            str(ROOT / "data" / "quarter-demo"),
            "--models",
            "sh,quarter,spreading",
            "--json",
            "--no-progress",
        ]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
        got["compare_quarter_demo_cold_s"] = time.perf_counter() - t0
        got["compare_exit"] = p.returncode
    print(f"compare quarter-demo cold: {got['compare_quarter_demo_cold_s']:.1f} s", flush=True)
    return got


def stability(quick):
    from benchmarks import stability as st

    if quick:
        st.E_GRID, st.D_GRID, st.ETA_GRID = st.E_GRID[::9], st.D_GRID[::2], st.ETA_GRID[::3]
        return {
            "laws": st.laws_and_observables(sample_every=3),
            "crossover": st.sharpest_crossover(),
        }
    return st.run()


def _brief(runs):
    if isinstance(runs, dict):
        return runs.get("error", "")
    return " | ".join(
        f"{r.get('wall_s', float('nan')):.2f} s, mean err {r.get('mean_error', float('nan')):.3f}"
        for r in runs
        if isinstance(r, dict)
    )


def machine():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    versions = {}
    for m in ("jax", "numpyro", "arviz", "pymc", "nutpie", "emcee", "scipy"):
        try:
            versions[m] = __import__(m).__version__
        except Exception:  # noqa: BLE001
            versions[m] = None
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gib": round(mem, 1),
        "python": platform.python_version(),
        "versions": versions,
        "commit": commit,
        "date": datetime.date.today().isoformat(),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run on tiny budgets")
    parser.add_argument(
        "--out", type=Path, default=HERE, help="folder for RESULTS.md (default benchmarks/)"
    )
    parser.add_argument("--only", default="conjugate,peers,full,sizes,overhead,stability")
    parser.add_argument("--render", type=Path, help="only rewrite RESULTS.md from this JSON")
    parser.add_argument(
        "--cache",
        type=Path,
        help="one compiled-program cache for every spawned process (a smoke run; the timings "
        "are then not a newcomer's: by default each process starts with an empty one)",
    )
    args = parser.parse_args(argv)
    global CACHE
    CACHE = args.cache
    if args.render:
        result = json.loads(args.render.read_text())
    else:
        sections = args.only.split(",")
        t0 = time.perf_counter()
        result = {"machine": machine(), "quick": args.quick, "shared_cache": CACHE is not None}
        for name in ("conjugate", "peers", "full", "sizes", "overhead", "stability"):
            if name in sections:
                result[name] = globals()[name](args.quick)
        result["seconds"] = time.perf_counter() - t0
    from benchmarks.results_md import write

    write(result, args.out)
    print(f"wrote {args.out / 'RESULTS.md'} in {result['seconds']:.0f} s")


if __name__ == "__main__":
    main()
