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
unpooled fit's time. Then SBC of each pooled model on the campaign's design (``calibrate
--pool``, 200 simulations, NUTS at calibrate's defaults, a worker per core): tau and each
session's level ranked beside the constants.

    python -m benchmarks.pooling         # writes results/pooling.json and its RESULTS.md section
    python -m benchmarks.pooling --sbc   # the SBC part again, keeping the fits'
    python -m benchmarks.pooling --narrow  # the narrow campaigns again (see narrow())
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


def command_seconds(folder, pool, out, repeats=3):
    """Median wall time of ``crater-infer fit FOLDER [--pool POOL]`` in a fresh process,
    the compiled programs cached (what a user waits for the second time)."""
    from benchmarks.harness import cli, timed

    argv = cli("fit", folder, "--model", "sh", "--out", out, "--force")
    if pool:
        argv += ["--pool", pool]
    timed(argv)  # fills the cache
    return statistics.median(timed(argv).wall_s for _ in range(repeats))


def narrow():
    """The unpooled fit of narrow campaigns (one liquid, one bed, one drop size: 30 heights,
    every observable), four sampler seeds each: E* known at one configuration."""
    import numpy as np

    import crater_infer as ci
    from crater_infer.campaign.simulate import simulate, write_campaign
    from tests.helpers import one_line_design

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for campaign in (0, 1):
            folder = Path(tmp) / f"narrow-{campaign}"
            impacts, transitions, _ = simulate("sh", design=one_line_design(), seed=campaign)
            write_campaign(folder, impacts, transitions, {"title": "narrow"})
            for seed in range(4):
                f = ci.fit(folder, "sh", seed=seed, sensitivity=False)
                d = f.diagnostics
                out.append(
                    {
                        "campaign": campaign,
                        "seed": seed,
                        "divergences": int(d.divergences),
                        "max_r_hat": float(d.max_r_hat),
                        "min_ess_bulk": float(d.min_ess_bulk),
                        "leapfrog_per_draw": float(np.mean(f.datatree.sample_stats.n_steps.values)),
                    }
                )
                print(json.dumps(out[-1]), flush=True)
    return out


SBC_N = 200
SBC_ARMS = ((("session",), ("Dc", "Dg")), (("session:Dc",), ("Dc",)))


def sbc(tmp):
    """SBC of each pooled model on the lab campaign's design."""
    from crater_infer.workflows.calibrate import calibrate
    from tests.helpers import own_lab

    folder, _ = own_lab(tmp, seed=0, name="sbc-design")
    out = []
    for pool, observables in SBC_ARMS:
        t0 = time.perf_counter()
        r = calibrate("sh", SBC_N, design=folder, pool=pool, observables=observables)
        s = r.summary
        out.append(
            {
                "pool": ",".join(pool),
                "observables": list(observables),
                "n_ok": s["n_ok"],
                "n": s["n"],
                "wall_s": time.perf_counter() - t0,
                "passed": bool(s["passed"]),
                "parameters": {
                    k: {"passed": v["passed"], "coverage_0.9": v["coverage"]["0.9"]}
                    for k, v in s["parameters"].items()
                },
                "fits_ok": float(r.dataset["fit_ok"].values.mean()),
            }
        )
        print(r.table(), flush=True)
    return out


def main(*args):
    sys.path.insert(0, str(ROOT))
    import crater_infer as ci
    from benchmarks.harness import commit
    from tests.helpers import own_lab

    ci.enable_compilation_cache()
    path = HERE / "results" / "pooling.json"
    if "--sbc" in args or "--narrow" in args:
        results = json.loads(path.read_text())
        if "--sbc" in args:
            with tempfile.TemporaryDirectory() as tmp:
                results["sbc"], results["sbc_commit"] = sbc(Path(tmp)), commit()
        if "--narrow" in args:
            results["narrow"], results["narrow_commit"] = narrow(), commit()
        path.write_text(json.dumps(results, indent=2) + "\n")
        write_section(results)
        return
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
        commands = []
        for pool, kind, _ in arms:
            folder = tmp / f"{kind}-0"
            for p in (",".join(pool), ""):
                seconds = command_seconds(folder, p, tmp / "fit.nc")
                commands.append({"campaign": kind, "pool": p or "-", "wall_s": seconds})
                print(json.dumps(commands[-1]), flush=True)
        results = {"commit": commit(), "seeds": list(SEEDS), "runs": runs, "commands": commands}
        results["sbc"], results["sbc_commit"] = sbc(tmp), commit()
    results["narrow"], results["narrow_commit"] = narrow(), commit()
    path.write_text(json.dumps(results, indent=2) + "\n")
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
        wall = {
            c["pool"]: c["wall_s"] for c in results.get("commands", ()) if c["campaign"] == kind
        }
        command = (
            f" As a user waits for it (`crater-infer fit`, a fresh process, programs cached, "
            f"seed 0): {wall[pool]:.1f} s against {wall['-']:.1f} s unpooled "
            f"({wall[pool] / wall['-']:.2f} times)."
            if pool in wall and "-" in wall
            else ""
        )
        verdicts.append(
            f"`--pool {pool}`: the unpooled fit's median {base:.1f} s in one process; "
            + ("every target met on every seed." if met else "a target missed (the rows above).")
            + command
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
            *sbc_lines(results),
            *narrow_lines(results),
            END,
        ]
    )
    put_section(path, START, END, section)


def narrow_lines(results):
    if "narrow" not in results:
        return []
    rows = [
        f"| {r['campaign']} | {r['seed']} | {r['divergences']} | {r['max_r_hat']:.4f} | "
        f"{r['min_ess_bulk']:.0f} | {r['leapfrog_per_draw']:.0f} |"
        for r in results["narrow"]
    ]
    return [
        "",
        f"Narrow campaigns, unpooled (commit {results['narrow_commit']}): one liquid on one bed "
        "at one drop size (water, glass-90um, 3.1 mm, 30 heights), every observable, so E* "
        "is known at one configuration; the default fit at four sampler seeds. Targets as "
        "above.",
        "",
        "| campaign | seed | divergences | max r_hat | min bulk ESS | leapfrog steps an "
        "iteration |",
        "|---|---|---|---|---|---|",
        *rows,
    ]


def sbc_lines(results):
    if "sbc" not in results:
        return []
    rows = []
    for r in results["sbc"]:
        failed = [k for k, v in r["parameters"].items() if not v["passed"]]
        cover = ", ".join(f"{k} {v['coverage_0.9']:.2f}" for k, v in r["parameters"].items())
        rows.append(
            f"| `--pool {r['pool']}` | {', '.join(r['observables'])} | {r['n_ok']} of {r['n']} "
            f"| {r['wall_s']:.0f} s | {'calibrated' if r['passed'] else 'NOT calibrated: '}"
            f"{', '.join(failed)} | {cover} |"
        )
    return [
        "",
        f"SBC of the pooled models (commit {results['sbc_commit']}): `calibrate --pool` on "
        f"the design of the lab campaign, {SBC_N} simulations, NUTS at calibrate's defaults; "
        "each simulation draws tau and every session's level from their population.",
        "",
        "| pooling | observables | simulations fitted | wall | verdict | 90% intervals' coverage |",
        "|---|---|---|---|---|---|",
        *rows,
    ]


if __name__ == "__main__":
    main(*sys.argv[1:])
