"""Fixed overhead of a fit: fresh process, second process, second fit in one process.

Measures, on this machine, what a user waits for before any result:

- ``crater-infer fit data/zhao2015-design --model sh`` (NUTS, 4 x 1000 draws, all five
  observation blocks) in a fresh process with an empty compilation cache (cold), then in
  a second process with the cache filled (warm); wall time including Python's imports;
- in one Python process, a fit of that campaign and then of a second campaign of the same
  design (another seed): the second fit's time and how many XLA compilations it caused;
- a D_c-only fit of 225 impacts, cold, in a fresh process;
- ``crater-infer predict --json``, cold and warm.

Run from the repository root:

    python -m benchmarks.overhead          # writes benchmarks/results/overhead.json
    python -m benchmarks.overhead OUT.json  # elsewhere (e.g. for a baseline checkout)
"""

import json
import sys
import tempfile
from pathlib import Path

from benchmarks.harness import cli, commit, timed

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CAMPAIGN = ROOT / "data" / "zhao2015-design"

SECOND_FIT = """
import json, sys, time
import jax
try:
    from crater_infer.inference import fit
except ImportError:  # the package before its layers were folders (a baseline run)
    from crater_infer.fit import fit
count = [0]
def listen(event, seconds, **kw):
    if event == "/jax/core/compile/backend_compile_duration":
        count[0] += 1
jax.monitoring.register_event_duration_secs_listener(listen)
t0 = time.perf_counter(); first = fit(sys.argv[1], "sh"); t1 = time.perf_counter()
n0 = count[0]; second = fit(sys.argv[2], "sh"); t2 = time.perf_counter()
print(json.dumps({"first_s": t1 - t0, "second_s": t2 - t1, "second_compiles": count[0] - n0,
                  "first_compiles": n0, "second_runtime_s": second.runtime,
                  "second_max_r_hat": second.diagnostics.max_r_hat}))
"""


def _fit(campaign, cache, *extra):
    run = timed(
        cli("fit", campaign, "--model", "sh", "--json", "--no-progress", *extra), cache=cache
    )
    got = run.json()
    return {
        "wall_s": run.wall_s,
        "runtime_s": got["runtime_s"],
        "max_r_hat": got["diagnostics"]["max_r_hat"],
        "min_ess_bulk": got["diagnostics"]["min_ess_bulk"],
        "max_mcse_over_sd": got["diagnostics"]["max_mcse_over_sd"],
        "mean_leapfrog_steps": got["diagnostics"].get("mean_leapfrog_steps"),
    }


def _dc_only(folder: Path, n=225) -> Path:
    """The first ``n`` impacts of zhao2015-design with D_c alone."""
    import csv

    rows = list(csv.reader((CAMPAIGN / "impacts.csv").open()))
    keep = [
        i
        for i, h in enumerate(rows[0])
        if h.split(" ")[0] in ("liquid", "grain", "run", "D", "h", "Dc", "Dc_err")
    ]
    folder.mkdir()
    with (folder / "impacts.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        for r in rows[: n + 1]:
            writer.writerow([r[i] for i in keep])
    return folder


def main(path=None):
    results = {"benchmark": "overhead", "commit": commit(), "machine": "2 cores, CPU, float64"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = str(tmp / "cache")
        results["fit_cold"] = _fit(CAMPAIGN, cache)
        results["fit_warm"] = _fit(CAMPAIGN, cache)
        print(
            "fit zhao2015-design: cold",
            round(results["fit_cold"]["wall_s"], 1),
            "s, warm",
            round(results["fit_warm"]["wall_s"], 1),
            "s",
        )

        other = tmp / "other"
        timed(cli("simulate", "--design", "zhao2015", "--seed", "11", "--out", other))
        second = timed([sys.executable, "-c", SECOND_FIT, CAMPAIGN, other], cache="off")
        results["second_fit_same_process"] = second.json()
        print(
            "second fit in the same process:",
            round(results["second_fit_same_process"]["second_s"], 2),
            "s,",
            results["second_fit_same_process"]["second_compiles"],
            "compilations",
        )

        dc = _dc_only(tmp / "dc225")
        results["dc_only_225_cold"] = _fit(dc, str(tmp / "cache-dc"))
        print("Dc-only 225 impacts, cold:", round(results["dc_only_225_cold"]["wall_s"], 1), "s")

        predict = cli(
            "predict",
            "--liquid",
            "water",
            "--grain",
            "glass-90um",
            "--D",
            "3.1mm",
            "--E",
            "6e-5J",
            "--json",
        )
        results["predict_cold_s"] = timed(predict, cache=tmp / "cache-p").wall_s
        results["predict_warm_s"] = timed(predict, cache=tmp / "cache-p").wall_s
        print(
            "predict --json: cold",
            round(results["predict_cold_s"], 2),
            "s, warm",
            round(results["predict_warm_s"], 2),
            "s",
        )
    path = Path(path) if path else HERE / "results" / "overhead.json"
    path.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
