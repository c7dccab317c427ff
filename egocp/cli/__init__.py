"""Command line: ``egocp calibrate`` (a user's own estimator), ``forecast`` (a lone trajectory),
``synth``, ``weights``, ``reproduce``.

The entry point sits above the library and the study: each subcommand is a module here that
defines its options (argparse only) and a ``run(args)`` that imports what the command
computes with when it runs. ``egocp calibrate --help`` therefore costs about an import of
numpy, and ``egocp calibrate`` never imports the study, torch or pandas.

Exit codes: 0 success; 1 an operating-system error (a path that cannot be read or written:
the one-line message names it); 2 a usage error (a bad option value, a malformed or missing
input file; the message names the option or the file and line); a missing optional
dependency is a usage error whose message names the extra to install.

An option that takes values may be given once: a second ``--columns`` would otherwise
silently replace the first, so every value-taking option refuses a repeat, naming it
(:class:`StoreOnce`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading

from egocp import __version__

__all__ = ["main", "build_parser", "COMMANDS", "HelpFormatter", "DESCRIPTION", "StoreOnce", "terminate_as_exit"]

#: ``egocp --help``'s description (plain text: argparse prints it as it is).
DESCRIPTION = ("egocp: conformal prediction regions for camera poses on SE(3). Give it an estimator's poses and "
               "the ground truth; it returns a region with a finite-sample coverage guarantee.")

#: The subcommands in ``--help`` order, each a module of this package with ``add_parser(sub)``
#: and ``run(args) -> int``.
COMMANDS = ("calibrate", "forecast", "compare", "synth", "weights", "reproduce")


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


class StoreOnce(argparse._StoreAction):
    """``store``, but a second occurrence of the option is a usage error naming it.

    argparse keeps the last of repeated values silently (``--columns A --columns B`` reads
    with ``B``); a command line that names one option twice is almost always a mistake
    (two roles meant for two options, such as ``--columns`` and ``--gt-columns``).
    """

    def __call__(self, parser, namespace, values, option_string=None):
        seen = namespace.__dict__.setdefault("_given", {})
        if self.dest in seen:
            first = seen[self.dest]
            parser.error(f"argument {option_string}: given twice ({first[0]} {first[1]!r}, then {option_string} "
                         f"{values!r}); give it once")
        seen[self.dest] = (option_string, values)
        super().__call__(parser, namespace, values, option_string)


class Terminated(SystemExit):
    """SIGTERM or SIGHUP received: exits with status 128 + the signal's number (143, 129) after
    the cleanup that an exception runs."""

    def __init__(self, signum: int):
        super().__init__(128 + signum)
        self.signum = signum


#: The signals that end a command the way an exception does (Ctrl-C is KeyboardInterrupt already).
TERMINATING_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def terminate_as_exit():
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated` instead of killing the
    process at once.

    Python's default handling of these signals ends the process without unwinding, so a
    temporary file that an atomic write had open stays behind; as an exception, every ``except
    BaseException``/``finally`` cleanup runs first (:mod:`egocp._io` removes its temporary
    files). Outside the main thread (where signal handlers cannot be set) the block runs as it is.
    Nested use is harmless.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated(signum)

    previous = {s: signal.signal(s, handler) for s in TERMINATING_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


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
    for parser in _parsers(p):  # one help style everywhere; a value-taking option at most once
        parser.formatter_class = HelpFormatter
        for action in parser._actions:
            if type(action) is argparse._StoreAction and action.option_strings:
                action.__class__ = StoreOnce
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
    vars(args).pop("_given", None)
    try:
        with terminate_as_exit():
            return importlib.import_module(f"egocp.cli.{args.command}").run(args)
    except KeyboardInterrupt:
        print(f"egocp {args.command}: interrupted (Ctrl-C); files it was writing were not replaced", file=sys.stderr)
        return 130
    except Terminated as exc:
        name = signal.Signals(exc.signum).name
        print(f"egocp {args.command}: stopped by {name}; files it was writing were not replaced", file=sys.stderr)
        return int(exc.code)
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
