"""docs/python.md's code blocks run, in order, in one namespace, as a reader would run them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "python.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.DOTALL | re.MULTILINE)


def test_the_blocks_are_found():
    blocks = BLOCK.findall(DOC.read_text(encoding="utf-8"))
    assert len(blocks) >= 4
    code = "\n".join(blocks)
    for name in ("resolve_config", "run_trial", "summarize", "run_batch"):
        assert name in code


@pytest.mark.usefixtures("one_numba_thread")
def test_the_python_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    for number, block in enumerate(BLOCK.findall(DOC.read_text(encoding="utf-8")), 1):
        exec(compile(block, f"{DOC.name} block {number}", "exec"), namespace)
    printed = capsys.readouterr().out
    assert "Config(n_uavs=4, duration_s=30" in printed
    assert "Config: scenario.n_uavs:" in printed
    assert "2 trials: mean" in printed
    assert (tmp_path / "batch" / "summary.json").is_file()
