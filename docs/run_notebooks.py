"""Run the shipped notebooks for the documentation: each executed top to bottom in
``notebooks/`` (where a user runs it, on its bundled campaign) and written with its outputs
to ``docs/notebooks/``, which Sphinx renders. ``CRATER_INFER_NOTEBOOK_FAST=1`` gives their
quick settings (Laplace fits, as the test suite runs them); by default the package's own.

Usage: python docs/run_notebooks.py [NAME ...]   (default: every notebook)
"""

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
SOURCE, OUT = ROOT / "notebooks", ROOT / "docs" / "notebooks"


def run(path: Path) -> Path:
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(SOURCE)}}
    ).execute()
    OUT.mkdir(exist_ok=True)
    out = OUT / path.name
    nbformat.write(nb, out)
    return out


def main(names) -> None:
    paths = sorted(SOURCE.glob("*.ipynb"))
    if names:
        paths = [p for p in paths if p.stem in names or p.name in names]
    for path in paths:
        t = time.perf_counter()
        out = run(path)
        print(f"{path.name}: run in {time.perf_counter() - t:.0f} s, written to {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
