"""Sections every kind of folder shares: its config, its figures and its history."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from coopnav.errors import CoopnavError
from coopnav.report._blocks import (
    Block,
    Bullets,
    Code,
    Figure,
    Heading,
    Paragraph,
    format_seconds,
    format_value,
)
from coopnav.report._captions import figure_caption
from coopnav.report._read import CONFIG_FILE, read_entries

#: Image files embedded as figures, by suffix, and their MIME types.
IMAGE_TYPES = {".png": "image/png", ".gif": "image/gif"}
#: Fields of a history entry that every entry has; the others are shown as extras.
HISTORY_FIELDS = ("command", "started", "finished", "elapsed_s", "coopnav_version", "code",
                  "host", "machine")


def config_blocks(folder: Path, level: int) -> list[Block]:
    """The ``config.toml`` of ``folder`` in a code block (folded in HTML)."""
    path = folder / CONFIG_FILE
    if not path.is_file():
        return [Heading("Config", level), Paragraph(f"No {CONFIG_FILE} in {folder}.")]
    return [Heading("Config", level),
            Code(read_text(path), summary=f"{CONFIG_FILE}: the resolved config of every key")]


def read_text(path: Path) -> str:
    """The UTF-8 text of ``path``."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise CoopnavError(f"{path}: cannot be read ({err.strerror}); rerun the command "
                           "that wrote the folder") from None
    except UnicodeDecodeError:
        raise CoopnavError(f"{path}: not UTF-8 text; rerun the command that wrote the "
                           "folder") from None


def figure_blocks(folder: Path, root: Path, level: int) -> list[Block]:
    """Every PNG and GIF image in ``folder``, by name; an SVG of the same name is linked."""
    images = sorted(path for path in folder.iterdir()
                    if path.suffix in IMAGE_TYPES and path.is_file())
    if not images:
        return []
    blocks: list[Block] = [Heading("Figures", level)]
    for path in images:
        svg = path.with_suffix(".svg")
        twins = (svg.relative_to(root).as_posix(),) if svg.is_file() else ()
        blocks.append(Figure(path=path.relative_to(root).as_posix(), data=path.read_bytes(),
                             mime=IMAGE_TYPES[path.suffix], caption=figure_caption(path),
                             twins=twins))
    return blocks


def history_blocks(folder: Path, level: int, commands: list[str]) -> list[Block]:
    """How long the commands that wrote ``folder`` took, and ``commands``, which repeat it."""
    entries = read_entries(folder)
    blocks: list[Block] = [Heading("How long it took", level)]
    if entries:
        total_s = sum(_elapsed_s(entry) or 0.0 for entry in entries)
        blocks += [Paragraph(f"{len(entries)} command(s) wrote this folder, "
                             f"{format_seconds(total_s)} in all:"),
                   Bullets([_history_line(entry) for entry in entries])]
    else:
        blocks.append(Paragraph(f"{folder} has no history.jsonl, so the time taken is not "
                                "known."))
    if not commands:
        return [*blocks, Paragraph("Nor is the command that made it: the folder records "
                                   "neither its history nor its options.")]
    source = ("its last command with the trials and cases the folder holds" if entries else
              "the folder's records (no history.jsonl)")
    lead = ("These commands repeat" if len(commands) > 1 else "This command repeats")
    per_count = " (one command per trial count the cases hold)" if len(commands) > 1 else ""
    return [*blocks, Heading("How to repeat it", level),
            Paragraph(f"{lead} the folder as it is, from {source}{per_count}; a batch or "
                      "study rerun resumes what is on disk, flying only the missing trials:"),
            *(Code(command) for command in commands)]


def _elapsed_s(entry: dict[str, Any]) -> float | None:
    elapsed = entry.get("elapsed_s")
    return float(elapsed) if isinstance(elapsed, int | float) else None


def _history_line(entry: dict[str, Any]) -> str:
    extras = ", ".join(f"{key} {format_value(value)}" for key, value in entry.items()
                       if key not in HISTORY_FIELDS)
    elapsed_s = _elapsed_s(entry)
    took = "time unknown" if elapsed_s is None else format_seconds(elapsed_s)
    code = f" (code {entry['code']})" if entry.get("code") else ""
    machine = f" ({entry['machine']})" if entry.get("machine") else ""
    return (f"{entry.get('started', '?')} to {entry.get('finished', '?')} ({took}, coopnav "
            f"{entry.get('coopnav_version', '?')}{code} on {entry.get('host', '?')}{machine}"
            f"{'; ' + extras if extras else ''}): {entry.get('command', '?')}")
