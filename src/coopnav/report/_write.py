"""Build a folder's report and write it as ``report.html`` and ``report.md``."""

from __future__ import annotations

from pathlib import Path

from coopnav.atomic import write_atomic, write_text
from coopnav.errors import CoopnavError
from coopnav.report._blocks import Block, Figure, Heading, Paragraph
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
from coopnav.report._sections import history_blocks

REPORT_HTML = "report.html"
REPORT_MD = "report.md"
#: What each kind of folder is, said at the top of its report.
KIND_TEXT = {
    "run": "A run folder: one trial flown by coopnav run.",
    "mc": "A Monte Carlo folder: a batch of trials flown by coopnav mc.",
    "study": "A study folder: one of the paper's studies, reproduced by coopnav reproduce.",
    "all": "A folder of studies: the paper's studies, reproduced by coopnav reproduce all.",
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
    return title, [Heading(title, 1), Paragraph(description), *body,
                   *history_blocks(folder, 2, repeat_commands(folder, kind)),
                   Heading("The folder", 2), Paragraph(f"Folder: {folder.resolve()}"), *tail]


def write_report(folder: Path) -> tuple[Path, Path]:
    """Write ``folder/report.html`` (self-contained) and ``folder/report.md`` atomically, and
    the figures the report made for the Markdown to link; return the two report paths.

    Raises
    ------
    CoopnavError
        As :func:`build_report`, or the folder is not writable.
    """
    folder = Path(folder)
    title, blocks = build_report(folder)
    try:
        for block in blocks:
            if isinstance(block, Figure) and block.generated:
                _write_bytes(folder / block.path, block.data)
        return (write_text(folder / REPORT_HTML, render_html(title, blocks)),
                write_text(folder / REPORT_MD, render_markdown(blocks)))
    except OSError as err:
        raise CoopnavError(f"{folder}: cannot write the report ({err.strerror}); make the "
                           "folder writable") from None


def _write_bytes(path: Path, data: bytes) -> Path:
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))
