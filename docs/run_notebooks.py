"""Run the shipped notebooks for the documentation: each executed top to bottom in
``notebooks/`` (where a user runs it, on its bundled campaign) and written with its outputs
to ``docs/notebooks/``, which Sphinx renders. ``CRATER_INFER_NOTEBOOK_FAST=1`` gives their
quick settings (Laplace fits, as the test suite runs them); by default the package's own.

A notebook is executed again only when it, the package, the bundled data or the settings
changed since the outputs in ``docs/notebooks/`` were made (their fingerprint is kept in the
written notebook's metadata); ``--force`` executes every one. A clean clone has none, so
CI executes each once.

Usage: python docs/run_notebooks.py [--force] [NAME ...]   (default: every notebook)
"""

import hashlib
import os
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
SOURCE, OUT = ROOT / "notebooks", ROOT / "docs" / "notebooks"


KEY = "crater_infer_docs"  # the metadata entry holding a written notebook's fingerprint


def fingerprint(path: Path) -> str:
    """What a notebook's outputs follow from: its source, the package's code, the bundled
    data, the project's settings and the notebook's quick-settings switch."""
    h = hashlib.sha256()
    files = [path, ROOT / "pyproject.toml"]
    files += sorted((ROOT / "crater_infer").rglob("*.py"))
    files += sorted(p for p in (ROOT / "data").rglob("*") if p.is_file())
    for f in files:
        h.update(str(f.relative_to(ROOT)).encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(os.environ.get("CRATER_INFER_NOTEBOOK_FAST", "").encode())
    return h.hexdigest()


def current(out: Path, mark: str) -> bool:
    """Whether ``out`` holds outputs made from what ``mark`` fingerprints."""
    try:
        return nbformat.read(out, as_version=4).metadata.get(KEY) == mark
    except (OSError, ValueError):
        return False


def run(path: Path, mark: str) -> Path:
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(SOURCE)}}
    ).execute()
    nb.metadata[KEY] = mark
    OUT.mkdir(exist_ok=True)
    out = OUT / path.name
    nbformat.write(nb, out)
    return out


def main(args) -> None:
    force = "--force" in args
    names = [a for a in args if a != "--force"]
    paths = sorted(SOURCE.glob("*.ipynb"))
    if names:
        paths = [p for p in paths if p.stem in names or p.name in names]
    for k, path in enumerate(paths, 1):
        mark = fingerprint(path)
        if not force and current(OUT / path.name, mark):
            print(f"[{k}/{len(paths)}] {path.name}: unchanged since its last run, kept")
            continue
        print(f"[{k}/{len(paths)}] {path.name}: running ...", flush=True)
        t = time.perf_counter()
        out = run(path, mark)
        print(
            f"[{k}/{len(paths)}] {path.name}: run in {time.perf_counter() - t:.0f} s, "
            f"written to {out}",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:])
