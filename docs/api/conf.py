"""Sphinx configuration of coopnav's API reference, built from the docstrings (numpydoc).

Build it as CI does (warnings are errors)::

    python -m sphinx -W --keep-going -b html docs/api /tmp/coopnav-api

The pages are the ``.rst`` files beside this one, one per public module; the guides are
the Markdown files of ``docs/``, outside this tree.
"""

from importlib.metadata import version as _installed_version

project = "coopnav"
author = "coopnav developers"
copyright = "coopnav developers"
version = release = _installed_version("coopnav")

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
]

root_doc = "index"
exclude_patterns = ["build", "_build"]
templates_path: list[str] = []
html_theme = "alabaster"
html_static_path: list[str] = []
# Literal blocks in docstrings are equations and shapes, not Python.
highlight_language = "text"

# Members in source order (each module's __all__ where it has one), type hints in the
# signature only.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}

# numpydoc: no per-class member tables (autodoc lists the members), no stub pages.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# Docstring text that is plain prose but reads as reStructuredText markup.
rst_prolog = r"""
.. |estimated - true| replace:: \|estimated - true\|
"""


def _literal_block_after_summary(app, what, name, obj, options, lines):
    """Keep a literal block that a docstring's summary line introduces with ``::``.

    numpydoc dedents the text after the summary on its own, so the block loses the indent that
    makes it the summary's literal block; and when the block is all that follows a one-line
    summary, the docstring's own dedent (PEP 257, as ``inspect.cleandoc`` does) has taken it
    already. The block gets its indent back and a ``::`` paragraph of its own, the summary
    ends with ":", and the text renders as written.
    """
    end = next((i for i, line in enumerate(lines) if not line.strip()), len(lines))
    last = lines[end - 1].rstrip() if end else ""
    if not last.endswith("::") or last.strip() == "::" or end + 1 >= len(lines):
        return
    block = end + 1
    stop = next((i for i in range(block, len(lines)) if not lines[i].strip()), len(lines))
    if not lines[block].startswith(" "):
        lines[block:stop] = ["    " + line for line in lines[block:stop]]
    lines[end - 1] = last[:-1]
    lines[end:end] = ["", "::"]


def setup(app):
    # Before numpydoc's own handler (priority 500) reads the sections.
    app.connect("autodoc-process-docstring", _literal_block_after_summary, priority=100)
