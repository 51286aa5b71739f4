"""The benchmark command runs end to end on a tiny budget (its full run is not a test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_error_vs_runtime_smoke_run_writes_results_and_a_figure(tmp_path):
    cmd = [sys.executable, "-m", "benchmarks.error_vs_runtime", "--quick", "--out", str(tmp_path)]
    cmd += ["--only", "conjugate,sizes,stability"]  # the peers need the bench extras
    # the spawned processes share the session's compiled programs: the driver is tested here,
    # not a newcomer's cold timings
    cmd += ["--cache", os.environ["CRATER_INFER_JAX_CACHE"]]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    md = (tmp_path / "RESULTS.md").read_text()
    for heading in ("## Targets", "## Conjugate problems", "## Cost against campaign size"):
        assert heading in md
    assert "## Numerical stability against mpmath" in md
    got = json.loads((tmp_path / "results" / "error_vs_runtime.json").read_text())
    laplace = next(c for c in got["conjugate"] if c["method"] == "laplace")
    warm = next(r for r in laplace["runs"] if r["warm"])
    # the conjugate posterior is Gaussian: Laplace's evidence is exact, its draws near it
    assert warm["log_evidence_error"] < 1e-6
    assert warm["mean_error"] < 0.1 and warm["sd_error"] < 0.1
    assert abs(warm["elpd_loo_error"]) < 0.5
    assert all(v["nonfinite"] == 0 for v in got["stability"]["laws"].values())
    assert max(v["Dc"] for v in got["stability"]["laws"].values()) < 1e-12
    assert got["sizes"][0]["max_r_hat"] < 1.05
    assert (tmp_path / "error_vs_runtime.png").stat().st_size > 10_000


def test_results_md_is_written_from_the_recorded_results_and_the_targets_data():
    from benchmarks import results_md

    for t in results_md.TARGETS:  # each target is data the writer can read
        assert t["what"] and ("limit" in t or "target" in t), t
        assert t.get("derived") in (None, *results_md.DERIVED), t
        if "value" in t:
            assert "." in t["value"] and "derived" not in t, t
    result = json.loads((ROOT / "benchmarks/results/error_vs_runtime.json").read_text())
    recorded = (ROOT / "benchmarks/RESULTS.md").read_text()
    for what, now, target, met in results_md.targets(result):
        shown = {True: "yes", False: "**no**", None: "not measured"}[met]
        assert f"| {what} | {now} | {target} | {shown} |" in recorded, what
    for note in results_md.why_not(result):
        assert note in recorded
