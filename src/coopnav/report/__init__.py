"""Reports of result folders: ``report.html`` (self-contained) and ``report.md``.

:func:`write_report` reads a folder written by ``coopnav run``, ``coopnav mc`` or
``coopnav reproduce`` (one study or all of them) and writes what it holds: its kind, the
config, the tables, the figures, the comparison with the paper, how long it took and the
command that repeats it.
"""

from coopnav.report._write import REPORT_HTML, REPORT_MD, build_report, write_report

__all__ = ["REPORT_HTML", "REPORT_MD", "build_report", "write_report"]
