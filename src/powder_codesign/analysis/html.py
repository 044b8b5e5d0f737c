"""A self-contained HTML page: inline CSS, figures embedded as base64 data URIs, no network access.

A small inline script marks the page once every image has loaded (``data-figures`` on ``<body>``:
``"loaded/total"``) and reports an image that failed on the console, so that a headless browser can check
the page.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field

from powder_codesign.analysis.tables import Table, Value

MIME = {"png": "image/png", "gif": "image/gif"}

CSS = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #222; margin: 0 auto;
       max-width: 1180px; padding: 0 24px 48px; }
h1 { font-size: 24px; margin: 24px 0 4px; }
h2 { font-size: 19px; margin: 32px 0 8px; border-bottom: 1px solid #ddd; }
.meta { color: #666; margin: 0 0 12px; }
.banner { padding: 10px 14px; border-radius: 6px; margin: 12px 0; }
.partial { background: #fff1d6; border: 1px solid #e0a526; }
.complete { background: #e6f4ea; border: 1px solid #7cb88b; }
figure { margin: 12px 0 20px; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #555; font-size: 13px; margin-top: 4px; }
table { border-collapse: collapse; font-size: 12.5px; margin: 6px 0 4px; }
th, td { border: 1px solid #ddd; padding: 3px 7px; text-align: right; white-space: nowrap; }
th { background: #f4f4f4; } td.text { text-align: left; font-family: ui-monospace, monospace; }
.note { color: #555; font-size: 13px; } .scroll { overflow-x: auto; max-width: 100%; }
.gallery { display: flex; flex-wrap: wrap; gap: 0 16px; } .gallery figure { flex: 0 1 560px; }
nav { font-size: 13px; margin: 4px 0 8px; } nav a { margin-right: 12px; }
details { margin: 8px 0; } summary { cursor: pointer; font-weight: 600; }
"""

SCRIPT = """
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  var loaded = images.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-figures", loaded.length + "/" + images.length);
  images.forEach(function (i) {
    if (!(i.complete && i.naturalWidth > 0)) { console.error("figure failed to load: " + i.alt); }
  });
});
"""


def esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def data_uri(data: bytes, ext: str) -> str:
    return f"data:{MIME[ext]};base64,{base64.b64encode(data).decode('ascii')}"


def figure(data: bytes, ext: str, alt: str, caption: str, file: str | None = None) -> str:
    """An embedded figure with its caption (and a link to the file written beside the page)."""
    link = f' (<a href="{esc(file)}">{esc(file)}</a>)' if file else ""
    return (f'<figure><img src="{data_uri(data, ext)}" alt="{esc(alt)}">'
            f"<figcaption>{esc(caption)}{link}</figcaption></figure>")


def _cell(value: Value) -> str:
    if value is None:
        return "<td></td>"
    if isinstance(value, float):
        return f"<td>{value:.3g}</td>" if abs(value) < 1e-3 and value != 0 else f"<td>{value:.3f}</td>"
    if isinstance(value, int):
        return f"<td>{value}</td>"
    return f'<td class="text">{esc(value)}</td>'


def table(t: Table, file: str | None = None, max_rows: int = 50) -> str:
    """*t* as HTML (its first *max_rows* rows; the CSV file has them all)."""
    head = "".join(f"<th>{esc(c)}</th>" for c in t.columns)
    body = "".join("<tr>" + "".join(_cell(row.get(c)) for c in t.columns) + "</tr>" for row in t.rows[:max_rows])
    more = f" Showing {max_rows} of {len(t.rows)} rows." if len(t.rows) > max_rows else ""
    link = f' CSV: <a href="{esc(file)}">{esc(file)}</a>.' if file else ""
    note = f'<p class="note">{esc(t.note)}{more}{link}</p>' if (t.note or more or link) else ""
    return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>{note}'


def facts(items: Sequence[tuple[str, object]]) -> str:
    """A two-column table of labelled values."""
    rows = "".join(f'<tr><th style="text-align:left">{esc(k)}</th><td class="text">{esc(v)}</td></tr>'
                   for k, v in items)
    return f"<table>{rows}</table>"


def paragraph(text: str, cls: str = "note") -> str:
    return f'<p class="{cls}">{esc(text)}</p>'


@dataclass
class Section:
    """A heading and its HTML parts."""

    title: str
    parts: list[str] = field(default_factory=list)

    def add(self, part: str) -> Section:
        self.parts.append(part)
        return self


def page(title: str, meta: str, partial: Sequence[str], sections: Sequence[Section]) -> str:
    """The whole document."""
    if partial:
        items = "".join(f"<li>{esc(p)}</li>" for p in partial)
        banner = (f'<div class="banner partial" id="status" data-partial="true"><strong>Partial report</strong>: '
                  f"this run is in progress or was interrupted; it shows what exists.<ul>{items}</ul></div>")
    else:
        banner = '<div class="banner complete" id="status" data-partial="false"><strong>Complete run</strong>.</div>'
    shown = [s for s in sections if s.parts]
    nav = "".join(f'<a href="#s{i}">{esc(s.title)}</a>' for i, s in enumerate(shown))
    body = "".join(f'<section id="s{i}"><h2>{esc(s.title)}</h2>{"".join(s.parts)}</section>'
                   for i, s in enumerate(shown))
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{esc(title)}</title><style>{CSS}</style></head>"
            f'<body data-figures="pending"><h1>{esc(title)}</h1><p class="meta">{esc(meta)}</p>{banner}'
            f"<nav>{nav}</nav>{body}"
            f"<script>{SCRIPT}</script></body></html>\n")
