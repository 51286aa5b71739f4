"""One NUTS program over the compared laws (the law an index, ``lax.switch``) against one
NUTS program per law.

``report --demo`` and ``compare`` fit several laws to one campaign; their data and padded
shapes are the same, their parameter vectors are not. The switched potential takes the
longest law's flat vector: law k's potential of its first d_k coordinates, plus a standard
normal's of the rest (coordinates that NUTS then explores for nothing, in the metric's
identity block). The package's NUTS runner (NumPyro's ``hmc()``, chains in sequence) is
built on each potential; for each arm, in a fresh process with the caches off:

- the steps programs' compile seconds (wall: one switched program, or the per-law programs
  one after another, as a comparison's fits make them),
- warm sampling: per law, the steps program's seconds per iteration (warmup and draws of
  the package's budget, from the same Laplace start), and the leapfrog steps per draw.

    python -m benchmarks.law_switch   # writes benchmarks/results/law_switch.json
"""

import json
import sys
from pathlib import Path

from benchmarks.processes import run_child

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LAWS = ("sh", "quarter", "spreading")
CAMPAIGN = ROOT / "data" / "zhao2015-design"

CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
import crater_infer as ci
from crater_infer.inference import program_store as ahead
from crater_infer.inference import samplers
from crater_infer.inference.fit import fit

arm, campaign, laws = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
ci.disable_compilation_cache()
fits = {law: fit(campaign, law, method="laplace", draws=100, sensitivity=False) for law in laws}
infos = {law: f.transforms for law, f in fits.items()}
sizes = {law: infos[law].unravel_size for law in laws}
width = max(sizes.values())
problem = fits[laws[0]].problem
data, obs = problem.data, problem.obs
d0 = {law: infos[law].flat_potential for law in laws}


def padded(law):
    d = sizes[law]

    def potential(v, data, obs):
        return d0[law](v[:d], data, obs) + 0.5 * jnp.sum(v[d:] ** 2)

    return potential


class Info:
    # what NutsRunner reads of a Transforms: the flat potential, its size, its programs
    def __init__(self, potential, size):
        self.flat_potential, self.unravel_size, self.compiled = potential, size, {}

    def program(self, name, fn, example, before_export=None):
        if name not in self.compiled:
            self.compiled[name] = ahead.Program(
                fn, example, None, name=name, before_export=before_export
            )
        return self.compiled[name]


if arm == "switch":
    branches = [padded(law) for law in laws]

    def switched(v, data, obs):
        data, k = data
        return jax.lax.switch(k, [lambda v, b=b: b(v, data, obs) for b in branches], v)

    shared = Info(switched, width)
    runners = {law: (shared, (data, jnp.asarray(i)), width) for i, law in enumerate(laws)}
else:
    runners = {law: (Info(d0[law], sizes[law]), data, sizes[law]) for law in laws}

t = time.perf_counter()
made = {}
for law in laws:
    info, args, d = runners[law]
    if id(info) not in made:
        made[id(info)] = samplers.NutsRunner(info, 4, 1000, 200, 0.85)
        for program in made[id(info)].programs(args, obs):
            program._future.result()
compile_s = time.perf_counter() - t

out = {"arm": arm, "compile_s": compile_s, "laws": {}}
for law in laws:
    info, args, d = runners[law]
    runner = made[id(info)]
    mode = fits[law].mode
    mean = np.zeros(d); mean[: sizes[law]] = mode.flat
    cov = np.eye(d); cov[: sizes[law], : sizes[law]] = mode.cov
    init, steps = runner.programs(args, obs)
    keys = samplers.split(np.asarray(samplers.prng_key(1)), 4)
    u0 = samplers.gaussian_draws(mean, cov, samplers.prng_key(2), (4,))
    one = jax.value_and_grad(info.flat_potential)
    pe, grad = jax.vmap(one, in_axes=(0, None, None))(u0, args, obs)
    state = init(keys, u0, np.asarray(pe), np.asarray(grad), cov, args, obs)
    buffers = tuple(np.zeros(b.shape, b.dtype) for b in samplers._buffers(state, 1000))
    state, buffers = steps(state, buffers, 1000, 200, args, obs)  # warmup, also warms up
    jax.block_until_ready(state)
    t = time.perf_counter()
    for start in range(0, 1000, 250):
        state, buffers = steps(state, buffers, start, 250, args, obs)
    jax.block_until_ready(buffers)
    out["laws"][law] = {
        "ms_per_draw": (time.perf_counter() - t) / 1000 * 1e3,
        "leapfrog_per_draw": float(np.asarray(buffers[2]).mean()),
        "dimension": d,
    }
print(json.dumps(out))
"""


def run_one(arm):
    return run_child(CHILD, arm, CAMPAIGN, ",".join(LAWS))


REPEATS = 2


def main(out=HERE / "results" / "law_switch.json"):
    from benchmarks.harness import commit as _commit

    results = {"commit": _commit(), "laws": list(LAWS), "runs": []}
    for _ in range(REPEATS):
        for arm in ("per-law", "switch"):
            results["runs"].append(run_one(arm))
            print(json.dumps(results["runs"][-1]), flush=True)
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


START = "<!-- law-switch: written by benchmarks/law_switch.py -->"
END = "<!-- /law-switch -->"


def write_section(results, path=HERE / "RESULTS.md"):
    import statistics

    from benchmarks.sections import put_section

    rows, median = [], {}
    for arm in ("per-law", "switch"):
        runs = [r for r in results["runs"] if r["arm"] == arm]
        compile_s = statistics.median(r["compile_s"] for r in runs)
        for law in results["laws"]:
            ms = statistics.median(r["laws"][law]["ms_per_draw"] for r in runs)
            steps = statistics.median(r["laws"][law]["leapfrog_per_draw"] for r in runs)
            dim = runs[0]["laws"][law]["dimension"]
            median[arm, law], median[arm] = ms, compile_s
            rows.append(
                f"| {arm} | {compile_s:.1f} s | {law} | {dim} | {ms:.2f} ms | {steps:.2f} |"
            )
    section = "\n".join(
        [
            START,
            "## One NUTS program over the laws",
            "",
            f"`python -m benchmarks.law_switch`, commit {results['commit']}: zhao2015-design, "
            f"the laws {', '.join(results['laws'])}, 4 chains, 200 warmup and 1000 draws "
            "from the Laplace start, a fresh process per arm with the caches off, medians "
            f"of {len(results['runs']) // 2} runs. Per law: one steps program each, "
            "compiled one after another; switch: one steps program for every law, its "
            "potential `lax.switch` over the laws' potentials on the longest law's vector.",
            "",
            "| arm | steps programs' compile (wall) | law | dimension | warm sampling per "
            "draw | leapfrog per draw |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            f"The switched program compiles in {median['switch'] / median['per-law']:.2f} "
            "times the per-law programs' time, and samples "
            + ", ".join(
                f"{law} at {median['switch', law] / median['per-law', law]:.2f}"
                for law in results["laws"]
            )
            + " times their time a draw"
            + (
                ": it slows warm sampling, so the package keeps one program per law."
                if any(median["switch", law] > median["per-law", law] for law in results["laws"])
                else "."
            ),
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main(*sys.argv[1:])
