"""What :func:`~egocp.calibrate.run.run_calibrate` is asked to do: one frozen record, checked once.

:class:`CalibrateOptions` holds the files, the score, the split and the alignment;
:class:`ReadOptions`, its field ``read``, how the files are read. Both check their values
when made, raising ``ValueError`` that names the field (``alpha: must be in the open interval
(0, 1), got 2.0``; a field of ``read`` as ``read.fmt``), so that a bad value is refused before
any file is read. Checks that need the data (a split that would leave a set empty, an
alignment that cannot be fitted) come later, from the steps, naming the same fields.

A field is named in a message at its start, after ``", "``, ``" and "`` or ``" with "``, or
anywhere where its name holds ``_`` or ``.``: ``egocp calibrate`` finds the names there and
shows its flags instead (``--alpha``, ``--format``).

>>> CalibrateOptions(cal_est="est.txt", cal_gt="gt.txt", alpha=0.05).split is None
True
>>> CalibrateOptions(cal_est="est.txt", cal_gt="gt.txt", alpha=2.0)
Traceback (most recent call last):
...
ValueError: alpha: must be in the open interval (0, 1), got 2.0

numpy only.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields

from egocp.difficulty.causal import DEFAULT_WINDOW_S, DIFFICULTY_KINDS

__all__ = ["CalibrateOptions", "ReadOptions", "FIELDS", "REGIONS"]

_TIME_UNITS = ("s", "ms", "us", "ns")

#: The regions ``run_calibrate`` reports: ``ball`` (the score's ball alone) or ``box`` (also the
#: joint rotation and centre bounds of :class:`egocp.BoxCP`, beside the ball).
REGIONS = ("ball", "box")


def _formats() -> tuple:
    from egocp.data.formats import FORMATS

    return FORMATS


def _choice(name: str, value, choices) -> None:
    if value not in choices:
        raise ValueError(f"{name}: expected one of {', '.join(map(str, choices))}, got {value!r}")


def _real(name: str, value, minimum: float = 0.0) -> float:
    """``value`` as a float where it is a finite real number >= ``minimum`` (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise ValueError(f"{name}: must be a finite number >= {minimum:g}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < minimum:
        raise ValueError(f"{name}: must be a finite number >= {minimum:g}, got {value!r}")
    return v


def _integer(name: str, value, minimum: int, what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) and not hasattr(value, "__index__"):
        raise ValueError(f"{name}: must be {what}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name}: must be {what}, got {value!r}")


def _path(name: str, value, required: bool) -> None:
    if value is None:
        if required:
            raise ValueError(f"{name}: required (the path of a trajectory file)")
        return
    if not isinstance(value, (str, os.PathLike)):
        raise ValueError(f"{name}: expected a file path (str or Path), got {type(value).__name__}")


def _check_alpha(alpha) -> None:
    if isinstance(alpha, bool) or not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and 0.0 < alpha < 1.0):
        raise ValueError(f"alpha: must be in the open interval (0, 1), got {alpha!r}")


def _check_weights(w_rot, w_trans) -> None:
    """``w_rot`` a finite number >= 0 or ``"balanced"``, ``w_trans`` a finite number >= 0, not both 0
    (nor ``w_trans`` 0 under a balanced ``w_rot``, which balances against it)."""
    if not (isinstance(w_rot, str) and w_rot == "balanced"):
        if isinstance(w_rot, str):
            raise ValueError(f"w_rot: must be a finite number >= 0 or 'balanced', got {w_rot!r}")
        _real("w_rot", w_rot)
    w_trans = _real("w_trans", w_trans)
    if w_rot == "balanced" and w_trans == 0:
        raise ValueError("w_rot balanced: balances rotation against w_trans, which is 0; give w_trans > 0")
    if w_rot != "balanced" and float(w_rot) == 0 and w_trans == 0:
        raise ValueError("w_rot and w_trans: both are 0, so every score would be 0; give at least one > 0")


def _check_split_fields(cal_fraction, seed, segments) -> None:
    """The split's share in (0, 1), seed >= 0 and blocks >= 2 (whichever split runs)."""
    if isinstance(cal_fraction, bool) or not (isinstance(cal_fraction, (int, float)) and 0.0 < cal_fraction < 1.0):
        raise ValueError(f"cal_fraction: must be in the open interval (0, 1), got {cal_fraction!r}")
    _integer("seed", seed, 0, "a non-negative integer")
    _integer("segments", segments, 2, "an integer >= 2 (blocks of the sequence split)")


def _check_adaptive(adaptive, fit_fraction, items: str) -> None:
    """``adaptive`` one of :data:`~egocp.calibrate.adaptive.ADAPTIVE_CHOICES`, ``fit_fraction`` only
    with one and in (0, 1), and scikit-learn there for ``model``; ``items``: what is calibrated
    (``"pairs"``, ``"forecasts"``), for the messages."""
    from egocp.calibrate.adaptive import ADAPTIVE_CHOICES

    _choice("adaptive", adaptive, ADAPTIVE_CHOICES)
    if fit_fraction is not None:
        if adaptive == "none":
            raise ValueError(f"fit_fraction: only with adaptive speed, model or mondrian (the share of the "
                             f"calibration {items} that fits the adaptive region)")
        from egocp.difficulty.adaptive import _fraction

        _fraction(fit_fraction)
    if adaptive == "model":
        from egocp._extras import require

        require("sklearn", "learn", "--adaptive model")


@dataclass(frozen=True)
class ReadOptions:
    """How the input files are read: format, CSV columns and time unit of each role.

    Parameters
    ----------
    fmt : str
        One of :data:`~egocp.data.formats.FORMATS` for the estimate files (``auto``:
        detected per file), and for the ground-truth files unless ``gt_format`` is given.
    columns : str or mapping, optional
        The ``csv`` format's column mapping (``"t=time,x=px,..."``,
        :func:`~egocp.data.formats.parse_columns`), for every file read as ``csv``.
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column of ``csv`` and ``tum`` files (default seconds).
    gt_format, gt_columns, gt_time_unit : optional
        The ground truth's format, columns and time unit where they differ from ``fmt``,
        ``columns`` and ``time_unit`` (None: the estimate's). ``gt_columns`` without a
        ground-truth file reads the ground truth from the estimate's CSV (one file holding
        both, each row a pair).
    graph_uid : str, optional
        The world frame to keep from an Aria MPS file whose rows carry several.
    fps : float, optional
        Frame rate (> 0) of a file without times (KITTI, a CSV without a ``t`` column): its
        times become ``row / fps`` seconds, so that the motion statistics and a causal
        difficulty are per second. Refused where both files carry times.

    Raises
    ------
    ValueError
        Naming the field (``read.fmt``, ``read.columns``, ...): an unknown format or unit,
        or an option the formats read cannot use (columns for a TUM file).
    """

    fmt: str = "auto"
    columns: object = None
    time_unit: str | None = None
    gt_format: str | None = None
    gt_columns: object = None
    gt_time_unit: str | None = None
    graph_uid: str | None = None
    fps: float | None = None

    def __post_init__(self):
        formats = _formats()
        if self.fps is not None and (isinstance(self.fps, bool) or not isinstance(self.fps, (int, float))
                                     or not math.isfinite(self.fps) or self.fps <= 0):
            raise ValueError(f"read.fps: must be a finite number of frames per second > 0, got {self.fps!r}")
        _choice("read.fmt", self.fmt, formats)
        if self.gt_format is not None:
            _choice("read.gt_format", self.gt_format, formats)
        for name, unit in (("read.time_unit", self.time_unit), ("read.gt_time_unit", self.gt_time_unit)):
            if unit is not None:
                _choice(name, unit, _TIME_UNITS)
        gt_fmt = self.fmt if self.gt_format is None else self.gt_format
        used = {self.fmt, gt_fmt}
        if self.gt_columns is not None and gt_fmt not in ("auto", "csv"):
            raise ValueError(f"read.gt_columns: only for ground-truth files read as csv (here {gt_fmt})")
        if self.columns is not None and not used & {"auto", "csv"}:
            raise ValueError(f"read.columns: only for files read as csv (read.fmt or read.gt_format csv or auto; "
                             f"here {' and '.join(sorted(used))})")
        for name, unit in (("read.time_unit", self.time_unit), ("read.gt_time_unit", self.gt_time_unit)):
            if unit is not None and not used & {"auto", "csv", "tum"}:
                raise ValueError(f"{name}: only for csv or tum files (here {' and '.join(sorted(used))}: they fix "
                                 "their own time unit)")
        if self.graph_uid is not None and not used & {"auto", "aria"}:
            raise ValueError("read.graph_uid: only for Aria MPS files (read.fmt aria or auto)")
        for name, cols in (("read.columns", self.columns), ("read.gt_columns", self.gt_columns)):
            if cols is not None:
                _check_columns(name, cols)

    def for_role(self, gt: bool) -> tuple[str, object, str | None]:
        """``(format, columns, time_unit)`` of the ground truth (``gt``) or the estimate."""
        if not gt:
            return self.fmt, self.columns, self.time_unit
        return (self.fmt if self.gt_format is None else self.gt_format,
                self.columns if self.gt_columns is None else self.gt_columns,
                self.time_unit if self.gt_time_unit is None else self.gt_time_unit)


def _check_columns(name: str, columns) -> None:
    """Refuse a malformed column mapping before any file is read, naming the field."""
    from egocp.data.formats import parse_columns

    try:
        parse_columns(columns)
    except ValueError as exc:
        raise ValueError(f"{name}: {str(exc).removeprefix('columns: ')}") from None


@dataclass(frozen=True)
class CalibrateOptions:
    """One calibration: the files, the score, the split and the alignment.

    Only ``cal_est`` is required (and ``cal_gt``, unless ``read.gt_columns`` reads the ground
    truth from the ``cal_est`` CSV); every other field has the default of ``egocp calibrate``.

    Parameters
    ----------
    cal_est, cal_gt : str or Path
        Estimate and ground-truth files (calibration; also the test set where ``test_est``
        is None and ``split`` is not ``"none"``).
    test_est, test_gt : str or Path, optional
        Separate test files (then ``split`` must be None). ``test_gt`` None with ``test_est``
        given: the test ground truth is read from ``test_est`` with ``read.gt_columns``.
    kind : {"geodesic", "chordal", "vector"}
        The non-conformity score (:func:`egocp.geometry.score`).
    alpha : float
        Miscoverage level in (0, 1); the target coverage is ``1 - alpha``.
    w_rot : float or "balanced"
        Rotation weight (>= 0, per rad^2 for ``geodesic``); ``"balanced"`` fits ``w_rot = w_trans
        * l^2`` on the calibration pairs only, after the alignment
        (:func:`egocp.pose_cp.balanced_weight`).
    w_trans : float
        Translation weight (>= 0, per squared file unit).
    max_diff : float
        Pairing tolerance in seconds (timed formats, >= 0): nearest time, each ground-truth
        pose at most once (evo's rule; evo's default is 0.01 s, this one 0.02 s as the TUM
        benchmark's ``associate.py``).
    split : {"random", "time", "sequence", "none"} or None
        How the one pair of files is split where no test files are given (None: ``"random"``);
        see :func:`~egocp.calibrate.steps.split_pairs`.
    cal_fraction : float
        Share of the pairs (``random``, ``time``) or blocks (``sequence``) that calibrates, in
        (0, 1).
    seed : int
        Seed of the ``random`` and ``sequence`` splits (>= 0).
    segments : int
        Blocks of the ``sequence`` split (>= 2).
    alignment : {"none", "origin", "se3", "sim3"}
        Fitted on the calibration pairs only (:func:`~egocp.calibrate.steps.align_estimates`).
    n_to_align : int, optional
        Fit the alignment on the first ``n_to_align`` calibration pairs in time only.
    groups : str, optional
        The column of the estimate CSV naming each pair's group (any values: 7-Scenes'
        ``seq``); with it the default split is ``"group"``, which holds out whole groups.
    relation : {"absolute", "relative"}
        Score each pair's poses, or the relative motion over ``delta`` (evo's relative pose
        error, :mod:`egocp.calibrate.relative`).
    delta : int or float, optional
        The span of a relative pair: frames (an integer >= 1, default 1) or seconds (> 0).
    delta_unit : {"f", "s"}, optional
        ``delta`` in frames (the default) or seconds.
    region : {"ball", "box"}
        ``ball``: the score's ball (threshold, its extents, its coverage). ``box``: also
        "rotation <= X deg and centre <= Y units, jointly" from :class:`egocp.BoxCP`,
        calibrated on the same (aligned) calibration pairs and reported beside the ball.
    difficulty : {"angular", "linear"}
        The causal difficulty the conditional coverage is reported by: the estimate's own
        mean angular (rad/s) or linear (length unit/s) speed over the ``difficulty_window``
        before each frame (:class:`egocp.difficulty.causal.CausalSpeed`), from the estimate
        file's poses and timestamps, never the ground truth.
    difficulty_window : float
        Its window in seconds (> 0; default
        :data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, 0.1 s); in frames for a file without
        times (KITTI, a CSV without ``t``, one file holding both), whose speed is per frame.
    read : ReadOptions
        How the files are read.
    adaptive : {"none", "speed", "model", "mondrian"}
        An adaptive region beside the standard one (:mod:`egocp.calibrate.adaptive`):
        normalized CP with sigma affine in the causal ``difficulty`` (``speed``), sigma from a
        ridge regression of the log score on causal kinematic features (``model``, needs
        scikit-learn: ``egocp[learn]``), or Mondrian CP on quartile bins of the causal
        ``difficulty`` (``mondrian``); ``none``: the standard region only.
    fit_fraction : float, optional
        With ``adaptive``: the share in (0, 1) of the calibration pairs, the first in time,
        that fits the difficulty object (None: 0.5); the rest calibrates.

    Raises
    ------
    ValueError
        Naming the field (``alpha``, ``w_rot and w_trans``, ``read.gt_columns``, ...): a value
        out of range, an unknown choice, or fields that contradict each other.
    """

    cal_est: object
    cal_gt: object = None
    test_est: object = None
    test_gt: object = None
    kind: str = "geodesic"
    alpha: float = 0.1
    w_rot: object = 1.0
    w_trans: float = 1.0
    max_diff: float = 0.02
    split: str | None = None
    cal_fraction: float = 0.5
    seed: int = 0
    segments: int = 10
    alignment: str = "none"
    n_to_align: int | None = None
    groups: str | None = None
    relation: str = "absolute"
    delta: float | None = None
    delta_unit: str | None = None
    region: str = "ball"
    read: ReadOptions = field(default_factory=ReadOptions)
    difficulty: str = "angular"
    difficulty_window: float = DEFAULT_WINDOW_S
    adaptive: str = "none"
    fit_fraction: float | None = None

    def __post_init__(self):
        from egocp.calibrate.steps import ALIGN_METHODS, SPLITS
        from egocp.geometry import SCORE_KINDS

        if not isinstance(self.read, ReadOptions):
            raise ValueError(f"read: expected a ReadOptions, got {type(self.read).__name__}")
        one_file = self.read.gt_columns is not None
        for name in ("cal_est", "cal_gt", "test_est", "test_gt"):
            _path(name, getattr(self, name), name == "cal_est")
        if self.cal_gt is None and not one_file:
            raise ValueError("cal_gt: required, unless read.gt_columns names the ground-truth columns of the "
                             "cal_est CSV (one file holding both)")
        if self.test_gt is not None and self.test_est is None:
            raise ValueError("test_est and test_gt: give both or neither")
        if self.test_est is not None and self.test_gt is None and not one_file:
            raise ValueError("test_est and test_gt: give both or neither (or read.gt_columns where the test_est "
                             "CSV holds the ground truth too)")
        _choice("kind", self.kind, SCORE_KINDS)
        _check_alpha(self.alpha)
        _check_weights(self.w_rot, self.w_trans)
        if isinstance(self.max_diff, bool) or not isinstance(self.max_diff, (int, float)) or not self.max_diff >= 0:
            raise ValueError(f"max_diff: must be >= 0 seconds, got {self.max_diff!r}")
        if self.split is not None:
            _choice("split", self.split, SPLITS)
            if self.test_est is not None:
                raise ValueError(f"split {self.split!r} with test_est: the test files define the split; give "
                                 "split None")
        _check_split_fields(self.cal_fraction, self.seed, self.segments)
        _choice("alignment", self.alignment, ALIGN_METHODS)
        if self.n_to_align is not None:
            if self.alignment == "none":
                raise ValueError("n_to_align: only with alignment origin, se3 or sim3")
            _integer("n_to_align", self.n_to_align, 1, "a positive number of pairs")
        _choice("difficulty", self.difficulty, DIFFICULTY_KINDS)
        w = self.difficulty_window
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w > 0):
            raise ValueError(f"difficulty_window: must be a number of seconds > 0 (frames for a file without "
                             f"times), got {w!r}")
        _check_adaptive(self.adaptive, self.fit_fraction, "pairs")
        _choice("region", self.region, REGIONS)
        if self.read.fps is not None:
            timed = ("tum", "euroc", "aria")
            if self.read.for_role(False)[0] in timed and self.read.for_role(True)[0] in timed:
                raise ValueError(fps_timed_message())
        self._check_groups()
        self._check_relation()

    @property
    def split_method(self) -> str:
        """The split that runs on one pair of files: ``split``, else ``group`` with ``groups``,
        else ``random``."""
        return self.split or ("group" if self.groups is not None else "random")

    def _check_groups(self) -> None:
        if self.split == "group" and self.groups is None:
            raise ValueError("split group: needs a group column, given with groups (the CSV column naming each "
                             "pair's group)")
        if self.groups is None:
            return
        if not isinstance(self.groups, str) or not self.groups.strip():
            raise ValueError(f"groups: expected the name of a CSV column, got {self.groups!r}")
        if self.test_est is not None:
            raise ValueError("groups: not with test_est (the test files define the split)")
        if self.split is not None and self.split != "group":
            raise ValueError(f"groups with split {self.split}: the groups are for split group (whole groups held "
                             "out); give split group or leave split out")
        if self.read.fmt not in ("auto", "csv"):
            raise ValueError(f"groups: only for csv input (a column of the estimate CSV), not read.fmt {self.read.fmt}")

    def _check_relation(self) -> None:
        from egocp.calibrate.relative import DELTA_UNITS, RELATIONS

        _choice("relation", self.relation, RELATIONS)
        if self.delta_unit is not None:
            _choice("delta_unit", self.delta_unit, DELTA_UNITS)
        if self.relation == "absolute":
            for name in ("delta", "delta_unit"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name}: only with relation relative (the motion over delta is scored)")
            return
        if self.delta is None:
            return
        if (self.delta_unit or "f") == "f":
            _integer("delta", self.delta, 1, "a whole number of frames >= 1 (or give delta_unit s for seconds)")
        elif _real("delta", self.delta) <= 0:
            raise ValueError(f"delta: must be > 0 seconds, got {self.delta!r}")


def fps_timed_message() -> str:
    """The refusal of ``read.fps`` where both files carry their own times."""
    return ("read.fps: only for files without times (KITTI, a CSV without a t column); here both files carry "
            "times, which the pairing uses")


#: Every field a message may name: those of :class:`CalibrateOptions`, and ``read.<name>``
#: for those of :class:`ReadOptions`.
FIELDS = tuple(f.name for f in fields(CalibrateOptions) if f.name != "read") + tuple(
    f"read.{f.name}" for f in fields(ReadOptions))
