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
from pathlib import Path

from benchmarks.harness import commit, timed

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
    run = timed(cmd, home=home, cwd=cwd)
    return run.wall_s, run.stdout


def _entries(home) -> int:
    """The compiled programs kept in a HOME's cache (XLA executables, not their exports)."""
    folder = Path(home) / ".cache" / "crater_infer" / "jax"
    return len(list(folder.glob("*-cache"))) if folder.is_dir() else 0


def main(out=HERE / "results" / "first_contact.json", keep=None, suite=False):
    from benchmarks.overhead import _dc_only

    results = {"commit": commit(), "cores": os.cpu_count(), "rows": {}}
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


WHY = """What was built, what remains and what would move it (zhao2015-design, sh, every
observable, 2 cores; this machine's speed moves by a factor of about 1.4 within hours,
so each figure names where it was measured):

- A cold fit compiles three programs, each measured compiling alone at 7771c4b (LLVM's
  optimisation level 1, the package's: `benchmarks.compile_options`, 5-10% less
  compiling than level 2 at the same draws and warm speed; level 0 compiles a third less
  but samples 6 times slower): NUTS's steps 6.6-6.9 s (8.7-8.9 CPU-s), the forward
  program 1.6-1.7 s (2.7-3.0 CPU-s), NUTS's initialisation 0.7 s (1.1 CPU-s: given the
  starting potential and gradient, it holds no gradient). There is no mode program:
  Newton runs in NumPy on central differences of the forward program's log posterior;
  constraining, Laplace and starting draws are NumPy; bridge sampling and PSIS-LOO's
  refits use the same forward and steps programs. NUTS kernels measured on the same
  potential (`benchmarks.kernels`: NumPyro's pure pieces, BlackJAX) compile within 10% of
  the package's.
- Where a cold fit goes (13.3-21 s by the hour): imports about 2.5 s; tracing and
  exporting NUTS's steps about 1.5 s; their compile (above, the critical path, the forward
  program compiling beside it); sampling 1.5-2 s; the DataTree, diagnostics and NetCDF
  about 1.5 s. 15 s in every hour needs a smaller steps program: its potential (the E*
  solve inside every leapfrog step) is most of it.
- One steps program over the compared laws (`benchmarks.law_switch`, the law an index,
  `lax.switch`) compiles in 0.71 times the three per-law programs' time but samples
  1.17-1.32 times slower a draw: the package keeps one program per law.
- A warm `report --demo` (53 s at db947be, a slow hour): its three fits 12.5 s (NUTS
  sampling 2.2-2.6 ms an iteration of the four chains, 1,200 iterations at most, the E*
  solve in every leapfrog step), the comparison 6.9 s (PSIS-LOO refits, bridge sampling),
  the 16 figures 30 s (matplotlib: drawing 12.5 s and writing the PNGs 17.4 s; the three
  15-panel figures 3.1-3.8 s each to write, their constrained layout and log-axis ticks
  most of it), imports and the page the rest. The fits and the comparison alone take
  19.4 s of the 20 s target: meeting it needs fewer draws or faster NUTS steps, and the
  figures off the critical path.
- The posterior summary is ArviZ's array statistics on one stacked (element, chain, draw)
  array (the same numbers to the bit): 40 ms against 120-250 ms a fit through xarray.
- The test suite runs on every core (pytest-xdist, idle workers stealing tests, the
  session's compiled-program cache shared with the processes the tests start: the
  benchmark's smoke run's too, `--cache`); the store-states test takes its two racing
  processes as the reference (one cold process fewer).
- `calibrate --n 200`: each simulation's true sizes and E* from one compiled program; its
  fits keep the draws alone, find their modes from the compiled gradient and take the
  campaign's data already on the device; the first simulation runs in the main process
  (its programs compiled once, with every core) while each worker imports what the
  simulations need (`calibrate --n 20`: about 1 s less). Measured in-process at db947be:
  0.62-0.65 s a simulation (NUTS 0.40 s, the mode 0.08 s, set-up, DataTree and
  diagnostics 0.1 s), the same in two processes side by side; in the two Dask workers
  0.55-0.94 s by the hour (Dask's worker profiler, GIL monitor and malloc trimming turned
  off measured no difference). What would move it: fewer draws a simulation (the ranks
  need 99), which changes what the calibration tests.
- The set-up: fetching uv with the interpreter's pip, uv's install without bytecode, then
  the bytecode of the 2,118 modules the commands import (`.ci/imported-modules.txt`,
  written by `.ci/list-imports`) and of the package itself, on both cores.
- `validate` imports neither JAX, pandas, xarray nor pint: the physics layer imports JAX
  on first use, a campaign is read and checked into NumPy columns before it becomes a
  Dataset, and the units campaigns commonly use come from a memo of pint's answers
  (`campaign/unit_table.py`, every entry held to pint's by a test; any other unit is
  pint's to read): pint's import and registry (about 0.5 s) are spared every command that
  reads such a campaign.
- A second process of the zhao2015-design fit (5.0-5.3 s in-process at 7771c4b): the
  campaign and its problem 0.35 s, the mode 1.5 s (most of it waiting for the stored
  programs to load: JAX's cache gives the steps program in 0.35-0.42 s), NUTS 1.5 s, the
  DataTree 0.35 s, diagnostics and checks 1.4 s (power-scaling sensitivity 0.34 s);
  besides, imports about 2.5 s (SciPy's statistics 2 s, imported at module level by
  NumPyro's `diagnostics` and arviz-stats' `loo`). Imports and NUTS alone exceed the 3 s
  target: it needs SciPy out of those imports (upstream) and NUTS in about 1 s."""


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


def intro(results) -> str:
    return (
        f"`python -m benchmarks.first_contact`, commit {results['commit']}, "
        f"{results['cores']} cores: a fresh clone set up with `bash .ci/setup`, then each "
        "command with a HOME of its own that starts empty (no compiled programs, exports, "
        "matplotlib or pint caches), and again with it kept."
    )


def readme_section(results) -> str:
    """The README's first-contact table, from the results (between its markers)."""
    return "\n".join([README_START, intro(results), "", *table(results), README_END])


def write_section(results, path=HERE / "RESULTS.md", readme=ROOT / "README.md"):
    from benchmarks.sections import put_section

    section = "\n".join(
        [
            START,
            "## First contact: a fresh clone, an empty HOME",
            "",
            intro(results),
            "",
            *table(results),
            "",
            WHY,
            END,
        ]
    )
    put_section(path, START, END, section)
    if readme.exists() and README_START in readme.read_text():
        put_section(readme, README_START, README_END, readme_section(results))


if __name__ == "__main__":
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("out", nargs="?", default=HERE / "results" / "first_contact.json")
    cli.add_argument("--keep", help="a folder to keep the report in")
    cli.add_argument("--suite", action="store_true", help="also time the whole test suite")
    args = cli.parse_args()
    main(args.out, keep=args.keep, suite=args.suite)
