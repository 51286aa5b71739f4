"""Calibration at scale: batch fits against cold fits, throughput with one and two local
Dask workers, `crater-infer calibrate --model sh --n 200`, and how many simulations it takes
to expose a miscalibrated setting.

- cold: ``crater-infer fit`` of one campaign (design ``small``, 192 impacts, sh, NUTS, every
  observable) in a fresh process with an empty compilation cache;
- batch: ``fit_many`` of 16 such campaigns (other seeds) in one fresh process, empty cache:
  the first fit compiles, the others reuse it; the cost per fit after the first against
  the cold fit;
- throughput: the same 16 fits by an embedded cluster of 1 and of 2 workers (cache filled),
  wall time including the cluster's start;
- SBC: the command of the issue, defaults (NUTS, quarter-demo's design, a worker per core);
- detection: SBC by NUTS on D_c alone at n = 10, 20, 50, 100 with the simulator's noise
  1.2 and 1.5 times the likelihood's, the fit's priors 2 times narrower, and none (the
  model itself); and, for comparison, the Laplace approximation with nothing changed.

Run from the repository root: ``python -m benchmarks.calibration`` (about 10 minutes on 2
cores); writes ``benchmarks/results/calibration.json`` and the section of ``RESULTS.md``.
"""

import json
import os
import re
import sys
import tempfile
from pathlib import Path

from benchmarks.harness import commit, timed

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
K = 16
MARK = ("<!-- calibration: written by benchmarks/calibration.py -->", "<!-- /calibration -->")

BATCH = """
import json, sys
import crater_infer as ci
from crater_infer.workflows.batch import fit_many
ci.enable_compilation_cache()
s = fit_many(sys.argv[2:], "sh", workers=int(sys.argv[1]))
print(json.dumps({"wall_s": s["wall_s"], "seconds": [r["seconds"] for r in s["campaigns"]],
                  "ok": [r["ok"] for r in s["campaigns"]], "workers": s["workers"]}))
"""

DETECT = """
import json
import crater_infer as ci
from crater_infer.workflows.calibrate import calibrate
ci.enable_compilation_cache()
out = []
for name, kw in (("noise x1.2", {"noise_scale": 1.2}), ("noise x1.5", {"noise_scale": 1.5}),
                 ("priors 2x narrower", {"prior_scale": 2.0}), ("none (the model itself)", {}),
                 ("none, fitted by Laplace", {"method": "laplace"})):
    for n in (10, 20, 50, 100):
        kw = {"method": "nuts", **kw}
        r = calibrate("sh", n, observables=("Dc",), workers=0, seed=7, **kw)
        out.append({"setting": name, "n": n, "passed": r.passed,
                    "failed": [p for p, v in r.summary["parameters"].items() if not v["passed"]]})
print(json.dumps(out))
"""


def _run(cmd, env):
    run = timed(cmd, env=env)
    return run.wall_s, run.stdout


def detection_only():
    """Run the detection part again, keeping the rest of calibration.json."""
    path = HERE / "results" / "calibration.json"
    res = json.loads(path.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "CRATER_INFER_JAX_CACHE": str(Path(tmp) / "cache")}
        wall, out = _run([sys.executable, "-c", DETECT], env)
    res["detection"], res["detection_wall_s"] = json.loads(out), wall
    res["detection_commit"] = commit()
    path.write_text(json.dumps(res, indent=2) + "\n")
    write_section(res)


def main():
    from crater_infer.campaign import simulate_campaign

    res = {"benchmark": "calibration", "commit": commit(), "machine": "2 cores, CPU, float64"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = [
            str(simulate_campaign(tmp / f"c{k}", "sh", design="small", seed=100 + k))
            for k in range(K)
        ]
        env = {**os.environ, "CRATER_INFER_JAX_CACHE": str(tmp / "cache")}
        cli = [sys.executable, "-m", "crater_infer.cli"]
        wall, out = _run([*cli, "fit", paths[0], "--model", "sh", "--json", "--no-progress"], env)
        res["cold_fit_s"] = wall
        print("cold fit", round(wall, 1), "s", flush=True)
        env2 = {**os.environ, "CRATER_INFER_JAX_CACHE": str(tmp / "cache2")}  # empty again
        wall, out = _run([sys.executable, "-c", BATCH, "0", *paths], env2)
        got = json.loads(out)
        rest = sorted(got["seconds"][1:])
        res["batch"] = {
            "process_wall_s": wall,
            "first_fit_s": got["seconds"][0],
            "median_later_fit_s": rest[len(rest) // 2],
            "later_over_cold": rest[len(rest) // 2] / res["cold_fit_s"],
            "all_ok": all(got["ok"]),
        }
        print("batch", res["batch"], flush=True)
        res["throughput"] = {}
        for workers in (1, 2):
            wall, out = _run([sys.executable, "-c", BATCH, str(workers), *paths], env2)
            got = json.loads(out)
            res["throughput"][str(workers)] = {
                "process_wall_s": wall,
                "batch_wall_s": got["wall_s"],
                "fits_per_s": K / got["wall_s"],
                "mean_fit_s": sum(got["seconds"]) / K,
            }
            print("workers", workers, res["throughput"][str(workers)], flush=True)
        wall, out = _run(
            [*cli, "calibrate", "--model", "sh", "--n", "200", "--out", str(tmp / "sbc")]
            + ["--json", "--no-progress"],
            env2,
        )
        s = json.loads(out)
        res["sbc"] = {
            "wall_s": wall,
            "n_ok": s["n_ok"],
            "passed": s["passed"],
            "seconds_per_fit": s["seconds_per_fit"],
            "workers": s["workers"],
            "fits_failing_checks": s["fits_failing_checks"],
            "parameters": {
                k: {"passed": v["passed"], "coverage_90": v["coverage"]["0.9"]}
                for k, v in s["parameters"].items()
            },
        }
        print("sbc", res["sbc"], flush=True)
        wall, out = _run([sys.executable, "-c", DETECT], env2)
        res["detection"] = json.loads(out)
        res["detection_wall_s"] = wall
    (HERE / "results" / "calibration.json").write_text(json.dumps(res, indent=2) + "\n")
    write_section(res)


def section(res) -> str:
    b, t = res["batch"], res["throughput"]
    lines = [
        MARK[0],
        "## Calibration and batches",
        "",
        f"`python -m benchmarks.calibration`, commit {res['commit']}, {res['machine']}.",
        "",
        "| what | result |",
        "|---|---|",
        f"| one fit, fresh process, empty caches (design `small`, sh, NUTS, every observable) "
        f"| {res['cold_fit_s']:.1f} s |",
        f"| batch of {K} such campaigns in one process: first fit (compiles) | "
        f"{b['first_fit_s']:.1f} s |",
        f"| the same, each later fit (median) | {b['median_later_fit_s']:.2f} s = "
        f"{100 * b['later_over_cold']:.0f}% of the cold fit |",
    ]
    for w in ("1", "2"):
        lines.append(
            f"| {K} fits on an embedded Dask cluster of {w} worker{'s' if w == '2' else ''} "
            f"(cache filled; start included) | {t[w]['batch_wall_s']:.1f} s, "
            f"{t[w]['fits_per_s']:.2f} fits/s |"
        )
    s = res["sbc"]
    failed = [k for k, v in s["parameters"].items() if not v["passed"]]
    lines.append(
        f"| `crater-infer calibrate --model sh --n 200` ({s['workers']} workers, NUTS, 11 "
        f"constants) | {s['wall_s']:.0f} s, {s['seconds_per_fit']:.2f} s per fit; "
        + ("every parameter passes" if s["passed"] else f"fails: {', '.join(failed)}")
        + " |"
    )
    lines += [
        "",
        "How many simulations expose a miscalibrated setting (NUTS unless said, D_c alone, "
        "99% simultaneous band per parameter; FAIL lists the parameters caught; commit "
        f"{res.get('detection_commit', res['commit'])}):",
        "",
    ]
    settings = list(dict.fromkeys(d["setting"] for d in res["detection"]))
    ns = sorted({d["n"] for d in res["detection"]})
    lines.append("| setting | " + " | ".join(f"n = {n}" for n in ns) + " |")
    lines.append("|---|" + "---|" * len(ns))
    for name in settings:
        cells = []
        for n in ns:
            d = next(d for d in res["detection"] if d["setting"] == name and d["n"] == n)
            cells.append("pass" if d["passed"] else "FAIL " + ", ".join(d["failed"]))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append(MARK[1])
    return "\n".join(lines)


def write_section(res, path=HERE / "RESULTS.md"):
    """Put the section into RESULTS.md, replacing an earlier one."""
    text = path.read_text()
    new = section(res)
    pattern = re.escape(MARK[0]) + ".*?" + re.escape(MARK[1])
    text = (
        re.sub(pattern, lambda _: new, text, flags=re.S)
        if MARK[0] in text
        else (text.rstrip("\n") + "\n\n" + new + "\n")
    )
    path.write_text(text)


if __name__ == "__main__":
    detection_only() if sys.argv[1:] == ["--detection"] else main()
