"""Sections of benchmarks/RESULTS.md that one benchmark writes and the others keep."""

from pathlib import Path


def put_section(path: Path, start: str, end: str, section: str) -> None:
    """Write ``section`` (which begins with ``start`` and ends with ``end``) into the file
    at ``path``: in place of the one there, or at the end."""
    text = path.read_text() if path.exists() else ""
    if start in text and end in text:
        text = text[: text.index(start)] + section + text[text.index(end) + len(end) :]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    path.write_text(text)
