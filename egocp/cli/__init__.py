"""Command line: ``egocp calibrate`` (a user's own estimator), ``synth``, ``weights``, ``reproduce``.

The entry point sits above the library and the study: each subcommand is a module here that
defines its options (argparse only) and a ``run(args)`` that imports what the command
computes with when it runs. ``egocp calibrate --help`` therefore costs about an import of
numpy, and ``egocp calibrate`` never imports the study, torch or pandas.

Exit codes: 0 success; 1 an operating-system error (a path that cannot be read or written:
the one-line message names it); 2 a usage error (a bad option value, a malformed or missing
input file; the message names the option or the file and line); a missing optional
dependency is a usage error whose message names the extra to install.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from egocp import __version__

__all__ = ["main", "build_parser", "COMMANDS", "HelpFormatter", "DESCRIPTION"]

#: ``egocp --help``'s description (plain text: argparse prints it as it is).
DESCRIPTION = ("egocp: conformal prediction regions for camera poses on SE(3). Give it an estimator's poses and "
               "the ground truth; it returns a region with a finite-sample coverage guarantee.")

#: The subcommands in ``--help`` order, each a module of this package with ``add_parser(sub)``
#: and ``run(args) -> int``.
COMMANDS = ("calibrate", "synth", "weights", "reproduce")


class HelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: ...)`` to an option's help where it has a default and the text does not say it.

    Options without a default (None) or on/off flags say in their own words what happens
    when they are left out.
    """

    def _get_help_string(self, action):
        text = action.help or ""
        said = "%(default)" in text or "(default" in text or "default:" in text
        if (said or action.default is None
                or action.default is argparse.SUPPRESS or isinstance(action.default, bool)
                or not action.option_strings):
            return text
        return f"{text} (default: %(default)s)"


def _parsers(p: argparse.ArgumentParser):
    """``p`` and every parser below it (subcommands, and theirs)."""
    yield p
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                yield from _parsers(child)


def build_parser() -> argparse.ArgumentParser:
    """The ``egocp`` parser with every subcommand (building it imports argparse only)."""
    p = argparse.ArgumentParser(prog="egocp", description=DESCRIPTION, formatter_class=HelpFormatter)
    p.add_argument("--version", action="version", version=f"egocp {__version__}", help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, title="commands")
    for name in COMMANDS:
        importlib.import_module(f"egocp.cli.{name}").add_parser(sub)
    for parser in _parsers(p):  # one help style everywhere
        parser.formatter_class = HelpFormatter
    return p


def _os_message(exc: OSError) -> str:
    """One line naming the path of an operating-system error."""
    path = exc.filename2 if exc.filename2 is not None else exc.filename
    if path is not None:
        return f"{path}: {exc.strerror or exc}"
    return str(exc)


def main(argv=None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand, return its exit status."""
    args = build_parser().parse_args(argv)
    try:
        return importlib.import_module(f"egocp.cli.{args.command}").run(args)
    except ValueError as exc:
        print(f"egocp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:      # a missing extra: the message names it
        print(f"egocp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"egocp {args.command}: error: {_os_message(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
