"""The pieces of the package's HTML pages (the report, the design demonstration): figures
as embedded PNG, tables, the style sheet, the page."""

import base64
import html
import io

from .._version import __version__
from ..base.atomic import GENERATOR

DPI = 150  # figures as a lab would print them


def png(fig) -> bytes:
    """The figure as PNG bytes (and closed)."""
    return images(fig)[0]


def images(fig, svg=False) -> tuple:
    """(PNG bytes at ``DPI``, SVG bytes if ``svg`` else None) of the figure, then closed."""
    import matplotlib.pyplot as plt
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    from ..plots.style import own_settings

    # a constrained layout already holds its titles and legends: cropping it to the drawn
    # extent would draw it twice (ArviZ's figures, without one, are cropped)
    laid_out = isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine) or hasattr(
        fig,
        "_crater_grid",  # a fixed grid of panels holds its legend and titles too
    )
    out = []
    for form in ("png", "svg") if svg else ("png",):
        buf = io.BytesIO()
        with own_settings():
            fig.savefig(buf, format=form, dpi=DPI, bbox_inches=None if laid_out else "tight")
        out.append(buf.getvalue())
    plt.close(fig)
    return out[0], (out[1] if svg else None)


def table(header, rows) -> str:
    """An HTML table; ``header`` None makes a key-value table (left-aligned, no header)."""
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    if header is None:
        return f"<table class='kv'><tbody>{body}</tbody></table>"
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def img(png: bytes, alt: str = "figure") -> str:
    """The PNG embedded in an <img>, shown at the figure's size in inches (96 px each; the
    150 dpi of the file is for zooming and printing)."""
    data = base64.b64encode(png).decode()
    width = round(int.from_bytes(png[16:20], "big") * 96 / DPI)  # the IHDR's width
    return f'<img alt="{html.escape(alt)}" width="{width}" src="data:image/png;base64,{data}">'


def figure(png: bytes, alt: str, caption: str) -> str:
    """The PNG in a <figure> with its caption."""
    return f"<figure>{img(png, alt)}<figcaption>{html.escape(caption)}</figcaption></figure>"


STYLE = """
body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0; font-size: .9em; }
td, th { border: 1px solid #ddd; padding: .2em .6em; text-align: right; }
td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; height: auto; display: block; margin: .8em 0; }
.verdict { font-size: 1.1em; background: #f3f6fa; padding: .6em; border-left: 4px solid #4a7; }
.warn { color: #a50; }
.verdict.misfit { border-left-color: #c60; background: #fdf5ec; }
table.kv td { text-align: left; }
figure { margin: 1.2em 0; } figcaption { font-size: .9em; color: #444; max-width: 60em; }
.subtitle { font-size: 1.1em; color: #555; margin-top: -.6em; }
"""


def page(title: str, body: str, heading: str | None = None, subtitle: str = "") -> str:
    """A whole page that opens without a network: the style sheet inline, ``heading``
    (the title where None) on top, ``subtitle`` under it."""
    title = html.escape(title)
    sub = f"<p class='subtitle'>{html.escape(subtitle)}</p>" if subtitle else ""
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f'<meta name="generator" content="{GENERATOR} {__version__}">'
        f"<title>{title}</title><style>{STYLE}</style></head>"
        f"<body><h1>{html.escape(heading or title)}</h1>{sub}{body}</body></html>"
    )
