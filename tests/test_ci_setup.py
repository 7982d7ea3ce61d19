"""CI runs the README's set-up as written: its two commands, verbatim and in order, in a clone."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```sh\n(.*?)```", section, re.S)]


def test_ci_runs_the_readme_setup_commands_verbatim_in_order_in_a_fresh_clone():
    commands = _setup_commands()
    assert len(commands) == 2 and commands[0].startswith("pip install .")
    assert commands[1].endswith("python -m pytest")
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    lines = [line.strip() for line in script.splitlines()]
    where = [lines.index(command) for command in commands]  # ValueError if one is missing
    assert where == sorted(where)
    clone = next(i for i, line in enumerate(lines) if line.startswith("git clone"))
    venv = next(i for i, line in enumerate(lines) if line.startswith("python3 -m venv"))
    assert clone < where[0] and venv < where[0]
    # The suite runs once, as the README's command, not a second time after it.
    assert sum(line == "python -m pytest" for line in lines) == 0


def test_ci_builds_the_docs_in_the_clones_environment_not_the_system_interpreter():
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    lines = [line.strip() for line in script.splitlines()]
    activate = lines.index('. "$work/venv/bin/activate"')
    into_clone = lines.index('cd "$work/clone"')
    leave = lines.index("deactivate")
    for step in ("pip install --quiet -e '.[docs]'",
                 "python -m sphinx -W --keep-going -q -b html docs docs/_build/html"):
        # ValueError if the step is missing; once, inside the clone's venv and the clone.
        assert lines.count(step) == 1, step
        assert activate < into_clone < lines.index(step) < leave, step
