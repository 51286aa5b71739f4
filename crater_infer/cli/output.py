"""How a command shows its result: on the real standard output (a campaign law's print
goes to standard error while --json holds it), in plain characters where the terminal
cannot encode ± or µ, saved first where --out is given."""

import codecs
import contextlib
import json
import sys
from typing import Any

from ..base.atomic import jsonable
from .options import inputs

_OUT = None  # where the result goes when standard output is kept for JSON


def show(text) -> None:
    """Print a command's result (JSON or its table) on the real standard output."""
    print(text, file=_OUT or sys.stdout)


_PLAIN = {"±": "+-", "µ": "u", "−": "-", "×": "x", "≤": "<=", "≥": ">=", "→": "->", "·": "."}


def _plain(err):
    text = err.object[err.start : err.end]
    return "".join(_PLAIN.get(c, "?") for c in text), err.end


def plain_text_where_needed() -> None:
    """On a terminal that cannot encode ± or µ (PYTHONIOENCODING=ascii, a Latin-1 locale),
    write them as +- and u rather than failing after the work is done."""
    codecs.register_error("crater_infer_plain", _plain)
    streams: tuple[Any, ...] = (sys.stdout, sys.stderr)  # TextIOWrappers, or a test's
    for stream in streams:
        try:
            "±µ".encode(stream.encoding or "ascii")
        except (UnicodeEncodeError, LookupError):
            with contextlib.suppress(AttributeError, ValueError):
                stream.reconfigure(errors="crater_infer_plain")


def save_and_show(result, args, save) -> int:
    """Save ``result`` to ``--out`` if given, then print it as JSON or as a table."""
    if args.out:
        save(result, args.out, force=args.force, inputs=inputs(args))
    if args.json:
        out = result.to_dict()
        if args.out:
            out["out"] = str(args.out)
        show(json.dumps(jsonable(out)))
    else:
        show(result.table())
        if args.out:
            print(f"saved {args.out}")
    return 0


@contextlib.contextmanager
def json_held():
    """While a command runs with --json: its result on the real standard output, anything
    else printed (a campaign law's print, say) on standard error."""
    global _OUT
    _OUT = sys.stdout
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _OUT = None
