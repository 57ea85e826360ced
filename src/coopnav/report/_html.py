"""A report as one self-contained HTML page: inline stylesheet, figures as data URIs."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from html import escape

from coopnav.report._blocks import (
    Block,
    Bullets,
    Caveat,
    Code,
    Figure,
    Heading,
    Paragraph,
    Prose,
    Table,
)

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 62rem; margin: 2rem auto;
       padding: 0 1rem; line-height: 1.45; color: #222; }
h1, h2, h3, h4 { line-height: 1.2; }
table { border-collapse: collapse; margin: 0.8rem 0; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.6rem; text-align: left;
         vertical-align: top; }
th { background: #f2f2f2; }
pre { background: #f6f6f6; padding: 0.7rem; overflow-x: auto; }
img { max-width: 100%; }
figure { margin: 1rem 0; }
figcaption { color: #555; font-size: 0.9rem; }
.caveat { background: #fff4e0; border-left: 0.3rem solid #e69500; padding: 0.4rem 0.7rem;
          font-weight: 600; }
"""


def render_html(title: str, blocks: Sequence[Block]) -> str:
    """The page of ``blocks`` under the window title ``title``; every text is escaped."""
    body = "\n".join(_render(block) for block in blocks)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f"<title>{escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
            f"{body}\n</body>\n</html>\n")


def _render(block: Block) -> str:
    match block:
        case Heading(text, level):
            return f"<h{level}>{escape(text)}</h{level}>"
        case Paragraph(text):
            return f"<p>{escape(text)}</p>"
        case Caveat(text):
            return f'<p class="caveat">{escape(text)}</p>'
        case Bullets(items):
            return "<ul>\n" + "".join(f"<li>{escape(item)}</li>\n" for item in items) + "</ul>"
        case Code(text, summary):
            pre = f"<pre><code>{escape(text)}</code></pre>"
            return pre if summary is None else (
                f"<details><summary>{escape(summary)}</summary>\n{pre}\n</details>")
        case Prose(text):
            return "\n".join(f"<p>{escape(part.strip())}</p>"
                             for part in text.strip().split("\n\n") if part.strip())
        case Table(columns, rows):
            head = "".join(f"<th>{escape(c)}</th>" for c in columns)
            body = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>\n"
                           for row in rows)
            return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}</tbody>\n</table>"
        case Figure(path, data, mime, caption):
            uri = f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
            return (f'<figure><img src="{uri}" alt="{escape(path)}">'
                    f"<figcaption>{escape(caption)}</figcaption></figure>")
    raise TypeError(f"not a report block: {block!r}")
