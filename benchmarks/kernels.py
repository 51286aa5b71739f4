"""The NUTS kernel: NumPyro's ``hmc()`` (the package's), NUTS assembled from NumPyro's pure
pieces, and BlackJAX's NUTS (``benchmarks/pure_kernels.py``), on the same potential.

All run NUTS in the same fixed dense metric (the Laplace covariance), the step size
adapted by dual averaging over the same warmup, on the same potential (NumPyro's
``potential_energy`` of the flat unconstrained vector). The package's runner
(``numpyro-hmc``) runs its chains one after another inside its program;
``numpyro-hmc-vmapped`` is it with the chains vectorised, as the other two. For each
kernel and campaign, in a fresh process with the compilation caches off:

- XLA compile CPU-seconds of the initialisation and steps programs,
- the size of the lowered steps program (characters of StableHLO text),
- leapfrog steps per draw,
- ESS per second of sampling, warm (a second fit in the same process), the smallest bulk
  ESS over the parameters divided by the sampling phase's wall time.

NumPyro's ``hmc()`` keeps its settings (tree depth, the adaptation's update) in closure
variables that its ``init_kernel`` sets; the package traces the initialisation
(abstractly) before tracing the steps wherever the initialisation came from the store.
The other two take every setting as an argument or state.

    python -m benchmarks.kernels     # writes benchmarks/results/kernels.json
"""

import json
import sys
from pathlib import Path

from benchmarks.processes import run_child

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
KERNELS = ("numpyro-hmc", "numpyro-hmc-vmapped", "numpyro-pure", "blackjax")
CAMPAIGNS = {"zhao2015-design (sh, 5 observables)": ROOT / "data" / "zhao2015-design"}

CHILD = r"""
import json, sys, time
import functools
import jax, jax.numpy as jnp, numpy as np
import crater_infer as ci
from crater_infer.inference import samplers

kernel, campaign, blocks = sys.argv[1], sys.argv[2], sys.argv[3]
blocks = tuple(blocks.split(",")) if blocks else None

if kernel == "numpyro-hmc-vmapped":  # the package's runner with its chains vectorised
    samplers.NutsRunner.SEQUENTIAL = False
elif kernel != "numpyro-hmc":  # the package's runner is NumPyro's hmc()
    from benchmarks import pure_kernels

    samplers.NutsRunner = {
        "numpyro-pure": pure_kernels.PureRunner,
        "blackjax": pure_kernels.BlackjaxRunner,
    }[kernel]

ci.disable_compilation_cache()
t, cpu0 = time.perf_counter(), time.process_time()
cold = ci.fit(campaign, "sh", observables=blocks)
cold_s, cold_cpu = time.perf_counter() - t, time.process_time() - cpu0
warm = ci.fit(campaign, "sh", observables=blocks, seed=1)
runner = warm.sampler
init, steps = runner.programs(warm.problem.data, warm.problem.obs)
cpu = {"init": init.compile_s, "steps": steps.compile_s}  # the compiling thread's CPU time
n_steps = np.asarray(warm.datatree.sample_stats["n_steps"].values)
ess = min(p["ess_bulk"] for p in warm.parameters.values())
print(json.dumps({
    "kernel": kernel,
    "cold_fit_s": cold_s,
    "cold_fit_cpu_s": cold_cpu,
    "cold_xla_compile_s": cold.runtime["compile"],
    "compile_cpu_s": cpu,
    "lowered_chars": {"init": init.size(), "steps": steps.size()},
    "leapfrog_per_draw": float(n_steps.mean()),
    "draws": int(n_steps.size),
    "sampling_s_warm": warm.runtime["sampling"],
    "min_ess_bulk": ess,
    "ess_per_s_warm": ess / warm.runtime["sampling"],
    "means": {k: v["mean"] for k, v in warm.parameters.items()},
    "divergences": warm.diagnostics.divergences,
}))
"""


def run_one(kernel, campaign, blocks=""):
    return run_child(CHILD, kernel, campaign, blocks)


def main(out=HERE / "results" / "kernels.json"):
    from benchmarks.harness import commit as _commit

    results = {"commit": _commit(), "campaigns": {}}
    cases = dict(CAMPAIGNS)
    for name, campaign in cases.items():
        for blocks in ("", "Dc"):
            label = name if not blocks else f"{name.split(' ')[0]} (sh, D_c only)"
            results["campaigns"][label] = {
                kernel: run_one(kernel, campaign, blocks) for kernel in KERNELS
            }
            print(label, json.dumps(results["campaigns"][label], indent=1)[:2000], flush=True)
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


START, END = "<!-- kernels: written by benchmarks/kernels.py -->", "<!-- /kernels -->"


def write_section(results, path=HERE / "RESULTS.md"):
    from benchmarks.sections import put_section

    rows = []
    for campaign, by_kernel in results["campaigns"].items():
        for kernel, r in by_kernel.items():
            rows.append(
                f"| {campaign} | {kernel} | {r['compile_cpu_s']['init']:.1f} + "
                f"{r['compile_cpu_s']['steps']:.1f} | {r['lowered_chars']['steps'] / 1e3:.0f}k | "
                f"{r['leapfrog_per_draw']:.2f} | {r['sampling_s_warm']:.2f} s | "
                f"{r['ess_per_s_warm']:.0f} | {r['cold_fit_s']:.1f} s, "
                f"{r['cold_fit_cpu_s']:.0f} CPU s, XLA {r['cold_xla_compile_s']:.0f} s |"
            )
    section = "\n".join(
        [
            START,
            "## The NUTS kernel",
            "",
            f"`python -m benchmarks.kernels`, commit {results['commit']}: the same potential, "
            "metric (the Laplace covariance), starting points, warmup (200, step size only) and "
            "early stopping; compile CPU-seconds of the initialisation and steps programs "
            "(the compiling thread's CPU time; XLA's own worker threads add to it), the steps "
            "program's StableHLO size, "
            "leapfrog steps per draw, and the warm sampling phase (warmup and draws) with its "
            "smallest bulk ESS per second.",
            "",
            "| campaign | kernel | compiling thread CPU s (init + steps) | steps program "
            "| leapfrog per draw | sampling, warm | min ESS/s "
            "| cold fit (wall, process CPU, XLA compiling) |",
            "|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            "XLA's compile time (summed over every program of the fit) is what a cold fit "
            "waits for, and it is the same for the kernels within 10%: the kernel is not "
            "what makes a cold fit slow; the potential (the E* solve inside every leapfrog "
            "step) is. The package keeps NumPyro's `hmc()`, its chains run one after another "
            "inside the steps program (`jax.lax.map` over the chains): the same draws as "
            "the vectorised chains (`numpyro-hmc-vmapped`), a smaller "
            "program, and faster, since a vectorised tree-building loop runs every chain "
            "until the slowest one's tree is built. `hmc()` keeps its settings in "
            "closure variables that its `init_kernel` sets, so the package traces the "
            "initialisation (abstractly, nothing runs) before tracing the steps wherever "
            "the initialisation's export came from the store: "
            "tracing the steps never depends on which programs a cache folder held.",
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main(*sys.argv[1:])
