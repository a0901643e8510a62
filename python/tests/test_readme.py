"""The README's Python, run as written: every ```python block of the README, each in a fresh
interpreter, against a real daemon (the one of conftest.py, named by $FRAMETREE_SERVICE as the
README says), so that an example that does not run fails here."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from conftest import REPO

BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def readme_blocks() -> list[str]:
    return BLOCK.findall((REPO / "README.md").read_text(encoding="utf-8"))


def test_the_readme_has_python_blocks():
    assert len(readme_blocks()) >= 2, "the in-process and the daemon examples"


@pytest.mark.parametrize("index", range(len(readme_blocks())))
def test_a_readme_python_block_runs_as_written(index, daemon, tmp_path):
    block = readme_blocks()[index]
    env = {**os.environ, "FRAMETREE_SERVICE": daemon.root}
    # A hang guard, far beyond what the blocks need.
    ran = subprocess.run(
        [sys.executable, "-c", block], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert ran.returncode == 0, f"README block {index}:\n{block}\nstdout:\n{ran.stdout}\nstderr:\n{ran.stderr}"
    # What the comments say it prints (`print(...)  # value`), it prints.
    said = [
        line.split("#", 1)[1].strip() for line in block.splitlines() if line.strip().startswith("print(") and "#" in line
    ]
    printed = ran.stdout.splitlines()
    assert len(printed) == len(said), (said, printed)
    for want, got in zip(said, printed):
        want = want.removesuffix("...").strip()
        assert got.startswith(want), f"README block {index} says it prints {want!r}, it printed {got!r}"
