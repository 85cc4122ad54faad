"""The pieces of a report page shared by the one-pile report and the ensemble's: a table
and the figures in Markdown and in self-contained HTML (figures embedded as base64 PNG).

Room: the pieces of a report page (tables, figures) in Markdown and HTML. Imports nothing
of diskpile.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

__all__ = ["html_document", "html_figures", "html_table", "markdown_figures",
           "markdown_table", "value_error"]


def value_error(value: float, error: float | None) -> str:
    """``value +- error`` rounded to the error's first significant digit (two where it is
    1), in a shared exponent for large or small values: 8812, 612 -> "8.8e3 +- 0.6e3";
    0.412, 0.043 -> "0.41 +- 0.04". A missing or non-finite error gives the value alone
    (4 significant digits); a non-finite value gives "nan"."""
    if value is None or not math.isfinite(value):
        return "nan"
    if error is None or not math.isfinite(error) or error <= 0:
        return f"{value:.4g}"
    exp = math.floor(math.log10(abs(value))) if value != 0 else 0
    shared = exp if (exp >= 3 or exp <= -3) else 0
    m, e = value / 10.0**shared, error / 10.0**shared
    lead = math.floor(math.log10(e))
    digits = max(0, -lead + (1 if e / 10.0**lead < 2 else 0))
    tail = f"e{shared}" if shared else ""
    return f"{m:.{digits}f}{tail} +- {e:.{digits}f}{tail}"

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
          "table{border-collapse:collapse}td,th{border:1px solid #aaa;padding:3px 8px}"
          "img{max-width:100%}figure{margin:2em 0}")


def markdown_table(header: list[str], rows: list[list[str]], code: int) -> list[str]:
    """Lines of a Markdown table; column ``code`` (a results key) set as code."""
    cells = [[f"`{c}`" if k == code else c for k, c in enumerate(row)] for row in rows]
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(row) + " |" for row in cells]


def markdown_figures(figs: dict, captions: dict) -> list[str]:
    """Lines linking each figure's PNG (``figures/<name>.png``) with its caption."""
    out = []
    for name in figs:
        out += [f"![{name}](figures/{name}.png)", "", captions[name], ""]
    return out


def html_table(header: list[str], rows: list[list[str]], code: int) -> str:
    """An HTML table; column ``code`` (a results key) set as code."""
    e = html.escape
    out = ["<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f"<td><code>{e(c)}</code></td>" if k == code
                                    else f"<td>{e(c)}</td>" for k, c in enumerate(row))
                   + "</tr>")
    return "\n".join(out) + "</table>"


def html_figures(figs: dict, captions: dict) -> str:
    """Each figure ({name: [png, pdf]}) as an embedded PNG with its caption."""
    e = html.escape
    parts = []
    for name, paths in figs.items():
        data = base64.b64encode(Path(paths[0]).read_bytes()).decode("ascii")
        parts.append(f"<figure><img alt='{e(name)}' src='data:image/png;base64,{data}'>"
                     f"<figcaption>{e(captions[name])}</figcaption></figure>")
    return "\n".join(parts)


def html_document(title: str, body: list[str]) -> str:
    """A self-contained HTML page: ``title`` as its title and heading, then ``body``
    (HTML fragments)."""
    t = html.escape(title)
    return "\n".join(["<!DOCTYPE html>", "<html><head><meta charset='utf-8'>",
                      f"<title>{t}</title>", f"<style>{_STYLE}</style></head><body>",
                      f"<h1>{t}</h1>", *body, "</body></html>"]) + "\n"
