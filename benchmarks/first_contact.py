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

TARGETS = {
    k: v
    for k, v in json.loads((HERE / "first_contact_targets.json").read_text()).items()
    if not k.startswith("_")
}
README_START, README_END = (
    "<!-- first-contact table: written by benchmarks/first_contact.py -->",
    "<!-- /first-contact table -->",
)
SUITE = ("-q", "-n", "auto", "--dist", "worksteal")  # the README's test command, as .ci/run
UNITS = {"compiled programs a cold fit leaves in the cache": ""}  # every other row: seconds


def _timed(cmd, cwd, home):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CRATER_INFER", "XDG_"))}
    env.update(HOME=str(home), MPLCONFIGDIR=str(home / ".config" / "matplotlib"))
    t = time.perf_counter()
    run = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if run.returncode not in (0, 3):
        raise RuntimeError(f"{cmd} failed ({run.returncode}): {run.stderr[-2000:]}")
    return wall, run.stdout


def _entries(home) -> int:
    """The compiled programs kept in a HOME's cache (XLA executables, not their exports)."""
    folder = Path(home) / ".cache" / "crater_infer" / "jax"
    return len(list(folder.glob("*-cache"))) if folder.is_dir() else 0


def main(out=HERE / "results" / "first_contact.json", keep=None, suite=False):
    from benchmarks.overhead import _commit, _dc_only

    results = {"commit": _commit(), "cores": os.cpu_count(), "rows": {}}
    rows = results["rows"]

    def record(name, value):
        rows[name] = value
        print(name, round(value, 2), flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        clone = tmp / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        home0 = tmp / "home-setup"
        home0.mkdir()
        record("bash .ci/setup", _timed(["bash", ".ci/setup"], clone, home0)[0])
        ci = str(clone / ".venv" / "bin" / "crater-infer")
        home = tmp / "home-quick"
        home.mkdir()
        record("crater-infer --help", _timed([ci, "--help"], clone, home)[0])
        lab = "data/examples/my-campaign.csv"
        record(f"validate {lab}", _timed([ci, "validate", lab], clone, home)[0])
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
            home = tmp / f"home-{len(rows)}"
            home.mkdir()
            record(f"{name}, empty HOME", _timed(cmd, clone, home)[0])
            if name.startswith("fit zhao"):
                record("compiled programs a cold fit leaves in the cache", _entries(home))
            if name.startswith(("report", "fit zhao")):
                label = "second time" if name.startswith("report") else "second process"
                record(f"{name}, {label}", _timed(cmd, clone, home)[0])
        if suite:  # the README's test command, as .ci/run runs it
            subprocess.run(["bash", ".ci/setup", "test"], cwd=clone, check=True)
            home = tmp / "home-suite"
            home.mkdir()
            record(
                "the whole test suite (.ci/run's pytest)",
                _timed([str(clone / ".venv/bin/python"), "-m", "pytest", *SUITE], clone, home)[0],
            )
        if keep is not None:  # the report, to look at
            Path(keep).mkdir(parents=True, exist_ok=True)
            shutil.copy(tmp / "r.html", Path(keep) / "report-demo.html")
    previous = json.loads(Path(out).read_text()) if Path(out).exists() else {}
    kept = previous.get("rows", {})
    suite_row = "the whole test suite (.ci/run's pytest)"
    if suite_row not in rows and suite_row in kept:  # measured by an earlier run: said so
        rows[suite_row] = kept[suite_row]
        results["suite_commit"] = previous.get("suite_commit", previous.get("commit"))
    elif suite_row in rows:
        results["suite_commit"] = results["commit"]
    Path(out).write_text(json.dumps(results, indent=2))
    write_section(results)
    return results


WHY = """What was built, what remains and what would move it (measured on zhao2015-design,
sh, every observable; an idle 2-core machine; cold, in one process):

- A cold fit compiles three programs: NUTS's steps (7.6 CPU-s, 6.2 s alone), its
  initialisation (0.2 CPU-s: given the starting potential and gradient, it holds no
  gradient) and the forward program (about 2 CPU-s, 1.4 s alone). The mode finder (value,
  gradient and Hessian compiled in one loop: 7.5-10.5 CPU-s) is gone: Newton runs in NumPy
  on central differences of the forward program's log posterior (1 + 2d + 2d^2 points a
  step, one call; the mode within 1e-7 sd and the covariance within 1e-6 of the compiled
  Hessian's); so are the constraining program (NumPy) and the Laplace and starting draws'
  small programs (NumPy's generator). Past 21 parameters a gradient program (4.9 CPU-s)
  gives the differences instead. A fit no longer imports matplotlib (ArviZ's parts
  imported alone), and its statistics' imports run while the programs compile.
- Where a cold fit's 13.3 s go (in-process 13.9 s): imports 2.4 s; tracing and exporting
  NUTS's steps 1.5 s; their compile 7.1 s with the forward program compiling beside it
  (both cores busy); sampling 1.4 s; the DataTree, diagnostics and NetCDF 1.5 s (Dask's
  scheduler check inside xarray's writer imports `distributed`, 0.4 s).
- A law's curves at posterior draws (predictions, the paper's figures, the report's E*
  table, designs) are one program per law over (draw, impact) pairs in blocks of 8192,
  kept across processes, instead of a jit per figure and shape: `report --demo` 106 s ->
  72 s cold.
- What remains: a warm `report --demo` (44.5 s) is the comparison's fits, PSIS-LOO refits
  and bridge sampling (about 19.5 s) and the figures (about 25 s: matplotlib's text layout
  and PNG writing of the many-panel figures 2-2.3 s each, LOO-PIT and Pareto-k 1.5-1.7 s,
  the predictive checks 1 s each); meeting 20 s needs the figures drawn side by side (a
  process pool) or with fewer artists, and the comparison's refits batched. A second
  process (6.1 s) is imports (JAX, NumPyro, xarray, ArviZ's statistics: about 3 s),
  deserialising and loading the programs, sampling 1.4 s and writing 1.5 s: 3 s needs
  NumPyro out of the warm path (its state types in the stored trees) and the write without
  Dask's check.
- The test suite runs on every core (pytest-xdist, idle workers stealing tests, the session's
  compiled-program cache shared): measured on 2 cores at 0acb254's tests, 8 min 48 s against
  11 min 58 s serially the same hour (by file, `--dist loadfile`, 12 min 3 s: one file ran
  alone at the end). Its 20 longest tests are 400 of the serial 720 s (the benchmark's
  smoke run 41 s, the store's states 39 s, errors in variables 35 s, interval coverage
  31 s, the notebooks 98 s); the other 480 tests take about 120 s.
- `calibrate --n 200`: each simulation's true sizes and E* come from one compiled program
  (they were evaluated op by op, 0.4-2 s a simulation); its fits keep the draws alone (no
  log likelihood, predictive draws or residual checks, which the ranks never read), find
  their modes from the compiled gradient (0.1 s a mode against 0.4 s from values) and take
  the campaign's data already on the device; the first simulation runs in the main
  process, so the two workers load its programs instead of each compiling them. Measured
  in-process at f6cdd54 (warm): 0.66-0.8 s a simulation, of which NUTS 0.4-0.5 s and
  ArviZ's summary 0.1 s; in the two workers 0.9 s (median), the two processes sharing two
  cores. What would move it: fewer draws per simulation (the ranks need 99), or the
  workers' NUTS programs batched over simulations.
- The set-up (measured at a819783 on a slow day of this machine, empty HOME): fetching uv
  with the interpreter's pip 3.2 s, uv's install without bytecode 4.6 s, then the bytecode
  of the 2,118 modules the commands import (`.ci/imported-modules.txt`, written by
  `.ci/list-imports`) and of the package itself on both cores 8.9 s, where compiling all
  6,300 installed modules made the set-up 35.1 s that day (17.9 s now). Compiling at first
  import instead would cost every command 3-4 s where PYTHONDONTWRITEBYTECODE is set (as on
  these machines); the ArviZ 1.x check reads its metadata (importing it took 3.4 s).
- `validate` imports neither JAX, pandas nor xarray (measured at 479ed53: 2.2 s -> 0.85 s):
  the physics layer imports JAX on first use, and a campaign is read and checked into
  NumPy columns before it becomes a Dataset; what remains is Python, NumPy and pint
  (0.35 s to import, 0.26 s to parse its definitions).
- A second process of the zhao2015-design fit (measured at 6317538, warm, 8.2-9.3
  s a process on that slow day): imports about 2.5 s (SciPy's statistics alone 2 s, pulled
  in by NumPyro's diagnostics and ArviZ's LOO module), the fit 4.7-5.4 s (the campaign
  read and its problem 0.7 s, the programs loaded 0.5 s, the mode 0.6-1.3 s, NUTS 1.7-2 s,
  the DataTree and diagnostics 1 s), writing and printing the rest. The transforms of a
  structure no longer trace the model and its E* solve to find each site's unconstrained
  start (1.2 s -> 0.2 s): the bijection onto each prior's support gives it, to the bit.
  3 s needs SciPy out of the imports (upstream: NumPyro's `diagnostics` and arviz-stats'
  `loo` import `scipy.stats` and `scipy.fft` at module level) and NUTS in about 1 s."""


def table(results) -> list[str]:
    """The first-contact table: every row with its target and whether it is met."""
    out = ["| what | measured | target | met |", "|---|---|---|---|"]
    for name, value in results["rows"].items():
        unit = UNITS.get(name, " s")
        target = TARGETS.get(name)
        shown = f"{value:.0f}" if unit == "" else f"{value:.1f}{unit}"
        if name.startswith("the whole test suite") and results.get("suite_commit"):
            shown += f" (at {results['suite_commit']})"
        met = "-" if target is None else "yes" if value <= target else "no"
        goal = "-" if target is None else f"{target:g}{unit}"
        command, _, condition = name.rpartition(", ") if ", " in name else (name, "", "")
        if name.startswith(("bash", "crater-infer", "compiled", "the ")):
            label = name
        else:
            label = f"`crater-infer {command}`" + (f", {condition}" if condition else "")
        out.append(f"| {label} | {shown} | {goal} | {met} |")
    return out


def write_section(results, path=HERE / "RESULTS.md", readme=ROOT / "README.md"):
    from benchmarks.sections import put_section

    intro = (
        f"`python -m benchmarks.first_contact`, commit {results['commit']}, "
        f"{results['cores']} cores: a fresh clone set up with `bash .ci/setup`, then each "
        "command with a HOME of its own that starts empty (no compiled programs, exports, "
        "matplotlib or pint caches), and again with it kept."
    )
    section = "\n".join(
        [
            START,
            "## First contact: a fresh clone, an empty HOME",
            "",
            intro,
            "",
            *table(results),
            "",
            WHY,
            END,
        ]
    )
    put_section(path, START, END, section)
    if readme.exists() and README_START in readme.read_text():
        put_section(
            readme,
            README_START,
            README_END,
            "\n".join([README_START, intro, "", *table(results), README_END]),
        )


if __name__ == "__main__":
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("out", nargs="?", default=HERE / "results" / "first_contact.json")
    cli.add_argument("--keep", help="a folder to keep the report in")
    cli.add_argument("--suite", action="store_true", help="also time the whole test suite")
    args = cli.parse_args()
    main(args.out, keep=args.keep, suite=args.suite)
