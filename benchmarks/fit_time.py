"""Wall time of a fit, cold and warm, beside its Monte Carlo error.

Fits the shipped zhao2015-design campaign (498 impacts, all five observation blocks) with
the sh law, by NUTS at several draw counts and by Laplace and SVI, each in a fresh process
with an empty compilation cache (cold) and again with the cache filled (warm). Reports
run time against the largest Monte Carlo standard error of a posterior mean relative to
its posterior sd: what more time buys. Run:

    python benchmarks/fit_time.py            # writes benchmarks/results/fit_time.json
"""

import json
from pathlib import Path

from benchmarks.harness import cli, fresh_cache, timed

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CASES = [
    ("laplace", 4, 1000, 0),
    ("svi", 4, 1000, 0),
    ("nuts", 4, 250, 250),
    ("nuts", 4, 1000, 500),
    ("nuts", 4, 4000, 500),
]


def run(method, chains, draws, warmup, cache):
    cmd = cli(
        "fit",
        ROOT / "data" / "zhao2015-design",
        "--model",
        "sh",
        "--method",
        method,
        "--chains",
        chains,
        "--draws",
        draws,
        "--warmup",
        warmup,
        "--json",
        "--no-progress",
    )
    got = timed(cmd, cache=cache, accept=(0,)).json()
    return {
        "method": method,
        "chains": chains,
        "draws": draws,
        "warmup": warmup,
        "runtime_s": got["runtime_s"],
        "max_mcse_over_sd": got["diagnostics"]["max_mcse_over_sd"],
        "divergences": got["diagnostics"]["divergences"],
        "max_r_hat": got["diagnostics"]["max_r_hat"],
        "beta": got["parameters"]["beta"],
    }


def main():
    rows = []
    for method, chains, draws, warmup in CASES:
        with fresh_cache() as cache:
            cold = run(method, chains, draws, warmup, cache)
            warm = run(method, chains, draws, warmup, cache)
        rows.append({"cold": cold, "warm": warm})
        print(
            f"{method:8s} draws {draws:5d}: cold {cold['runtime_s']['total']:6.1f} s, warm "
            f"{warm['runtime_s']['total']:6.1f} s, max mcse/sd {warm['max_mcse_over_sd']:.4f}"
        )
    out = {
        "benchmark": "fit_time",
        "campaign": "data/zhao2015-design",
        "model": "sh",
        "machine": "2 cores, CPU, float64",
        "rows": rows,
    }
    (HERE / "results" / "fit_time.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
