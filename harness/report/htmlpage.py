"""Self-contained HTML pages: figures embedded as base64 PNG, tables from rows, one stylesheet."""
from __future__ import annotations

import base64
import html
import io
import re
from collections.abc import Sequence

__all__ = ["STYLE", "esc", "figure_png", "img", "inline_md", "md_table", "page", "table"]

STYLE = ("body{font-family:sans-serif;max-width:80em;margin:auto;padding:0 1em}table{border-collapse:collapse;"
         "margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%;text-align:left}"
         ".pass{background:#e8f5e9}.fail{background:#ffebee}.undetermined{background:#ffe082}.warn{background:#fff3e0}"
         "img{max-width:100%}"
         "code{background:#f4f4f4}")


def esc(v: object) -> str:
    """``v`` as HTML-escaped text."""
    return html.escape(str(v))


def inline_md(v: object) -> str:
    """Prose written for the Markdown report as HTML: escaped, with its ``code`` spans and *emphasis*, so the
    page does not show the Markdown's backticks and asterisks."""
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", esc(v))
    return re.sub(r"(?<![\w*])\*([^*\s][^*]*?)\*(?![\w*])", r"<em>\1</em>", text)


def figure_png(fig, dpi: int = 90, tight: bool = True) -> bytes:
    """The PNG bytes of a matplotlib figure (closed afterwards). ``tight``: cropped to what is drawn, which
    measures every artist first (a figure laid out with fixed margins passes False: its 48-panel doublets
    figure saved in 1.3 s instead of 3.2)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    plt.close(fig)
    return buf.getvalue()


def img(png: bytes, alt: str) -> str:
    """An ``<img>`` element with the PNG embedded (base64)."""
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def table(header: Sequence[str], rows: Sequence[Sequence[object]], classes: Sequence[str] | None = None,
          cell_classes: Sequence[Sequence[str]] | None = None) -> str:
    """An HTML table; ``classes`` gives each row a CSS class ("pass", "fail", "undetermined", "warn" or "");
    ``cell_classes`` each cell of a row one (a row's list may be shorter than the row)."""
    out = ["<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"]
    for i, row in enumerate(rows):
        cls = f' class="{esc(classes[i])}"' if classes and classes[i] else ""
        cells = cell_classes[i] if cell_classes else ()
        out.append(f"<tr{cls}>" + "".join(
            f'<td class="{esc(cells[j])}">{esc(c)}</td>' if j < len(cells) and cells[j] else f"<td>{esc(c)}</td>"
            for j, c in enumerate(row)) + "</tr>")
    return "".join(out) + "</table>"


def md_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """A Markdown table as lines ('|' in a cell written as '/')."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows)]


def page(title: str, body: list[str]) -> str:
    """A whole HTML page: ``title`` and the ``body`` fragments, with :data:`STYLE`."""
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title>"
            f"<style>{STYLE}</style></head><body>{''.join(body)}</body></html>\n")
