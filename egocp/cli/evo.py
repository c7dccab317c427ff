"""evo's spellings in ``egocp calibrate``: accepted where the meaning is egocp's, refused with a hint elsewhere.

An ``evo_ape`` user's fingers type evo's options. Where egocp does the same thing the option
is accepted under evo's name; where it does not, the refusal names egocp's option in one line;
an option unknown to both gets the nearest egocp spelling, never a bare "unrecognized
arguments":

=========================  ==========================================================
evo                        egocp calibrate
=========================  ==========================================================
``-a`` / ``--align``       ``--align se3``
``-as`` / ``-a -s``        ``--align sim3``
``--align_origin``         ``--align origin``
``--n_to_align N``         ``--n-to-align N``
``--t_max_diff S``         ``--max-diff S``
``--save_results F.zip``   ``--save_results F.zip``: egocp's own archive (summary JSON,
                           per-frame CSV, aligned estimate poses in TUM format)
``-v`` / ``--verbose``     accepted; egocp always prints its full summary
``-s`` alone               refused: no scale-only alignment (``--align sim3``)
``-r`` / ``--pose_relation``  refused: ``--score``, ``--w-rot``/``--w-trans``,
                           ``--region box``; ``--relation relative --delta N``
``-p`` / ``--plot``        ``--plot FILE.png`` (a file; a bare ``-p`` is refused)
=========================  ==========================================================

``-a`` and ``-s`` are both on/off flags here, so argparse reads evo's ``-as`` (and ``-sa``,
``-va``) as the flags one after another, exactly as evo's own parser does; ``-s`` then turns
an SE(3) alignment into Sim(3) after parsing (:func:`resolve_evo_spellings`).

Standard library only: the parser is built without importing numpy.
"""

from __future__ import annotations

import argparse
import difflib

__all__ = ["StoreConstOnce", "Refuse", "EvoParser", "resolve_evo_spellings", "unknown_message", "EVO_HINTS",
           "POSE_RELATION_HINT", "PLOT_HINT", "SCALE_HINT"]

#: Why ``-r`` is refused, and what egocp has instead.
POSE_RELATION_HINT = ("evo's pose relation is not an egocp option: egocp scores the whole pose (--score geodesic; "
                      "--w-rot 0 for evo's trans_part, --w-trans 0 for rot_part/angle_deg), --region box bounds "
                      "rotation and centre jointly, and evo_rpe's relative error is --relation relative --delta N")
#: Why a bare ``-p``/``--plot`` is refused.
PLOT_HINT = ("give the image file, e.g. --plot region.png: egocp draws the figure into a file (needs egocp[plot]); "
             "evo's -p opens a window")
#: Why ``-s`` alone is refused.
SCALE_HINT = ("egocp has no scale-only alignment (evo's --correct_scale alone): use --align sim3 (evo's -as) for "
              "scale with rotation and translation")

#: evo options egocp does not have, and what to use instead (the rest get the nearest egocp spelling).
EVO_HINTS = {
    "--save_plot": "egocp draws the figure into a file: --plot FILE.png (needs egocp[plot])",
    "--serialize_plot": "egocp draws the figure into a file: --plot FILE.png (needs egocp[plot])",
    "--plot_mode": "egocp's --plot draws the plane of the two axes along which the camera moved most",
    "-d": "evo_rpe's delta: --relation relative --delta N (frames; --delta-unit s for seconds)",
    "--delta_unit": "evo_rpe's delta unit: --delta-unit (with --relation relative --delta)",
    "-u": "evo_rpe's delta unit: --delta-unit (with --relation relative --delta)",
    "--t_offset": "egocp has no time offset option: shift the estimate's timestamps in its file",
    "--t_start": "egocp has no time window option: cut the files to the window first",
    "--t_end": "egocp has no time window option: cut the files to the window first",
    "--silent": "egocp prints its warnings on standard error and lists them in --json's \"warnings\"",
    "--no_warnings": "egocp prints its warnings on standard error and lists them in --json's \"warnings\"",
}

#: evo's subcommand words, which an ``evo_ape`` habit puts before the files.
_EVO_FORMATS = {"tum": "tum", "kitti": "kitti", "euroc": "euroc", "bag": None, "bag2": None}


class StoreConstOnce(argparse._StoreConstAction):
    """``store_const`` that shares :class:`egocp.cli.StoreOnce`'s record of given options: evo's
    ``-a`` (``--align se3``) and ``--align_origin`` (``--align origin``) with another alignment
    option is refused in one line, naming both."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = namespace.__dict__.setdefault("_given", {})
        if self.dest in seen:
            first = seen[self.dest]
            parser.error(f"argument {option_string} (evo's spelling of --{self.dest} {self.const}): given after "
                         f"{first[0]} {first[1]!r}; give one alignment")
        seen[self.dest] = (option_string, self.const)
        super().__call__(parser, namespace, values, option_string)


class Refuse(argparse.Action):
    """An evo option that egocp does not have: refused at parse time with ``help`` as the hint."""

    def __init__(self, option_strings, dest, hint: str, nargs="?", **kwargs):
        self.hint = hint
        super().__init__(option_strings, dest, nargs=nargs, default=None, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"argument {option_string}: {self.hint}")


def resolve_evo_spellings(args) -> None:
    """Turn evo's alignment flags into egocp's ``--align`` and refuse what has no egocp meaning (``ValueError``).

    ``-s`` (evo's ``--correct_scale``) adds scale to an SE(3) alignment (``-a``, a bare ``--align``
    or ``--align se3``: then ``sim3``); alone, with ``--align origin`` or ``--align none`` it is
    refused (:data:`SCALE_HINT`). A bare ``--plot``/``-p`` (no file) is refused
    (:data:`PLOT_HINT`). Changes ``args.align`` in place.
    """
    if getattr(args, "plot", None) == "":
        raise ValueError(f"--plot: {PLOT_HINT}")
    if getattr(args, "correct_scale", False):
        align = getattr(args, "align", None) or "none"
        if align == "se3":
            args.align = "sim3"
        elif align == "origin":
            raise ValueError("-s with --align origin: egocp has no origin alignment with scale: use --align sim3 "
                             "(evo's -as) for scale with rotation and translation")
        elif align != "sim3":
            raise ValueError(f"-s: {SCALE_HINT}")


def unknown_message(extras: list, parser: argparse.ArgumentParser) -> str:
    """One line for the arguments ``parser`` did not recognise: evo's option and egocp's instead
    (:data:`EVO_HINTS`), egocp's spelling of an option written with ``_``, the nearest option, or
    how egocp takes its files."""
    first, rest = extras[0], extras[1:]
    known = [s for a in parser._actions for s in a.option_strings]
    name = first.split("=", 1)[0]
    if name.startswith("-"):
        if name in EVO_HINTS:
            text = f"{name} is evo's option, not egocp's: {EVO_HINTS[name]}"
        elif name.replace("_", "-") in known:
            text = f"{name}: unknown option; egocp spells it {name.replace('_', '-')}"
        else:
            near = difflib.get_close_matches(name, [k for k in known if k.startswith("--")], n=1, cutoff=0.6)
            text = f"{name}: unknown option" + (f" (did you mean {near[0]}?)" if near else "")
    elif first in _EVO_FORMATS:
        fmt = _EVO_FORMATS[first]
        how = f" (--format {fmt} where detection needs it)" if fmt else " (egocp reads no ROS bags: export TUM files)"
        text = (f"{first}: egocp calibrate takes no format word and no positional files (evo_ape FORMAT GT EST): give "
                f"--cal-est EST --cal-gt GT{how}")
    else:
        text = f"{first}: unexpected argument (egocp calibrate takes its files as --cal-est FILE --cal-gt FILE)"
    more = f"; also not recognised: {' '.join(rest)}" if rest else ""
    return f"{text}{more}; see egocp calibrate --help"


class EvoParser(argparse.ArgumentParser):
    """The ``calibrate`` parser: arguments it does not recognise are refused with
    :func:`unknown_message`, not argparse's bare "unrecognized arguments"."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(unknown_message(extras, self))
        return namespace, extras
