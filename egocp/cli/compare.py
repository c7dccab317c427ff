"""``egocp compare``: saved ``egocp calibrate --json`` runs side by side (as evo's ``evo_res``).

The work is :mod:`egocp.calibrate.compare`, imported when the command runs.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["add_parser", "run", "labels"]


def labels(paths: list[str]) -> list[str]:
    """Column labels: each file's name without ``.json``, or its whole path where names repeat."""
    stems = [Path(p).name.removesuffix(".json") for p in paths]
    return stems if len(set(stems)) == len(stems) else list(paths)


def run(args) -> int:
    """Read every file (all checked before anything is printed), print the table; returns 0."""
    from egocp.calibrate.compare import comparability_notes, compare_table, read_summary, write_compare_csv
    from egocp.calibrate.steps import check_input_path

    if len(set(args.files)) != len(args.files):
        seen = [p for i, p in enumerate(args.files) if p in args.files[:i]]
        raise ValueError(f"{seen[0]}: given twice; give each run once")
    if args.csv is not None:
        if args.csv == "-":
            raise ValueError("--csv -: the table already goes to standard output; give a file name for the CSV")
        csv_path = Path(args.csv).resolve()
        clash = [p for p in args.files if Path(p).resolve() == csv_path]
        if clash:
            raise ValueError(f"--csv {args.csv}: is one of the runs to compare ({clash[0]}); writing the CSV "
                             "there would replace it; choose another file")
    summaries = {}
    for label, path in zip(labels(args.files), args.files):
        check_input_path(path, "")
        summaries[label] = read_summary(path)
    for line in compare_table(summaries):
        print(line)
    for note in comparability_notes(summaries):
        print(f"egocp compare: note: {note}", file=sys.stderr)
    if args.csv:
        try:
            write_compare_csv(args.csv, summaries)
        except OSError as exc:
            raise OSError(f"--csv {args.csv}: cannot write ({exc.strerror or exc})") from None
    return 0


def add_parser(sub) -> None:
    """Add ``compare`` to the ``egocp`` parser's subcommands."""
    c = sub.add_parser(
        "compare", help="tabulate saved egocp calibrate --json runs side by side",
        description="Read two or more summaries written by egocp calibrate --json and print them side by side: "
                    "score and weights, split, alignment, pairs, threshold, the region's bounds, test coverage and "
                    "the error statistics (one column per run). Each file's schema_version is checked first; "
                    "where the runs' thresholds are in different score units a note says so.")
    c.add_argument("files", nargs="+", metavar="RUN.json", help="summaries written by egocp calibrate --json")
    c.add_argument("--csv", metavar="FILE.csv",
                   help="also write the comparison as a CSV (one row per run); default: none")
