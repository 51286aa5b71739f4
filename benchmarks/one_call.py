"""The physics called one configuration at a time from Python, as a lab's generator script
calls it: seconds of the first call (compiling) and the median of the next ones, for E*
(``jamming_energy``, ``log_transition_energy``) and the observables (``log_observables``).

    python -m benchmarks.one_call   # writes results/one_call.json and its RESULTS.md section
"""

import json
import statistics
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
START = "<!-- one-call: written by benchmarks/one_call.py -->"
END = "<!-- /one-call -->"
CALLS = 222  # the lab script's calls


def main():
    import crater_infer as ci
    import crater_infer.physics as ph
    from benchmarks.harness import commit

    water, glass = ci.get_liquid("water"), ci.get_grain("glass-90um")
    law = ph.get_law("sh")
    p = {"C": 1.7, "beta": 0.16, "alpha": 0.2, "C1": 1.1, "C2": 1.55}

    def config(i):
        D = 2e-3 + 2e-3 * i / CALLS  # every call a new drop size
        g = glass
        return ph.Impact(1e-5, D, water.rho, water.sigma, water.eta, g.d_grain, g.rho_grain, g.phi)

    calls = {
        "jamming_energy": lambda i: ph.jamming_energy(law, p, config(i), 1.19, 0.55).E_star,
        "log_transition_energy": lambda i: ph.log_transition_energy(
            law, {**p, "A": 1.19, "phi_c": 0.55}, config(i)
        )[0],
        "log_observables": lambda i: ph.log_observables(
            law, {**p, "A": 1.19, "phi_c": 0.55}, config(i)
        )["Dc"],
    }
    out = {}
    for name, call in calls.items():
        seconds = []
        for i in range(CALLS):
            t0 = time.perf_counter()
            float(call(i))
            seconds.append(time.perf_counter() - t0)
        out[name] = {
            "first_s": seconds[0],
            "next_median_ms": 1e3 * statistics.median(seconds[1:]),
            "all_s": sum(seconds),
        }
        print(name, out[name], flush=True)
    results = {"commit": commit(), "calls": CALLS, "functions": out}
    (HERE / "results" / "one_call.json").write_text(json.dumps(results, indent=2) + "\n")
    write_section(results)


def write_section(results, path=HERE / "RESULTS.md"):
    from benchmarks.sections import put_section

    rows = [
        f"| `{name}` | {r['first_s']:.2f} s | {r['next_median_ms']:.1f} ms | {r['all_s']:.1f} s |"
        for name, r in results["functions"].items()
    ]
    section = "\n".join(
        [
            START,
            "## The physics one call at a time",
            "",
            f"`python -m benchmarks.one_call`, commit {results['commit']}: each function "
            f"called {results['calls']} times from Python on values (a new drop size each "
            "time), as a lab's script calls it; one compiled program per law and size.",
            "",
            f"| function | first call | each next call (median) | all {results['calls']} |",
            "|---|---|---|---|",
            *rows,
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main()
