"""Read the README and docs/ by section, as the tests that check their examples and numbers do."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def section(path: Path, heading: str) -> str:
    """The text of ``path`` from the line ``heading`` to the next heading of its level or above.

    Parameters
    ----------
    path : Path
        A Markdown file (``README``, ``DOCS / "calibrate.md"``, ...).
    heading : str
        The heading line itself, e.g. ``"## Pairing and its tolerance"``.

    Returns
    -------
    str
        The heading and its body; lines inside fenced code blocks never end it (a ``# comment``
        in a shell block is not a heading).
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    assert heading in lines, f"{path.name} has no heading {heading!r}"
    start = lines.index(heading)
    level = len(heading) - len(heading.lstrip("#"))
    fenced = False
    for end in range(start + 1, len(lines)):
        if lines[end].startswith("```"):
            fenced = not fenced
        elif not fenced and re.match(rf"#{{1,{level}}} ", lines[end]):
            return "\n".join(lines[start:end]) + "\n"
    return "\n".join(lines[start:]) + "\n"


def python_blocks(text: str) -> list[str]:
    """The ```python fenced blocks of ``text``, in order."""
    return re.findall(r"```python\n(.*?)```", text, re.S)


def fenced_blocks(text: str) -> list[str]:
    """Every fenced block of ``text`` (any language or none), in order."""
    return re.findall(r"```[a-z]*\n(.*?)```", text, re.S)
