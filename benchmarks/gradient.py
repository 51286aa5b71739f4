"""The potential's value and gradient, as NUTS's leapfrog meets it: microseconds a call
inside one compiled loop of 2,000 calls, for zhao2015-design with every observable and
without some (the morphology labels, E*), and with the morphology labels' likelihood in its
former form (the Bernoulli of the logits log Phi(z) - log Phi(-z): two log_ndtr and a
softplus a label), the arms' runs interleaved, the fastest of nine each (this machine's
speed varies by half from minute to minute).

    python -m benchmarks.gradient   # writes results/gradient.json and its RESULTS.md section
"""

import json
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
START = "<!-- gradient: written by benchmarks/gradient.py -->"
END = "<!-- /gradient -->"
CALLS = 2000
ARMS = {
    "every observable": None,
    "without morphology": ("Dc", "dc", "Dg", "Estar"),
    "without morphology and E*": ("Dc", "dc", "Dg"),
}


class _Logits:
    """The former morphology likelihood, for the comparison: Bernoulli(logits)."""

    def __new__(cls, z):
        import numpyro.distributions as dist
        from jax.scipy.special import log_ndtr

        return dist.Bernoulli(logits=log_ndtr(z) - log_ndtr(-z))


def program(observables, former=False):
    """The compiled loop of value-and-gradient calls, and its starting point."""
    import jax
    import numpy as np
    from numpyro.infer.util import potential_energy

    from crater_infer.inference.problem import build_problem
    from crater_infer.inference.transforms import model_transforms
    from crater_infer.models import crater

    problem = build_problem(ROOT / "data" / "zhao2015-design", "sh", observables=observables)
    compiled_model = model_transforms(problem)

    def potential(u):  # the package's potential, traced here (not its compiled copy)
        return potential_energy(problem.model, (problem.data,), {"obs": problem.obs}, u)

    def loop(v):
        def body(i, c):
            _, g = jax.value_and_grad(lambda u: potential(compiled_model.unravel(u)))(c)
            return c + 1e-9 * g

        return jax.lax.fori_loop(0, CALLS, body, v)

    run = jax.jit(loop)
    v = np.zeros(compiled_model.unravel_size)
    kept, crater.Probit = crater.Probit, (_Logits if former else crater.Probit)
    try:
        run(v).block_until_ready()  # traced (with the likelihood asked for) and compiled
    finally:
        crater.Probit = kept
    return run, v


def main():
    import crater_infer  # noqa: F401 (float64)
    from benchmarks.harness import commit

    arms = {name: program(obs) for name, obs in ARMS.items()}
    arms["every observable, the former morphology likelihood"] = program(None, former=True)
    seconds = {name: [] for name in arms}
    for _ in range(9):  # interleaved: every arm meets the machine's slow minutes alike
        for name, (run, v) in arms.items():
            t0 = time.perf_counter()
            run(v).block_until_ready()
            seconds[name].append(time.perf_counter() - t0)
    us = {name: 1e6 * min(s) / CALLS for name, s in seconds.items()}
    results = {"commit": commit(), "us_per_call": us}
    print(json.dumps(results, indent=2))
    (HERE / "results" / "gradient.json").write_text(json.dumps(results, indent=2) + "\n")
    from benchmarks.sections import put_section

    rows = [f"| {k} | {v:.1f} µs |" for k, v in results["us_per_call"].items()]
    section = "\n".join(
        [
            START,
            "## The potential's value and gradient",
            "",
            f"`python -m benchmarks.gradient`, commit {results['commit']}: zhao2015-design, sh, "
            f"one compiled loop of {CALLS:,} value-and-gradient calls, the arms interleaved, "
            "the fastest of nine runs each. The morphology labels' likelihood takes one "
            "`log_ndtr` a label; its former form (the Bernoulli of the logits) is the last "
            "row.",
            "",
            "| observables | a value and gradient |",
            "|---|---|",
            *rows,
            END,
        ]
    )
    put_section(HERE / "RESULTS.md", START, END, section)


if __name__ == "__main__":
    main()
