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


def shell_blocks():
    """The README's self-contained shell stories on the real recordings: the ```sh blocks
    (indented ones too) that start by naming the data, `M=../shared/realdata/mukca`."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^( *)```sh\n(.*?)^\1```", text, flags=re.S | re.M)
    out = []
    for indent, body in blocks:
        lines = [l[len(indent):] if l.startswith(indent) else l for l in body.splitlines()]
        if lines and lines[0].startswith("M=../shared/realdata/mukca"):
            out.append("\n".join(lines) + "\n")
    return out


def test_the_readme_has_real_data_stories():
    assert len(shell_blocks()) >= 2, "README.md: the Kinova and Panda stories are gone"


@pytest.mark.parametrize("k", range(len(shell_blocks())))
def test_readme_real_data_story_runs_as_written(k, tmp_path):
    import shutil
    import subprocess

    shared = REPO.parent / "shared" / "realdata" / "mukca"
    if not shared.is_dir():
        pytest.skip(f"README story {k + 1} skipped: {shared} (the real recordings) is absent")
    cli = os.environ.get("ARMCAL_CLI")
    exe = Path(cli) if cli else shutil.which("armcal")
    if exe is None:
        pytest.skip("README story skipped: no armcal binary ($ARMCAL_CLI, or armcal on PATH)")
    # the story runs in a folder of its own, with `../shared` beside it as beside the repo
    work = tmp_path / "work"
    work.mkdir()
    (tmp_path / "shared").symlink_to(REPO.parent / "shared")
    env = dict(os.environ, PATH=f"{Path(exe).resolve().parent}{os.pathsep}{os.environ['PATH']}")
    p = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", shell_blocks()[k]],
        cwd=work, env=env, capture_output=True, text=True,
    )
    assert p.returncode == 0, f"README story {k + 1}:\n{shell_blocks()[k]}\n{p.stderr}"
    assert "panicked" not in p.stderr
