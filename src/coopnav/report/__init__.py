"""Reports of result folders: ``report.html`` (self-contained) and ``report.md``.

:func:`write_report` reads a folder written by ``coopnav run``, ``coopnav mc`` or
``coopnav reproduce`` (one study or all of them) and writes what it holds: first the key
results (errors, accuracy bound, efficiency, dead reckoning; a study's table, behind a caveat
where it ran at another scale than the paper), then the comparison with the paper, the figures
with a sentence each, how long it took and the commands that repeat the folder as it is on
disk; the configs last.
"""

from coopnav.report._write import REPORT_HTML, REPORT_MD, build_report, write_report

__all__ = ["REPORT_HTML", "REPORT_MD", "build_report", "write_report"]
