"""Print pip constraints that pin every dependency declared in pyproject.toml to its lower bound.

Used by .ci/run for the lowest-versions job: `pip install -c <(python .ci/lowest_constraints.py)`.
Every requirement must carry a `>=` bound (a requirement without one is an error here, so a new
dependency cannot slip in unbounded). Transitive dependencies are left to pip.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

# name[extras] >= version [, more specifiers] [; environment marker]
_REQ = re.compile(r"^\s*([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*>=\s*([0-9][0-9A-Za-z.]*)\s*(,[^;]*)?(;.*)?$")


def lowest(pyproject: Path, extras: list[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    pins = {}
    for req in reqs:
        m = _REQ.match(req)
        if m is None:
            raise SystemExit(f"{pyproject}: requirement {req!r} has no '>=' lower bound")
        marker = f"; {m.group(5)[1:].strip()}" if m.group(5) else ""
        pins[m.group(1).lower()] = f"{m.group(1)}=={m.group(3)}{marker}"
    return sorted(pins.values())


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    extras = sys.argv[1].split(",") if len(sys.argv) > 1 else []
    print("\n".join(lowest(root / "pyproject.toml", extras)))
