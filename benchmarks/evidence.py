"""Evidence estimators against the closed form: accuracy per second.

The conjugate log-linear sh model (known noise, Gaussian priors on log C and beta) on
simulated campaigns of the 'small' design (192 impacts), several seeds. For each seed:
the closed-form log evidence, bridge sampling on NUTS draws (4 chains x 1000), and the
Laplace approximation at the posterior mode. Run:

    python benchmarks/evidence.py            # writes benchmarks/results/evidence.json
"""

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from crater_infer.comparison import log_evidence  # noqa: E402
from crater_infer.inference import fit, laplace_log_evidence  # noqa: E402
from tests.closed_forms import PRIORS, exact  # noqa: E402
from tests.helpers import campaign  # noqa: E402


def main(seeds=(1, 2, 3)):
    rows = []
    for seed in seeds:
        with tempfile.TemporaryDirectory() as tmp:
            ds, _ = campaign(Path(tmp), keep=("Dc",), seed=seed)
        ds = ds.drop_vars("Dc_err")
        truth, _ = exact(ds, "sh")
        t0 = time.perf_counter()
        f = fit(ds, "sh", priors=PRIORS["sh"], seed=seed)
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        ev = log_evidence(f, seed)
        t_bridge = time.perf_counter() - t0
        t0 = time.perf_counter()
        lap = laplace_log_evidence(f.mode)
        t_lap = time.perf_counter() - t0
        rows.append(
            {
                "seed": seed,
                "closed_form": truth,
                "bridge": ev["log_evidence"],
                "bridge_err_stated": ev["log_evidence_err"],
                "bridge_abs_error": abs(ev["log_evidence"] - truth),
                "bridge_s": t_bridge,
                "nuts_fit_s": t_fit,
                "laplace": lap,
                "laplace_abs_error": abs(lap - truth),
                "laplace_s": t_lap,
                "mode_s": f.runtime["mode"],
            }
        )
        print(json.dumps(rows[-1]))
    summary = {
        "bridge_max_abs_error": max(r["bridge_abs_error"] for r in rows),
        "laplace_max_abs_error": max(r["laplace_abs_error"] for r in rows),
        "bridge_mean_s_after_fit": float(np.mean([r["bridge_s"] for r in rows])),
        "laplace_mean_s_after_mode": float(np.mean([r["laplace_s"] for r in rows])),
    }
    out = {
        "benchmark": "evidence",
        "machine": "2 cores, CPU, float64",
        "rows": rows,
        "summary": summary,
    }
    (HERE / "results" / "evidence.json").write_text(json.dumps(out, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
