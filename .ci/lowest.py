"""Print pip constraints that pin every runtime dependency of pyproject.toml to its floor.

Used by .ci/run's second job, which installs the lowest declared versions and runs the tests,
so that the floors in pyproject.toml are proven rather than hoped for.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import tomllib

project = tomllib.loads(Path(sys.argv[1] if len(sys.argv) > 1 else "pyproject.toml")
                        .read_text(encoding="utf-8"))["project"]
for requirement in project["dependencies"]:
    spec, _, marker = requirement.partition(";")
    if marker.strip():
        continue  # for other Pythons (tomli before 3.11)
    match = re.fullmatch(r"\s*([A-Za-z0-9_.\-\[\]]+?)\s*>=\s*([0-9][0-9A-Za-z.]*)\s*(,.*)?", spec)
    if match is None:
        sys.exit(f"{requirement!r}: no '>=' floor to pin")
    name = re.sub(r"\[.*\]", "", match.group(1))
    print(f"{name}=={match.group(2)}")
