"""The pieces of the package's HTML pages (the report, the design demonstration): figures
as embedded PNG, tables, the style sheet, the page."""

import base64
import html
import io

from .._version import __version__
from ..io import GENERATOR


def png(fig) -> bytes:
    """The figure as PNG bytes (and closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def table(header, rows) -> str:
    """An HTML table; ``header`` None makes a key-value table (left-aligned, no header)."""
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    if header is None:
        return f"<table class='kv'><tbody>{body}</tbody></table>"
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def img(png: bytes) -> str:
    """The PNG embedded in an <img>."""
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


STYLE = """
body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0; font-size: .9em; }
td, th { border: 1px solid #ddd; padding: .2em .6em; text-align: right; }
td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; display: block; margin: .8em 0; }
.verdict { font-size: 1.1em; background: #f3f6fa; padding: .6em; border-left: 4px solid #4a7; }
.warn { color: #a50; }
.verdict.misfit { border-left-color: #c60; background: #fdf5ec; }
table.kv td { text-align: left; }
"""


def page(title: str, body: str, heading: str | None = None) -> str:
    """A whole page that opens without a network: the style sheet inline, ``heading``
    (the title where None) on top."""
    title = html.escape(title)
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f'<meta name="generator" content="{GENERATOR} {__version__}">'
        f"<title>{title}</title><style>{STYLE}</style></head>"
        f"<body><h1>{html.escape(heading or title)}</h1>{body}</body></html>"
    )
