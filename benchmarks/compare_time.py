"""Wall time of the whole comparison on the shipped campaigns (LOO and evidence, 5 laws).

    python benchmarks/compare_time.py [CAMPAIGN ...]

replaces the rows of those campaigns (default: the three shipped ones) in
benchmarks/results/compare_time.json, each stamped with the commit it measured.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _commit():
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(campaigns=("zhao2015-design", "quarter-demo", "spreading-demo")):
    path = HERE / "results" / "compare_time.json"
    old = json.loads(path.read_text())["rows"] if path.exists() else []
    rows = [r for r in old if r["campaign"] not in campaigns]
    for name in campaigns:
        t0 = time.perf_counter()
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "crater_infer.cli",
                "compare",
                str(ROOT / "data" / name),
                "--json",
                "--no-progress",
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        wall = time.perf_counter() - t0
        got = json.loads(out)
        rows.append(
            {
                "campaign": name,
                "commit": _commit(),
                "wall_s": wall,
                "best": got["best"],
                "verdict": got["verdict"],
                "models": [
                    {
                        k: m.get(k)
                        for k in (
                            "model",
                            "elpd_loo",
                            "se",
                            "elpd_diff",
                            "dse",
                            "weight",
                            "log_evidence",
                            "log_evidence_err",
                            "n_high_k",
                        )
                    }
                    for m in got["models"]
                ],
            }
        )
        print(f"{name}: {wall:.0f} s, best {got['best']}")
    path.write_text(
        json.dumps(
            {"benchmark": "compare_time", "machine": "2 cores, CPU, float64", "rows": rows},
            indent=2,
        )
    )


if __name__ == "__main__":
    main(tuple(sys.argv[1:]) or ("zhao2015-design", "quarter-demo", "spreading-demo"))
