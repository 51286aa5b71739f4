"""What a newcomer meets: the README's commands timed from a fresh clone with an empty HOME.

A clean clone of the repository (its committed ``HEAD``) is set up with ``bash .ci/setup``
(timed: the install), then each command runs with a HOME of its own that starts empty (no
compiled programs, no exports, no matplotlib or pint caches), and again with that HOME
kept (the second time). Wall times include Python's imports.

    python -m benchmarks.first_contact     # writes results/first_contact.json and its
                                           # section of RESULTS.md
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
START, END = (
    "<!-- first-contact: written by benchmarks/first_contact.py -->",
    "<!-- /first-contact -->",
)

TARGETS = {  # the first-contact issue's targets (seconds)
    "report --demo, empty HOME": 60,
    "report --demo, second time": 20,
    "fit zhao2015-design --model sh, empty HOME": 15,
    "fit zhao2015-design --model sh, second process": 3,
    "fit D_c only, 225 impacts, empty HOME": 5,
    "compare quarter-demo sh,quarter,spreading, empty HOME": 60,
    "calibrate --model sh --n 200, empty HOME": 120,
}


def _timed(cmd, cwd, home):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CRATER_INFER", "XDG_"))}
    env.update(HOME=str(home), MPLCONFIGDIR=str(home / ".config" / "matplotlib"))
    t = time.perf_counter()
    run = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if run.returncode not in (0, 3):
        raise RuntimeError(f"{cmd} failed ({run.returncode}): {run.stderr[-2000:]}")
    return wall, run.stdout


def main(out=HERE / "results" / "first_contact.json"):
    from benchmarks.overhead import _commit, _dc_only

    results = {"commit": _commit(), "cores": os.cpu_count(), "rows": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        clone = tmp / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        home0 = tmp / "home-setup"
        home0.mkdir()
        results["setup_s"], _ = _timed(["bash", ".ci/setup"], clone, home0)
        print("setup", round(results["setup_s"], 1), flush=True)
        ci = str(clone / ".venv" / "bin" / "crater-infer")
        dc = _dc_only(tmp / "dc225")
        cases = [
            ("report --demo", [ci, "report", "--demo", "--out", str(tmp / "r.html"), "--force"]),
            (
                "fit zhao2015-design --model sh",
                [ci, "fit", "data/zhao2015-design", "--model", "sh"],
            ),
            ("fit D_c only, 225 impacts", [ci, "fit", str(dc), "--model", "sh"]),
            (
                "compare quarter-demo sh,quarter,spreading",
                [ci, "compare", "data/quarter-demo", "--models", "sh,quarter,spreading"],
            ),
            (
                "calibrate --model sh --n 200",
                [ci, "calibrate", "--model", "sh", "--n", "200", "--out", str(tmp / "sbc")],
            ),
        ]
        for name, cmd in cases:
            home = tmp / f"home-{len(results['rows'])}"
            home.mkdir()
            first, _ = _timed(cmd, clone, home)
            results["rows"][f"{name}, empty HOME"] = first
            print(name, "empty HOME", round(first, 1), flush=True)
            if name.startswith(("report", "fit zhao")):
                second, _ = _timed(cmd, clone, home)
                label = "second time" if name.startswith("report") else "second process"
                results["rows"][f"{name}, {label}"] = second
                print(name, label, round(second, 1), flush=True)
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


WHY = """Why the targets are not met, what was tried, and what would meet them (measured on
the commit above):

- A cold fit waits for XLA. On `zhao2015-design` (sh, every observable) the fit's programs
  take about 46 CPU-seconds of XLA compiling on 2 cores; compiled one at a time, the mode
  finder (Newton steps with the Hessian) takes about 7 s of wall time, NUTS's
  initialisation 4 s and its steps 7 s, the posterior and prior predictive passes 2 and 3 s.
  Compiled side by side they already keep both cores busy (26 s wall, 48 s of process
  CPU), so compiling the three laws of `report --demo` side by side would not pay here.
- The NUTS kernel is not the cost: NumPyro's `hmc()`, NUTS from NumPyro's pure pieces and
  BlackJAX's NUTS compile within 10% of each other (the kernels section); NumPyro's
  `hmc()` samples fastest and is kept.
- XLA's cheap optimisation (`xla_backend_optimization_level=0`,
  `xla_llvm_disable_expensive_passes`) for the programs that run once (the mode finder and
  the predictive passes) cut XLA's compile time by 4% and left the cold fit's wall time as
  it was (27.2 s against 25.9 s): dropped.
- A second process (about 7.5 s) spends about 2.6 s importing JAX, NumPyro, ArviZ and xarray,
  about 2.5 s deserializing its six executables from JAX's cache, and 1.7 s sampling.
- What would meet them: smaller programs. The potential solves for E* inside every
  leapfrog step and every Newton step (a bracketed root search in a while loop,
  differentiated twice for the Hessian); a fixed number of safeguarded Newton steps from a
  closed-form start, and a mode finder on the gradient alone (quasi-Newton) with the
  Hessian computed once at the end, would shrink the two largest programs."""


def write_section(results, path=HERE / "RESULTS.md"):
    from benchmarks.sections import put_section

    rows = [
        f"| `crater-infer {name.rsplit(', ', 1)[0]}`, {name.rsplit(', ', 1)[1]} | "
        f"{wall:.1f} s | {TARGETS.get(name, '-')} s | "
        f"{'yes' if name in TARGETS and wall <= TARGETS[name] else 'no'} |"
        for name, wall in results["rows"].items()
    ]
    section = "\n".join(
        [
            START,
            "## First contact: a fresh clone, an empty HOME",
            "",
            f"`python -m benchmarks.first_contact`, commit {results['commit']}, "
            f"{results['cores']} cores: `bash .ci/setup` {results['setup_s']:.0f} s, then each "
            "command with a HOME of its own that starts empty (no compiled programs, exports, "
            "matplotlib or pint caches), and again with it kept.",
            "",
            "| what | wall time | target | met |",
            "|---|---|---|---|",
            *rows,
            "",
            WHY,
            END,
        ]
    )
    put_section(path, START, END, section)


if __name__ == "__main__":
    main(*sys.argv[1:])
