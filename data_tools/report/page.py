"""The report page: plain HTML with inline CSS, images beside it, no script, nothing remote."""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path

CSS = """
body { font-family: sans-serif; max-width: 1200px; margin: 1em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { color: #444; font-size: 0.92em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
.note { background: #fff6dd; border-left: 4px solid #f2c14e; padding: 0.4em 0.8em; }
nav a { margin-right: 1em; }
"""


@dataclass
class Section:
    """One part of the page: a heading, an anchor and its HTML blocks in order."""

    title: str
    anchor: str
    blocks: list[str] = field(default_factory=list)


def figure(src: str, alt: str, caption: str) -> str:
    """An image beside the page (``src`` relative) with a caption."""
    return (
        f'<figure><img src="{html.escape(src)}" alt="{html.escape(alt)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def table(header: list[str], rows: list[list]) -> str:
    """A table; floats are shown with two decimals, ``None`` as a dash."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def paragraph(text: str) -> str:
    return f"<p>{html.escape(text)}</p>"


def note(text: str) -> str:
    """A highlighted remark: what a section cannot show and why."""
    return f'<p class="note">{html.escape(text)}</p>'


def listing(items: list[str]) -> str:
    return "<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>"


def write_page(path: Path, title: str, intro: list[str], sections: list[Section]) -> None:
    """Write the page: title, the intro blocks, a table of contents, the sections."""
    nav = " ".join(f'<a href="#{s.anchor}">{html.escape(s.title)}</a>' for s in sections)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        *intro,
        f"<nav>{nav}</nav>",
    ]
    for section in sections:
        parts.append(f'<h2 id="{section.anchor}">{html.escape(section.title)}</h2>')
        parts.extend(section.blocks)
    parts.append("</body></html>")
    Path(path).write_text("\n".join(parts) + "\n", encoding="utf-8")


def _cell(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)
