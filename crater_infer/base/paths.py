"""Where the package finds its bundled data (the repository's ``data/`` folder)."""

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]  # crater_infer/


def data_dir() -> Path:
    """The folder holding the registries and shipped campaigns.

    A wheel carries it as ``crater_infer/_data``; a source checkout (editable install)
    uses the repository's top-level ``data/``.
    """
    for candidate in (_PACKAGE / "_data", _PACKAGE.parent / "data"):
        if (candidate / "liquids.csv").is_file():
            return candidate
    raise FileNotFoundError("crater_infer's data folder is missing; reinstall the package")
