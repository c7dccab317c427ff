"""Conditional coverage in ``egocp calibrate``: the test coverage per quartile of a causal difficulty.

A region that covers 90 % of the test frames on average can cover 70 % of the fastest quarter.
Every run therefore stratifies its frames by a difficulty known before the outcome, the
estimate's own recent speed (:class:`egocp.difficulty.causal.CausalSpeed`), computed from the
estimate file's poses and timestamps as read (before pairing and alignment: an SE(3)
alignment leaves the speed unchanged, a Sim(3) one scales a linear speed, which leaves its
quartiles in place), never from the ground truth. The quartile edges come from the
calibration pairs alone (:func:`egocp.conformal.strata.calibration_edges`), so the strata of
the test frames are fixed before any test outcome is seen; each quartile's test coverage has
a circular block-bootstrap interval in time (:func:`egocp.conformal.strata.conditional_coverage`).

The reports are kept per region (:data:`STANDARD` first), so that another region calibrated
on the same pairs (an adaptive one) is reported beside it in one table
(:func:`conditional_lines`) with the same edges and the same bootstrap block.

Files without times (KITTI, a CSV without a ``t`` column, one CSV holding both estimate and
ground truth, each row a pair) are timed by their row index, EPIC-Fields by frame number: the
speed is then per frame and the window a number of frames (:func:`difficulty_clock`).

numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.difficulty.causal import CausalSpeed

__all__ = ["STANDARD", "N_STRATA", "CLOCKS", "difficulty_clock", "causal_difficulty", "difficulty_definition",
           "difficulty_edges", "strata_of", "conditional_reports", "under_coverage_note", "conditional_json", "conditional_lines"]

#: The region name of plain split CP in :attr:`CalibrationResult.conditional_coverage`.
STANDARD = "standard"

#: Strata of the report: quartiles of the calibration pairs' difficulty.
N_STRATA = 4

#: What a file's times are, for the difficulty: seconds, or a position (per-frame units).
CLOCKS = {"seconds": "the estimate's timestamps (seconds)",
          "row index": "the estimate's row index (the file carries no times): per-frame units, window in frames",
          "frame number": "the estimate's frame numbers (EPIC-Fields): per-frame units, window in frames"}


def difficulty_clock(fmt: str, columns=None, one_file: bool = False) -> str:
    """What an estimate file's times are, for its causal difficulty (a key of :data:`CLOCKS`).

    Parameters
    ----------
    fmt : str
        The format the estimate was read as.
    columns : str or mapping, optional
        Its ``csv`` columns (a CSV without ``t`` is timed by row).
    one_file : bool
        One file holding estimate and ground truth (each row a pair): timed by row.
    """
    from egocp.calibrate.steps import is_timed

    if fmt == "epic":
        return "frame number"
    if one_file or not is_timed(fmt, columns):
        return "row index"
    return "seconds"


def causal_difficulty(times, poses, pair_times, speed: CausalSpeed, clock: str) -> np.ndarray:
    """The causal difficulty (N,) of each pair, from the whole estimate trajectory as read.

    Parameters
    ----------
    times : array_like, shape (M,)
        The estimate file's timestamps (all of its poses, paired or not).
    poses : Poses, length M
        The estimate file's poses, as read (not aligned).
    pair_times : array_like, shape (N,)
        Each pair's estimate timestamp (:attr:`PosePairs.timestamps`); for a ``row index``
        clock the pairs are the file's rows in order (index pairing), so the row index is used.
    speed : CausalSpeed
    clock : str
        :func:`difficulty_clock`.

    Returns
    -------
    numpy.ndarray, shape (N,)
        NaN where undefined (no earlier pose): counted in the reports, never dropped.
    """
    if clock == "row index":
        if len(pair_times) != len(poses):
            raise ValueError(f"pair_times: {len(pair_times)} pairs of a file of {len(poses)} rows paired by index")
        rows = np.arange(len(poses), dtype=np.float64)
        return speed.values(rows, poses)
    return speed.values(times, poses, at=pair_times)


def difficulty_definition(speed: CausalSpeed, clock: str, length_unit: str | None = None) -> dict:
    """:meth:`CausalSpeed.definition` with the clock it ran on (``time``) and, for a linear
    speed, the estimate file's length unit in place of ``length unit`` (``m`` for metres)."""
    out = {**speed.definition(), "time": CLOCKS[clock]}
    if length_unit is not None and speed.kind == "linear":
        short = {"metres": "m"}.get(length_unit, length_unit)
        out["unit"] = out["unit"].replace("length unit", short)
    return out


def difficulty_edges(cal_difficulty, clocks) -> tuple:
    """The quartile edges (N_STRATA - 1,) of the calibration pairs' difficulty, or None and why.

    Parameters
    ----------
    cal_difficulty : array_like, shape (M,)
    clocks : sequence of str
        The clock of the calibration estimate and of separate test estimates
        (:func:`difficulty_clock`): speeds per second and per frame do not share edges.

    Returns
    -------
    edges, note : numpy.ndarray or None, str or None
    """
    from egocp.conformal.strata import calibration_edges

    per_second = {c == "seconds" for c in clocks}
    if len(per_second) > 1:
        return None, (f"the calibration estimate is timed by {clocks[0]}, the test estimate by {clocks[1]}: their "
                      "speeds are in different units, so no quartile edges carry over and there is no report")
    try:
        return calibration_edges(cal_difficulty, N_STRATA), None
    except ValueError:
        return None, ("no calibration pair has a causal difficulty (each needs an earlier estimate pose of another "
                      "timestamp), so there are no quartile edges and no report")


def strata_of(difficulty, edges) -> np.ndarray:
    """Quartile (1 easiest .. ``len(edges) + 1``) of each difficulty by ``edges``; 0 where undefined.

    The rule of :func:`egocp.conformal.strata.conditional_coverage`: ``lo < d <= hi``.
    """
    d = as_real_array(difficulty, "difficulty").reshape(-1)
    out = np.zeros(len(d), dtype=np.int64)
    ok = np.isfinite(d)
    if edges is not None:
        out[ok] = np.searchsorted(as_real_array(edges, "edges"), d[ok], side="left") + 1
    return out


def conditional_reports(covered: dict, test_difficulty, test_times, edges, definition: dict,
                        seed: int = 0) -> dict:
    """One :class:`~egocp.conformal.strata.ConditionalCoverage` per region, on the same edges and block.

    Parameters
    ----------
    covered : dict of str to array_like of bool, shape (N,)
        Each region's test-frame coverage (``{"standard": ...}`` first; its miss series sets
        the bootstrap block of every region, so the intervals compare alike).
    test_difficulty, test_times : array_like, shape (N,)
        The test pairs' difficulty and timestamps (the frames are put in time order here).
    edges : array_like, shape (N_STRATA - 1,)
        Fitted on the calibration pairs.
    definition : dict
    seed : int
        Bootstrap seed (fixed: one run prints one table).

    Returns
    -------
    dict of str to ConditionalCoverage
    """
    from egocp.conformal.strata import conditional_coverage

    order = np.argsort(as_real_array(test_times, "test_times"), kind="stable")
    d = as_real_array(test_difficulty, "test_difficulty")[order]
    out, block = {}, None
    for region, c in covered.items():
        rep = conditional_coverage(np.asarray(c, dtype=bool)[order], d, edges=edges, block=block, seed=seed,
                                   definition=definition)
        block = rep.block if block is None else block
        out[region] = rep
    return out


def _which(stratum: int, n_strata: int) -> str:
    if stratum == n_strata:
        return "fastest frames"
    if stratum == 1:
        return "slowest frames"
    return f"frames of quartile Q{stratum}"


def under_coverage_note(report, alpha: float, region: str = STANDARD) -> str | None:
    """A warning where the worst quartile's interval lies wholly below ``1 - alpha``, else None."""
    filled = [s for s in report.strata if s.n]
    if not filled:
        return None
    w = report.worst
    if not w.interval[1] < 1.0 - alpha:                  # NaN (one frame): no warning
        return None
    unit = report.definition.get("unit", "")
    kind = report.definition.get("kind", "")
    return (f"conditional coverage: the {region} region covers quartile Q{w.stratum} of the causal {kind} speed "
            f"({_num(w.lo)} .. {_num(w.hi)} {unit}, {w.n} test pairs) at {w.coverage:.3f}, interval "
            f"[{w.interval[0]:.3f}, {w.interval[1]:.3f}] wholly below 1 - alpha = {1 - alpha:g}: the region "
            f"under-covers the {_which(w.stratum, len(report.strata))}: see --adaptive")


def _num(x: float) -> str:
    return "-inf" if x == -math.inf else "inf" if x == math.inf else f"{x:.4g}"


def conditional_json(result) -> dict:
    """The JSON summary's ``conditional_coverage`` block of a :class:`CalibrationResult`.

    ``difficulty`` (its definition), ``edges`` (from the calibration pairs), ``n_cal_undefined``
    / ``n_test_undefined`` (pairs without a difficulty), ``test_set`` and ``regions``: region
    name to :meth:`ConditionalCoverage.to_json` (the strata, each with ``n``, ``coverage`` and
    ``interval``); ``note`` where there is no report (no test set, no edges).
    """
    r = result
    edges = None if r.difficulty_edges is None else [float(e) for e in r.difficulty_edges]
    frames = r.frames
    undefined = {s: int(np.sum((frames["set"] == s) & (frames["quartile"] == 0))) for s in ("cal", "test")}
    out = {"difficulty": dict(r.difficulty), "edges_from": "calibration pairs", "edges": edges,
           "n_strata": N_STRATA, "n_cal_undefined": undefined["cal"], "test_set": r.n_test is not None}
    if r.n_test is not None:
        out["n_test_undefined"] = undefined["test"]
    out["regions"] = {name: rep.to_json() for name, rep in r.conditional_coverage.items()}
    if r.conditional_note is not None:
        out["note"] = r.conditional_note
    return out


def conditional_lines(result) -> list[str]:
    """The printed conditional-coverage table of a :class:`CalibrationResult`: one line saying what
    the strata are, then one row per quartile (and ``none``: test pairs without a difficulty)
    with one coverage column (and its interval) per region; empty without a report."""
    from egocp.conformal.strata import coverage_table

    reports = result.conditional_coverage
    if not reports:
        return [] if result.conditional_note is None else [f"conditional coverage: {result.conditional_note}"]
    first = next(iter(reports.values()))
    d = result.difficulty
    if d["window_unit"] == "s":
        span = f"its own path over the {d['window']:g} s before each frame"
    else:
        span = (f"its own path over the {d['window']:g} frames before each frame" if d["window"] >= 1 else
                f"its own step from the previous frame (window {d['window']:g} frames)")
        span += ("; the file has no times, so time is its row index" if "row index" in d["time"]
                 else "; time is the frame number")
    n_cal_def = int(np.sum((result.frames["set"] == "cal") & (result.frames["quartile"] > 0)))
    blocks = sorted({rep.block for rep in reports.values()})
    block = f"block {blocks[0]} test frame{'s' if blocks[0] != 1 else ''}" if len(blocks) == 1 else "blocks " + ", ".join(
        f"{k} {rep.block}" for k, rep in reports.items())
    none = "; none: test pairs without a speed (no earlier pose)" if first.undefined is not None else ""
    head = (f"test coverage by quartile of the estimate's causal {d['kind']} speed ({d['unit']}, {span}; "
            f"quartile edges from the {n_cal_def} calibration pairs), {first.level:.0%} block-bootstrap "
            f"intervals in time ({block}){none}:")
    return [head, *coverage_table(reports)]
