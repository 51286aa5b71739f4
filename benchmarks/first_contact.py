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
PLAN_ROWS = 100_000
PREDICT = f"predict --impacts a {PLAN_ROWS:,}-row plan (every observable)"
MEMORY = "peak memory of that prediction"
UNITS = {"compiled programs a cold fit leaves in the cache": "", MEMORY: " GB"}  # else: s


def _plan(path, n=PLAN_ROWS, seed=0) -> Path:
    """The issue's plan: water on glass-90um, D 1.5-4.5 mm, h 1-200 cm (log-uniform)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    D, h = rng.uniform(1.5, 4.5, n), np.exp(rng.uniform(0.0, np.log(200.0), n))
    lines = [
        "liquid,grain,D [mm],h [cm]",
        *(f"water,glass-90um,{d:.3f},{x:.3f}" for d, x in zip(D, h)),
    ]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def _predict_plan(ci, clone, tmp) -> tuple[float, float]:
    """(wall seconds, peak GB) of predicting the plan with an empty HOME, from a NUTS fit of
    zhao2015-design made beforehand in a HOME of its own."""
    home = tmp / "home-predict-fit"
    home.mkdir()
    fitted = tmp / "sh.nc"
    timed(
        [ci, "fit", "data/zhao2015-design", "--model", "sh", "--out", fitted], home=home, cwd=clone
    )
    plan = _plan(tmp / "plan.csv")
    home = tmp / "home-predict"
    home.mkdir()
    measure = ["/usr/bin/time", "-f", "%M"]  # its peak resident memory, in KiB
    cmd = [*measure, ci, "predict", "--fit", fitted, "--impacts", plan, "--out", tmp / "p.csv"]
    run = timed(cmd, home=home, cwd=clone)
    return run.wall_s, int(run.stderr.strip().splitlines()[-1]) * 1024 / 1e9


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
        record("bash .ci/setup", timed(["bash", ".ci/setup"], home=home0, cwd=clone).wall_s)
        ci = str(clone / ".venv" / "bin" / "crater-infer")
        home = tmp / "home-quick"
        home.mkdir()
        record("crater-infer --help", timed([ci, "--help"], home=home, cwd=clone).wall_s)
        lab = "data/examples/my-campaign.csv"
        record(f"validate {lab}", timed([ci, "validate", lab], home=home, cwd=clone).wall_s)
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
        for name, value in zip((f"{PREDICT}, empty HOME", MEMORY), _predict_plan(ci, clone, tmp)):
            record(name, value)
        for name, cmd in cases:
            home = tmp / f"home-{len(rows)}"
            home.mkdir()
            record(f"{name}, empty HOME", timed(cmd, home=home, cwd=clone).wall_s)
            if name.startswith("fit zhao"):
                record("compiled programs a cold fit leaves in the cache", _entries(home))
            if name.startswith(("report", "fit zhao")):
                label = "second time" if name.startswith("report") else "second process"
                record(f"{name}, {label}", timed(cmd, home=home, cwd=clone).wall_s)
        if suite:  # the README's test command, as .ci/run runs it
            subprocess.run(["bash", ".ci/setup", "test"], cwd=clone, check=True)
            home = tmp / "home-suite"
            home.mkdir()
            pytest = [clone / ".venv/bin/python", "-m", "pytest", *SUITE]
            record(
                "the whole test suite (.ci/run's pytest)",
                timed(pytest, home=home, cwd=clone).wall_s,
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


WHY = (HERE / "notes" / "first_contact.md").read_text().rstrip()
"""Where the time goes and what was tried, each figure dated by its commit (a note kept beside
the results, written by whoever measured it, not generated)."""


def table(results) -> list[str]:
    """The first-contact table: every row with its target and whether it is met."""
    out = ["| what | measured | target | met |", "|---|---|---|---|"]
    for name, value in results["rows"].items():
        unit = UNITS.get(name, " s")
        target = TARGETS.get(name)
        shown = (
            f"{value:.0f}"
            if unit == ""
            else f"{value:.2g}{unit}"
            if unit == " GB"
            else f"{value:.1f}{unit}"
        )
        if name.startswith("the whole test suite") and results.get("suite_commit"):
            shown += f" (at {results['suite_commit']})"
        met = "-" if target is None else "yes" if value <= target else "no"
        goal = "-" if target is None else f"{target:g}{unit}"
        command, _, condition = name.rpartition(", ") if ", " in name else (name, "", "")
        if name.startswith(("bash", "crater-infer", "compiled", "the ", "peak")):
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
