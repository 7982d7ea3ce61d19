"""Every Python example of the README runs, uses the top-level API only, and prints what it says.

A ```python block is run as a script in a scratch folder that sees the repository's configs/;
when the README follows it with a ```text block, the script's output must be that text.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCK = re.compile(r"```python\n(?P<code>.*?)```(?:\n+```text\n(?P<out>.*?)```)?", re.S)

#: What an example may import: the two packages' top levels, and the standard tools.
ALLOWED = {"activepolicy", "sims", "numpy", "dataclasses", "math"}


def examples() -> list[tuple[int, str, str | None]]:
    text = README.read_text(encoding="utf-8")
    return [(text[: m.start()].count("\n") + 1, m["code"], m["out"])
            for m in BLOCK.finditer(text)]


def test_the_readme_has_examples_with_their_output():
    found = examples()
    assert len(found) >= 3
    assert sum(out is not None for _, _, out in found) >= 2


@pytest.mark.parametrize(("line", "code", "expected"), examples(),
                         ids=[f"line{line}" for line, _, _ in examples()])
def test_a_readme_example_runs_and_prints_what_it_says(tmp_path, line, code, expected):
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for name in names:
            assert name in ALLOWED, f"README line {line}: imports {name}, not the top-level API"
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONWARNINGS": ""}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env=env)
    assert done.returncode == 0, f"README line {line}:\n{done.stderr}"
    if expected is not None:
        assert done.stdout == expected, f"README line {line} prints:\n{done.stdout}"
