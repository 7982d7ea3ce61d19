"""Every Python example of the README and of the getting-started page runs, uses the top-level
API only, and prints what it says.

A ```python block of the README, or a ``.. code-block:: python`` of a docs page, is run as a
script in a scratch folder that sees the repository's configs/; when a ```text block (a
``.. code-block:: text``) follows it, the script's output must be that text.
"""

from __future__ import annotations

import ast
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The docs pages whose Python examples are run and checked like the README's.
PAGES = [ROOT / "docs" / "getting_started.rst"]
BLOCK = re.compile(r"```python\n(?P<code>.*?)```(?:\n+```text\n(?P<out>.*?)```)?", re.S)
#: A reStructuredText code block: the directive, a blank line, then lines indented by three
#: spaces (or blank) up to the first line that is not.
RST_BLOCK = r"^\.\. code-block:: {lang}\n\n(?P<{name}>(?:(?:   .*)?\n)+?)(?=\S|\Z)"
RST = re.compile(RST_BLOCK.format(lang="python", name="code")
                 + r"(?:\n*" + RST_BLOCK.format(lang="text", name="out") + ")?", re.M)

#: What an example may import: the two packages' top levels, and the standard tools.
ALLOWED = {"activepolicy", "sims", "numpy", "dataclasses", "math"}


def _dedent(block: str | None) -> str | None:
    if block is None:
        return None
    lines = [line[3:] for line in block.rstrip("\n").split("\n")]
    return "\n".join(lines) + "\n"


def examples() -> list[tuple[str, str, str | None]]:
    """(where, code, expected output or None) of every example, README first."""
    text = README.read_text(encoding="utf-8")
    found = [(f"README.md:{text[: m.start()].count(chr(10)) + 1}", m["code"], m["out"])
             for m in BLOCK.finditer(text)]
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        found += [(f"docs/{page.name}:{text[: m.start()].count(chr(10)) + 1}",
                   _dedent(m["code"]), _dedent(m["out"])) for m in RST.finditer(text)]
    return found


def test_the_readme_has_examples_with_their_output():
    found = examples()
    assert len(found) >= 3
    assert sum(out is not None for _, _, out in found) >= 2


@pytest.mark.parametrize(("line", "code", "expected"), examples(),
                         ids=[where for where, _, _ in examples()])
def test_a_readme_example_runs_and_prints_what_it_says(tmp_path, line, code, expected):
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for name in names:
            assert name in ALLOWED, f"{line}: imports {name}, not the top-level API"
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONWARNINGS": ""}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env=env)
    assert done.returncode == 0, f"{line}:\n{done.stderr}"
    if expected is not None:
        assert done.stdout == expected, f"{line} prints:\n{done.stdout}"


def test_the_readme_links_only_to_files_that_exist():
    # The built site has no published address, so the README links to its sources: a renamed or
    # removed page must not leave a dead link on the first screen.
    text = README.read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert len(local) >= 10, local
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, f"README links to files that do not exist: {missing}"


@pytest.mark.slow
def test_the_quick_start_prints_the_table_the_getting_started_page_shows(tmp_path):
    # The README's first command, run as written; the page's table is what it prints, the wall
    # time apart.
    setup = README.read_text(encoding="utf-8").split("## Set-up", 1)[1].split("\n## ", 1)[0]
    command = re.findall(r"```sh\n(.*?)```", setup, re.S)[0].strip().split(" && ")[-1]
    argv = shlex.split(command)
    assert argv[:2] == ["activepolicy", "run"], command
    page = (ROOT / "docs" / "getting_started.rst").read_text(encoding="utf-8")
    section = page.split("What the quick start prints\n", 1)[1]
    shown = _dedent(re.search(RST_BLOCK.format(lang="text", name="out"), section, re.M)["out"])
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONWARNINGS": ""}
    done = subprocess.run([sys.executable, "-m", "activepolicy", *argv[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr
    # The wall time apart, in seconds or (on a loaded machine) minutes and seconds.
    wall = re.compile(r"^(\w+: \d+ trials? in )(?:\d+ min )?[0-9.]+( s,)", re.M)
    assert wall.search(shown), shown
    assert wall.sub(r"\1T\2", done.stdout) == wall.sub(r"\1T\2", shown), done.stdout
