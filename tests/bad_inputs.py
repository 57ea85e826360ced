"""Counting the bad inputs that the property tests try, for the issue's note.

Each property test calls :func:`tried` once per example; at the end of the session the counts
are written to ``bad-input-counts.json`` under pytest's base temporary folder and the total is
printed in the terminal summary (see ``tests/conftest.py``).
"""

from collections import Counter

#: Examples run, by test name.
COUNTS: Counter[str] = Counter()


def tried(test: str) -> None:
    """Count one example of the property test ``test``."""
    COUNTS[test] += 1
