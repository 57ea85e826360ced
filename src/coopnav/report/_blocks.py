"""The parts a report is made of, shared by the HTML and the Markdown writer."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Heading:
    """A section title; ``level`` 1 is the report's title."""

    text: str
    level: int


@dataclass(frozen=True)
class Paragraph:
    """Plain text."""

    text: str


@dataclass(frozen=True)
class Caveat:
    """A warning the reader must not miss: highlighted in HTML, a bold quote in Markdown."""

    text: str


@dataclass(frozen=True)
class Bullets:
    """A list of short lines."""

    items: list[str]


@dataclass(frozen=True)
class Code:
    """Verbatim text (a config, a command); HTML folds it under ``summary`` when given."""

    text: str
    summary: str | None = None


@dataclass(frozen=True)
class Prose:
    """Markdown written by hand (a folder's notes): verbatim in Markdown, its paragraphs as
    plain text in HTML."""

    text: str


@dataclass(frozen=True)
class Table:
    """Rows of text cells under column titles."""

    columns: list[str]
    rows: list[list[str]]


@dataclass(frozen=True)
class Figure:
    """An image: embedded in HTML from ``data``, linked in Markdown by ``path``.

    ``path`` is relative to the report's folder (POSIX separators); ``twins`` are other
    formats of the same figure (an SVG), linked in Markdown; ``generated`` marks a figure the
    report made itself, which is written to ``path`` so that the Markdown link holds.
    """

    path: str
    data: bytes
    mime: str
    caption: str
    twins: tuple[str, ...] = ()
    generated: bool = False


Block = Heading | Paragraph | Caveat | Bullets | Code | Prose | Table | Figure


def format_value(value: object) -> str:
    """A JSON value as a table cell: floats to 6 significant digits, null as ``n/a``."""
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return ", ".join(map(format_value, value))
    return str(value)


def format_cell(text: str) -> str:
    """A CSV cell as a table cell: numbers as :func:`format_value` shows them, empty as n/a."""
    if not text:
        return "n/a"
    try:
        return str(int(text))
    except ValueError:
        pass
    try:
        return format_value(float(text))
    except ValueError:
        return text


def format_seconds(seconds: float) -> str:
    """A duration for people: ``2.82 s``, ``3 min 12 s``, ``1 h 05 min``."""
    if seconds < 60:
        return f"{seconds:.3g} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"
