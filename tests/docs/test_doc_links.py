"""The documents' links and names point at things that exist.

Every relative link of README.md and docs/ resolves, every repository path and every
``coopnav.*`` name they quote in backticks exists, and every "docs/method.md section N" the
code, the tests and the documents cite is a section of docs/method.md.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SHARED = ROOT.parent / "shared"

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
QUOTED = re.compile(r"`([^`\s]+)`")
#: Repository paths as the documents quote them, from the repository root.
REPOSITORY_PATH = re.compile(r"^(?:src|tests|docs|benchmarks|\.ci)/[\w./-]*$")
DOTTED_NAME = re.compile(r"^coopnav(?:\.[A-Za-z_]\w*)+$")
METHOD_CITATION = re.compile(
    r"method\.md\)?,?\s+sections?\s+(\d+(?:\s*(?:,|and|-)\s*\d+)*)", re.IGNORECASE)
METHOD_SECTION = re.compile(r"^## (\d+)\. ", re.MULTILINE)


def _ids(paths: list[Path]) -> list[str]:
    return [str(path.relative_to(ROOT)) for path in paths]


@pytest.mark.parametrize("document", DOCUMENTS, ids=_ids(DOCUMENTS))
def test_relative_links_resolve(document: Path) -> None:
    text = document.read_text(encoding="utf-8")
    targets = [t for t in LINK.findall(text) if not re.match(r"^(?:[a-z]+:|#)", t)]
    missing = [t for t in targets if not (document.parent / t.split("#")[0]).exists()]
    assert not missing, f"{document.name}: links to missing files {missing}"


@pytest.mark.parametrize("document", DOCUMENTS, ids=_ids(DOCUMENTS))
def test_quoted_paths_exist(document: Path) -> None:
    quoted = QUOTED.findall(document.read_text(encoding="utf-8"))
    paths = [q.split("::")[0].rstrip(".,;:") for q in quoted]
    missing = [p for p in paths if REPOSITORY_PATH.match(p) and not (ROOT / p).exists()]
    shared = [p for p in paths if p.startswith("../shared/")]
    if SHARED.is_dir():
        missing += [p for p in shared if not (ROOT / p).exists()]
    assert not missing, f"{document.name}: names paths that do not exist: {missing}"


def _module_file(parts: list[str]) -> tuple[Path, int]:
    """The source file of the longest module prefix of ``parts``, and that prefix's length."""
    found = (ROOT / "src" / "coopnav" / "__init__.py", 1)
    for end in range(2, len(parts) + 1):
        base = ROOT / "src" / Path(*parts[:end])
        for candidate in (base / "__init__.py", base.with_suffix(".py")):
            if candidate.is_file():
                found = (candidate, end)
    return found


@pytest.mark.parametrize("document", DOCUMENTS, ids=_ids(DOCUMENTS))
def test_quoted_coopnav_names_exist(document: Path) -> None:
    names = {q.rstrip(".,;:") for q in QUOTED.findall(document.read_text(encoding="utf-8"))}
    missing = []
    for name in sorted(n for n in names if DOTTED_NAME.match(n)):
        parts = name.split(".")
        source, depth = _module_file(parts)
        attributes = parts[depth:]
        text = source.read_text(encoding="utf-8")
        if len(attributes) > 2 or not all(re.search(rf"\b{a}\b", text) for a in attributes):
            missing.append(name)
    assert not missing, f"{document.name}: names no such module or attribute: {missing}"


def _citations(text: str) -> set[int]:
    # Comments wrap citations over lines: "docs/method.md\n#: section 4".
    flat = re.sub(r"\s*\n\s*(?:#:?)?\s*", " ", text)
    cited: set[int] = set()
    for group in METHOD_CITATION.findall(flat):
        numbers = [int(n) for n in re.findall(r"\d+", group)]
        if "-" in group and len(numbers) == 2:
            numbers = list(range(numbers[0], numbers[1] + 1))
        cited.update(numbers)
    return cited


def test_cited_method_sections_exist() -> None:
    sections = {int(n) for n in METHOD_SECTION.findall(
        (ROOT / "docs" / "method.md").read_text(encoding="utf-8"))}
    sources = [*sorted((ROOT / "src").rglob("*.py")), *sorted((ROOT / "tests").rglob("*.py")),
               *DOCUMENTS]
    missing = {}
    for source in sources:
        absent = _citations(source.read_text(encoding="utf-8")) - sections
        if absent:
            missing[str(source.relative_to(ROOT))] = sorted(absent)
    assert not missing, f"docs/method.md has no such section: {missing}"
