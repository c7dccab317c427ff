"""Between an options record's fields and a subcommand's flags, both ways.

A subcommand keeps one table, field name -> flag (``{"cal_fraction": "--cal-fraction",
"read.fmt": "--format"}``; ``read.<name>``: a field of the record's
:class:`~egocp.calibrate.ReadOptions`). :func:`field_values` reads each field from its flag's
parsed value; :func:`flag_message` turns the fields a library error names back into the flags,
so that ``egocp calibrate`` and ``egocp forecast`` refuse a value in their user's words.

>>> flag_message("cal_fraction 0.9 with segments 3", {"cal_fraction": "--cal-fraction", "segments": "--segments"})
'--cal-fraction 0.9 with --segments 3'

Standard library only (the parser is built from this module).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping

__all__ = ["flag_message", "field_values", "dest"]

# where a plain one-word field name is a name, not prose: at the start, or after ", ", " and ", " with "
_NAME_SLOT = re.compile(r"(?:^|, | and | with )$")


@functools.lru_cache(maxsize=None)
def _field_pattern(names: tuple[str, ...]) -> re.Pattern:
    """A field's name as a whole word (not part of a path, a flag or a longer name)."""
    return re.compile(r"(?<![\w./-])(" + "|".join(sorted(map(re.escape, names), key=len, reverse=True))
                      + r")(?![\w/-]|\.\w)")


def flag_message(message: str, flags: Mapping[str, str]) -> str:
    """A library message with the fields it names shown as their flags.

    A field is named at the start of the message, after ``", "``, ``" and "`` or ``" with "``,
    or anywhere where its name holds ``_`` or ``.`` (the library's messages write them so);
    elsewhere a one-word name is prose and stays.

    Parameters
    ----------
    message : str
        The library's message (a ``ValueError``'s text).
    flags : mapping of str to str
        Field name -> flag (``"read.fmt"`` -> ``"--format"``).

    >>> flag_message("split: the time split is not random; see read.fmt", {"split": "--split", "read.fmt": "--format"})
    '--split: the time split is not random; see --format'
    """
    def flag(m: re.Match) -> str:
        name = m.group(1)
        if "_" in name or "." in name or _NAME_SLOT.search(message[:m.start()]):
            return flags[name]
        return name

    return _field_pattern(tuple(flags)).sub(flag, message)


def dest(flag: str) -> str:
    """The argparse attribute of a flag (``--n-to-align`` -> ``n_to_align``)."""
    return flag[2:].replace("-", "_")


def field_values(args, flags: Mapping[str, str]) -> tuple[dict, dict]:
    """The fields that parsed arguments give: ``(top, read)``, the record's own fields and its
    ``read.<name>`` fields (without the prefix), each from its ``--`` flag's value; a flag not
    given (None) is left out, so the field keeps its default. Positional arguments (a flag
    without ``--``) are the caller's to read."""
    top, read = {}, {}
    for name, flag in flags.items():
        if not flag.startswith("--"):
            continue
        value = getattr(args, dest(flag))
        if value is not None:
            (read if name.startswith("read.") else top)[name.removeprefix("read.")] = value
    return top, read
