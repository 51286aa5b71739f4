"""Pooled fits at default settings: does NUTS mix where a partially pooled level is a funnel?

Campaigns of the kind a lab keeps (tests/helpers.py ``own_lab``: two liquids and three beds
of the lab's own ``materials.csv``, per-drop D, heights in cm, 72 impacts over three
sessions, D_c and D_g on every row, depths on a third), each at several seeds:

- ``--pool session`` (the law's prefactor per session) on a campaign with no session effect;
- ``--pool session:Dc`` (a D_c measurement scale per session) on one whose session s2
  measures D_c 5% large;
- the same campaigns unpooled, for the time.

Per fit: divergent transitions, the largest r_hat and the smallest bulk ESS over every
parameter, the mean leapfrog steps an iteration, the seconds (warm: every program compiled
by a first fit), and for the drift whether the 94% interval of ``scale_Dc_session[s2]``
holds 1.05. The targets: no divergence, r_hat <= 1.01, bulk ESS >= 400, at most twice the
unpooled fit's time.

    python -m benchmarks.pooling   # writes results/pooling.json and its RESULTS.md section
"""

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SEEDS = (0, 1, 2, 3, 4)
START = "<!-- pooling: written by benchmarks/pooling.py -->"
END = "<!-- /pooling -->"


def measure(folder, pool, seed):
    import numpy as np

    import crater_infer as ci

    t0 = time.perf_counter()
    f = ci.fit(folder, "sh", pool=pool, sensitivity=False, seed=seed)
    seconds = time.perf_counter() - t0
    d = f.diagnostics
    out = {
        "pool": ",".join(pool) or "-",
        "seed": seed,
        "seconds": seconds,
        "divergences": int(d.divergences),
        "max_r_hat": float(d.max_r_hat),
        "min_ess_bulk": float(d.min_ess_bulk),
        "leapfrog_per_draw": float(np.mean(f.datatree["sample_stats"]["n_steps"].values)),
    }
    post = f.datatree.posterior
    if "scale_Dc_session" in post:
        s2 = post["scale_Dc_session"].sel(session="s2").values.ravel()
        lo, hi = np.quantile(s2, (0.03, 0.97))
        out["scale_s2"] = [float(np.median(s2)), float(lo), float(hi)]
        out["drift_covered"] = bool(lo < 1.05 < hi)
    return out


def main():
    sys.path.insert(0, str(ROOT))
    import crater_infer as ci
    from benchmarks.harness import commit
    from tests.helpers import own_lab

    ci.enable_compilation_cache()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        arms = (("session",), "plain", None), (("session:Dc",), "drift", {"s2": 1.05})
        for pool, kind, drift in arms:
            warm, _ = own_lab(tmp, seed=99, drift=drift, name=f"warm-{kind}")
            measure(warm, pool, 0), measure(warm, (), 0)  # compile both programs first
            for seed in SEEDS:
                folder, _ = own_lab(tmp, seed=seed, drift=drift, name=f"{kind}-{seed}")
                for p in (pool, ()):
                    runs.append({"campaign": kind, **measure(folder, p, seed)})
                    print(json.dumps(runs[-1]), flush=True)
    results = {"commit": commit(), "seeds": list(SEEDS), "runs": runs}
    (HERE / "results" / "pooling.json").write_text(json.dumps(results, indent=2) + "\n")
    write_section(results)


def write_section(results, path=HERE / "RESULTS.md"):
    from benchmarks.sections import put_section

    rows, verdicts = [], []
    for kind, pool in (("plain", "session"), ("drift", "session:Dc")):
        pooled = [r for r in results["runs"] if r["campaign"] == kind and r["pool"] == pool]
        plain = [r for r in results["runs"] if r["campaign"] == kind and r["pool"] == "-"]
        base = statistics.median(r["seconds"] for r in plain)
        for r in pooled:
            cover = ""
            if "scale_s2" in r:
                m, lo, hi = r["scale_s2"]
                cover = f"{m:.3f} [{lo:.3f}, {hi:.3f}]"
            rows.append(
                f"| `--pool {pool}` | {r['seed']} | {r['divergences']} | {r['max_r_hat']:.4f} "
                f"| {r['min_ess_bulk']:.0f} | {r['leapfrog_per_draw']:.0f} | {r['seconds']:.1f} "
                f"| {r['seconds'] / base:.2f} | {cover} |"
            )
        met = all(
            r["divergences"] == 0
            and r["max_r_hat"] <= 1.01
            and r["min_ess_bulk"] >= 400
            and r["seconds"] <= 2 * base
            and r.get("drift_covered", True)
            for r in pooled
        )
        verdicts.append(
            f"`--pool {pool}`: the unpooled fit's median {base:.1f} s; "
            + ("every target met on every seed." if met else "a target missed (the rows above).")
        )
    section = "\n".join(
        [
            START,
            "## Pooled fits at default settings",
            "",
            f"`python -m benchmarks.pooling`, commit {results['commit']}: the lab campaign of "
            "the tests (72 impacts, its own materials, three sessions), NUTS at default "
            "settings, warm. `--pool session` on a campaign with no session effect, `--pool "
            "session:Dc` on one whose session s2 measures D_c 5% large (its scale's median "
            "and 94% interval). Targets: no divergent transition, r_hat <= 1.01 and bulk "
            "ESS >= 400 over every parameter, at most twice the unpooled fit's time.",
            "",
            "| pooling | seed | divergences | max r_hat | min bulk ESS | leapfrog steps an "
            "iteration | seconds | / unpooled | scale_Dc_session[s2] |",
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            *verdicts,
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main()
