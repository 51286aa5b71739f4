"""Benchmarks' child processes: a program run in a fresh interpreter, its JSON answer."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_child(code: str, *args) -> dict:
    """Run ``code`` (``python -c``) with ``args`` in a fresh process with the compilation
    caches off; the JSON of its last line of output (its error output if it failed)."""
    env = {**os.environ, "CRATER_INFER_JAX_CACHE": "off"}
    out = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    if out.returncode:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])
