"""A report as Markdown: the same blocks, figures linked by their path in the folder."""

from __future__ import annotations

import re
from collections.abc import Sequence
from urllib.parse import quote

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

#: Characters of plain text that Markdown would read as markup (emphasis, code, links, HTML).
MARKUP = re.compile(r"[\\`*\[\]<>]")


def render_markdown(blocks: Sequence[Block], prefix: str = "") -> str:
    """The Markdown text of ``blocks``; links are relative to the report's folder, or with
    ``prefix`` (``"results/record/"``) before them, to a file that lies elsewhere."""
    return "\n\n".join(_render(block, prefix) for block in blocks) + "\n"


def _render(block: Block, prefix: str) -> str:
    match block:
        case Heading(text, level):
            return f"{'#' * level} {_escape(text)}"
        case Paragraph(text):
            return _escape(text)
        case Caveat(text):
            return f"> **{_escape(text)}**"
        case Bullets(items):
            return "\n".join(f"- {_escape(item)}" for item in items)
        case Code(text, summary):
            longest = max((len(run) for run in re.findall("`+", text)), default=0)
            fence = "`" * max(3, longest + 1)
            code = f"{fence}\n{text.rstrip()}\n{fence}"
            return code if summary is None else f"{_escape(summary)}:\n\n{code}"
        case Prose(text):
            return text.strip()
        case Table(columns, rows):
            lines = [_row(columns), _row(["---"] * len(columns)), *map(_row, rows)]
            return "\n".join(lines)
        case Figure(path, _, _, caption, twins):
            links = ", ".join(f"[{twin.rsplit('/', 1)[-1]}]({quote(prefix + twin)})"
                              for twin in twins)
            also = f" (also {links})" if links else ""
            return (f"![{_escape(caption)}]({quote(prefix + path)})\n\n*{_escape(caption)}*"
                    f"{also}")
    raise TypeError(f"not a report block: {block!r}")


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(_escape(c).replace("|", "\\|").replace("\n", " ")
                             for c in cells) + " |"


def _escape(text: str) -> str:
    """``text`` with the characters that would start Markdown markup or HTML backslashed."""
    return MARKUP.sub(r"\\\g<0>", text)
