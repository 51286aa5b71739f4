"""What a newcomer meets: the README's commands timed from a fresh clone with an empty HOME.

A clean clone of the repository (its committed ``HEAD``) is set up with ``bash .ci/setup``
(timed: the install), then each command runs with a HOME of its own that starts empty (no
compiled programs, no exports, no matplotlib or pint caches), and again with that HOME
kept (the second time). Wall times include Python's imports.

    python -m benchmarks.first_contact     # writes results/first_contact.json and its
                                           # section of RESULTS.md
    python -m benchmarks.first_contact --keep DIR   # and keeps the report it wrote in DIR
"""

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
START, END = (
    "<!-- first-contact: written by benchmarks/first_contact.py -->",
    "<!-- /first-contact -->",
)

TARGETS = {  # the first-contact targets (seconds)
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


def main(out=HERE / "results" / "first_contact.json", keep=None):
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
        if keep is not None:  # the report, to look at
            Path(keep).mkdir(parents=True, exist_ok=True)
            shutil.copy(tmp / "r.html", Path(keep) / "report-demo.html")
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


WHY = """Why the targets are not met, what was tried, and what would meet them. Machines
differ from day to day: the install took 60 s on this run's and 42 s on the one of the
earlier records (129, 43, 32.5, 7.8, 12.2, 117 and 204 s down the table, at 1700644); besides
the machine, every fit now also computes its prior sensitivity and the report draws the
prediction and sensitivity sections (in the report's own step times, warm: 5 s a fit,
11.5 s the comparison, 27 s of 54 s the figures). The figures below were measured at
357da31 on a machine slower than this run's (a cold fit 54 s there, 42 s here):

- A cold fit waits for XLA. On `zhao2015-design` (sh, every observable) the fit's programs
  took about 90 CPU-seconds of XLA compiling on that machine (46 on the earlier one), the two
  cores busy throughout, so compiling the three laws of `report --demo` side by side would
  not pay here.
- Kept: NUTS chains run one after another inside the steps program (`jax.lax.map`) instead
  of vectorised: the same draws, a steps program 17% smaller (25% for D_c alone), warm
  sampling 1.2 to 1.8 times faster (a vectorised tree-building loop runs every chain until
  the slowest one's tree is built); the cold fit is a little quicker (54.0 s against 54.7 s,
  14.7 s against 18.1 s for D_c alone).
- Kept: the mode finder evaluates the Hessian at one place in its loop (a rejected step is
  damped from the Hessian at hand) instead of three: 16 CPU-seconds to compile instead of 22,
  the same mode to the last digit.
- Tried: the E* solve as a fixed number of steps (10 Illinois steps and 2 Newton steps,
  no while loop): no smaller (the gradient's compile 6.4 CPU-s against 6.1). The E* solve is
  half of the gradient's compile time: with E* replaced by a constant (the bound of what any
  solver could give) the gradient compiles in 3.2 CPU-s instead of 6.1 and the Hessian in 7.9
  instead of 10.5; the rest is the model itself (five observables, their masks and padding).
- The NUTS kernel is not the cost: NumPyro's `hmc()`, NUTS from NumPyro's pure pieces and
  BlackJAX's NUTS compile within 10% of each other (the kernels section); `hmc()`, with its
  chains in sequence, samples fastest and is kept.
- XLA's cheap optimisation (`xla_backend_optimization_level=0`,
  `xla_llvm_disable_expensive_passes`) for the programs that run once (the mode finder and
  the predictive passes) cut XLA's compile time by 4% and left the cold fit's wall time as
  it was: dropped.
- A second process spends about 2.6 s (on the earlier machine) importing JAX, NumPyro,
  ArviZ and xarray, about 2.5 s deserializing its six executables from JAX's cache, and the
  rest sampling.
- What would meet them: compiled programs shipped for the bundled designs (a newcomer's
  first commands run on them), or a potential written for this model (the E* solve in
  closed form where the law allows it, e.g. beta = 1/4, and one flat vector of parameters
  instead of NumPyro's traced model), which would halve the gradient's compile; neither is
  done here."""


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
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("out", nargs="?", default=HERE / "results" / "first_contact.json")
    cli.add_argument("--keep", help="a folder to keep the report in")
    args = cli.parse_args()
    main(args.out, keep=args.keep)
