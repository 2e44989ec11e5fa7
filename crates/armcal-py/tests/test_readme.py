"""The README's Python blocks run as written, from the repository's root (issue 19: "every
code block of the README runs as written on a fresh clone"), and the figure the README
quotes beside its sphere fit is the one printed."""

import contextlib
import io
import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def python_blocks():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_readme_has_python_blocks():
    assert python_blocks(), "README.md has no ```python block"


@pytest.mark.parametrize("k", range(len(python_blocks())))
def test_readme_python_block_runs_as_written(k, monkeypatch):
    block = python_blocks()[k]
    monkeypatch.chdir(REPO)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, f"README.md python block {k + 1}", "exec"), {})
    printed = out.getvalue()
    # a figure the block quotes in a comment after a print (`# 42.119611 mm`) is the printed one
    for quoted in re.findall(r"print\(.*\)\s*#\s*([-+0-9.]+ mm)", block):
        assert quoted in printed, f"README says {quoted}, the block printed:\n{printed}"
