"""Build a folder's report and write it as ``report.html`` and ``report.md``."""

from __future__ import annotations

import os
from pathlib import Path

from coopnav.atomic import write_atomic, write_text
from coopnav.errors import CoopnavError
from coopnav.report._blocks import Block, Figure, Heading, Paragraph, Prose
from coopnav.report._html import render_html
from coopnav.report._kinds import (
    all_blocks,
    batch_blocks,
    run_blocks,
    study_blocks,
    study_description,
)
from coopnav.report._markdown import render_markdown
from coopnav.report._read import folder_kind
from coopnav.report._repeat import repeat_commands
from coopnav.report._sections import history_blocks, read_text

REPORT_HTML = "report.html"
REPORT_MD = "report.md"
#: Notes written by hand in a folder (what its numbers mean, why they differ from the
#: paper's), shown after the report's description.
NOTES_FILE = "notes.md"
#: What each kind of folder is, said at the top of its report.
KIND_TEXT = {
    "run": "A run folder: one trial flown by coopnav run.",
    "mc": "A Monte Carlo folder: a batch of trials flown by coopnav mc.",
    "study": "A study folder: one of the paper's studies, reproduced by coopnav reproduce.",
    "all": "A folder of studies: the paper's studies, each reproduced by coopnav reproduce "
           "into a subfolder (as reproduce all does).",
}


def build_report(folder: Path) -> tuple[str, list[Block]]:
    """The title and the blocks of the report of ``folder``: after the title and a one-line
    description, the key results (a study's table), then the rest, how to repeat it, and the
    configs last.

    Raises
    ------
    CoopnavError
        ``folder`` is missing or not a result folder, or one of its files is unreadable.
    """
    folder = Path(folder)
    kind = folder_kind(folder)
    title = f"coopnav report: {folder.resolve().name}"
    description = KIND_TEXT[kind]
    if kind == "run":
        body, tail = run_blocks(folder, folder, 2)
    elif kind == "mc":
        body, tail = batch_blocks(folder, 2)
    elif kind == "study":
        description += " " + study_description(folder)
        body, tail = study_blocks(folder, folder, 2)
    else:
        body, tail = all_blocks(folder, folder, 2)
    notes: list[Block] = []
    if (folder / NOTES_FILE).is_file():
        notes = [Heading("Notes", 2), Prose(read_text(folder / NOTES_FILE))]
    return title, [Heading(title, 1), Paragraph(description), *notes, *body,
                   *history_blocks(folder, 2, repeat_commands(folder, kind)),
                   Heading("The folder", 2), Paragraph(f"Folder: {_shown(folder)}"), *tail]


def _shown(folder: Path) -> str:
    """The folder as the command named it, or in full where it named none (``.``)."""
    return str(folder.resolve() if folder.parts == () else folder)


def write_report(folder: Path, markdown: Path | None = None) -> tuple[Path, Path]:
    """Write ``folder/report.html`` (self-contained) and ``folder/report.md`` atomically, and
    the figures the report made for the Markdown to link; return the two report paths.
    ``markdown``: write the Markdown there instead, its links relative to where it lies (a
    page of the docs made from a results folder).

    Raises
    ------
    CoopnavError
        As :func:`build_report`, or the folder is not writable.
    """
    folder = Path(folder)
    title, blocks = build_report(folder)
    markdown_path = folder / REPORT_MD if markdown is None else Path(markdown)
    if markdown_path.suffix.lower() != ".md" or not markdown_path.parent.is_dir():
        raise CoopnavError(f"--markdown {markdown_path}: must be a .md file in a folder that "
                           "exists")
    prefix = Path(os.path.relpath(folder.resolve(), markdown_path.parent.resolve())).as_posix()
    prefix = "" if prefix == "." else prefix + "/"
    try:
        for block in blocks:
            if isinstance(block, Figure) and block.generated:
                _write_bytes(folder / block.path, block.data)
        return (write_text(folder / REPORT_HTML, render_html(title, blocks)),
                write_text(markdown_path, render_markdown(blocks, prefix)))
    except OSError as err:
        raise CoopnavError(f"{folder}: cannot write the report ({err.strerror}); make the "
                           "folder writable") from None


def _write_bytes(path: Path, data: bytes) -> Path:
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))
