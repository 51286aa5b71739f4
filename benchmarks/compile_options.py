"""XLA's optimisation level for the package's programs: compile time against run time.

For each LLVM optimisation level (``xla_backend_optimization_level`` 2, XLA's default; 1,
the package's; 0), in a fresh process with the compilation caches off, a cold fit of
zhao2015-design (sh, every observable, and D_c alone) then three warm fits (seeds 1-3):

- the cold fit's wall time and XLA's compiling seconds (summed over its programs),
- the NUTS steps program's compile seconds (wall, in its compiling thread),
- the warm sampling phase per draw (warmup included), the median of the three fits,
- the posterior mean of beta of the cold fit (the levels must give the same draws).

Runs are interleaved (level 2, 1, 0, then again) so that a machine whose speed drifts
within the hour weighs on every level alike.

    python -m benchmarks.compile_options   # writes benchmarks/results/compile_options.json
"""

import json
import statistics
import sys
from pathlib import Path

from benchmarks.processes import run_child

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LEVELS = (2, 1, 0)
REPEATS = 3
CAMPAIGN = ROOT / "data" / "zhao2015-design"

CHILD = r"""
import json, sys, time
import jax
compiles = []
def listen(event, seconds, **kw):
    if event == "/jax/core/compile/backend_compile_duration":
        compiles.append(seconds)
jax.monitoring.register_event_duration_secs_listener(listen)
import crater_infer as ci
from crater_infer.inference import program_store as ahead

level, campaign, blocks = int(sys.argv[1]), sys.argv[2], sys.argv[3]
ahead.COMPILER_OPTIONS = {"xla_backend_optimization_level": level}
blocks = tuple(blocks.split(",")) if blocks else None
ci.disable_compilation_cache()
t = time.perf_counter()
cold = ci.fit(campaign, "sh", observables=blocks)
cold_s, cold_compile_s = time.perf_counter() - t, sum(compiles)
steps = next(v for k, v in cold.runtime["programs"].items() if k.endswith("-steps"))
per_draw = []
for seed in (1, 2, 3):
    warm = ci.fit(campaign, "sh", observables=blocks, seed=seed)
    iterations = warm.datatree.posterior.sizes["draw"] + warm.datatree.attrs["warmup"]
    per_draw.append(warm.runtime["sampling"] / iterations * 1e3)
print(json.dumps({
    "level": level,
    "cold_fit_s": cold_s,
    "xla_compile_s": cold_compile_s,
    "steps_compile_cpu_s": steps["compile_cpu_s"],
    "sampling_ms_per_iteration": per_draw,
    "beta_mean": cold.parameters["beta"]["mean"],
}))
"""


def run_one(level, blocks=""):
    return run_child(CHILD, level, CAMPAIGN, blocks)


def main(out=HERE / "results" / "compile_options.json"):
    from benchmarks.harness import commit as _commit

    results = {"commit": _commit(), "cases": {}}
    for label, blocks in (("every observable", ""), ("D_c only", "Dc")):
        runs = {level: [] for level in LEVELS}
        for _ in range(REPEATS):
            for level in LEVELS:
                runs[level].append(run_one(level, blocks))
                print(label, json.dumps(runs[level][-1]), flush=True)
        results["cases"][label] = {str(k): v for k, v in runs.items()}
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


START = "<!-- compile-options: written by benchmarks/compile_options.py -->"
END = "<!-- /compile-options -->"


def write_section(results, path=HERE / "RESULTS.md"):
    from benchmarks.sections import put_section

    rows = []
    for label, by_level in results["cases"].items():
        for level, runs in by_level.items():
            median = lambda key: statistics.median(r[key] for r in runs)
            warm = statistics.median(x for r in runs for x in r["sampling_ms_per_iteration"])
            betas = sorted({f"{r['beta_mean']:.10f}" for r in runs})
            rows.append(
                f"| {label} | {level} | {median('cold_fit_s'):.1f} s | "
                f"{median('xla_compile_s'):.1f} s | {median('steps_compile_cpu_s'):.1f} s | "
                f"{warm:.2f} ms | {', '.join(betas)} |"
            )

    def ratio(label, level, key):
        runs = results["cases"][label]
        if key == "sampling_ms_per_iteration":
            pick = lambda lv: statistics.median(x for r in runs[lv] for x in r[key])
        else:
            pick = lambda lv: statistics.median(r[key] for r in runs[lv])
        return pick(level) / pick("2")

    found = [
        f"{label}: level 1 compiles {100 * (1 - ratio(label, '1', 'xla_compile_s')):.0f}% "
        f"less than level 2, its warm sampling taking "
        f"{ratio(label, '1', 'sampling_ms_per_iteration'):.2f} times as long; level 0 compiles "
        f"{100 * (1 - ratio(label, '0', 'xla_compile_s')):.0f}% less and samples "
        f"{ratio(label, '0', 'sampling_ms_per_iteration'):.1f} times slower"
        for label in results["cases"]
    ]
    section = "\n".join(
        [
            START,
            "## XLA's optimisation level",
            "",
            f"`python -m benchmarks.compile_options`, commit {results['commit']}: "
            "zhao2015-design, sh, NUTS at the defaults, a fresh process per run with the "
            f"caches off, levels interleaved, medians of {REPEATS} runs (warm sampling: of "
            f"{3 * REPEATS} fits). The package compiles its programs at level 1 "
            "(`crater_infer.inference.program_store.COMPILER_OPTIONS`).",
            "",
            "| campaign | LLVM level | cold fit | XLA compiling (summed) | NUTS steps compile "
            "(its thread) | warm sampling per iteration | posterior mean of beta |",
            "|---|---|---|---|---|---|---|",
            *rows,
            "",
            "Medians against level 2: " + "; ".join(found) + ".",
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main(*sys.argv[1:])
