"""Wall time of the whole comparison on the shipped campaigns (LOO and evidence, 5 laws).

    python benchmarks/compare_time.py [CAMPAIGN ...]

replaces the rows of those campaigns (default: the three shipped ones) in
benchmarks/results/compare_time.json, each stamped with the commit it measured.
"""

import json
import sys
from pathlib import Path

from benchmarks.harness import cli, commit, timed

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def main(campaigns=("zhao2015-design", "quarter-demo", "spreading-demo")):
    path = HERE / "results" / "compare_time.json"
    old = json.loads(path.read_text())["rows"] if path.exists() else []
    rows = [r for r in old if r["campaign"] not in campaigns]
    for name in campaigns:
        run = timed(cli("compare", ROOT / "data" / name, "--json", "--no-progress"), accept=(0,))
        got = run.json()
        rows.append(
            {
                "campaign": name,
                "commit": commit(),
                "wall_s": run.wall_s,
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
        print(f"{name}: {run.wall_s:.0f} s, best {got['best']}")
    path.write_text(
        json.dumps(
            {"benchmark": "compare_time", "machine": "2 cores, CPU, float64", "rows": rows},
            indent=2,
        )
    )


if __name__ == "__main__":
    main(tuple(sys.argv[1:]) or ("zhao2015-design", "quarter-demo", "spreading-demo"))
