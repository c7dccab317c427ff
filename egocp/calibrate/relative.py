"""Relative pose pairs for ``egocp calibrate --relation relative``: the error of the motion over
``delta``, as ``evo_rpe`` measures it, so that drifting odometry gets a meaningful region.

For two pairs ``i < j`` (``j`` the pair ``delta`` frames, or the first pair at least ``delta``
seconds, after ``i``) the relative motions are ``E_est = est_i^-1 est_j`` and
``E_gt = gt_i^-1 gt_j`` (:func:`egocp.geometry.se3.relative_pose`), and the pair
``(E_est, E_gt)`` is scored like an absolute one (ground truth first). Its two parts are
evo's relative pose error ``E = E_gt^-1 E_est`` (``evo.core.metrics.RPE.rpe_base``, the
notation of the TUM RGB-D benchmark):

* the rotation part, the angle of ``R(E_gt)^T R(E_est)``, equals evo's
  ``PoseRelation.rotation_angle_deg`` (``--pose_relation angle_deg``);
* the centre part, ``|t(E_est) - t(E_gt)|``, equals evo's ``PoseRelation.translation_part``
  (``--pose_relation trans_part``, the default): ``t(E) = R(E_gt)^T (t(E_est) - t(E_gt))``
  has that norm.

The geodesic score combines them as it combines an absolute pair's (evo's
``full_transformation`` is the Frobenius norm of ``E - I`` instead: egocp's ``chordal``
score of the relative pair is not that number).

The relative pairs are evo's consecutive pairs: the chain ``(i0, i1), (i1, i2), ...`` with
``i_{n+1}`` the pair ``delta`` frames (``delta_unit="f"``) or the first pair at least
``delta`` seconds (``"s"``) after ``i_n``, on the time-ordered pairs: with ``delta = 1``
frame every consecutive pair of frames, as ``evo_rpe --delta 1 --delta_unit f``. Each
relative pair carries the later frame ``j``: its timestamp and its per-pair columns.

Which relative pairs calibrate and which test (:func:`relative_split`):

* ``random``: the chain is formed on the whole time-ordered trajectory and the *relative*
  pairs are split at random, so calibration and test relative pairs are exchangeable (the
  guarantee holds for a new relative pair of the same trajectory). Splitting the frames first
  would join frames far apart in time: the motion over ``delta`` would not be the one scored.
* ``time``, ``sequence``, ``group``: the frames are split as for absolute scores
  (:func:`~egocp.calibrate.splits.split_mask`), and a relative pair belongs to a set where
  both its frames and every frame between them are in that set (and in one group): a pair
  that straddles a cut is dropped and counted (``n_dropped_straddling``), never silently.
* separate test files: each file's pairs are chained on their own.

The alignment is fitted on the absolute poses of the frames of the calibration relative
pairs and applied before the relative motions are formed. Under ``se3`` (or ``origin``, or
``none``) it does not change any relative motion (``(A est_i)^-1 (A est_j) = est_i^-1 est_j``);
under ``sim3`` its scale multiplies every estimated relative translation, so it matters.

numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.calibrate.splits import Split, split_mask
from egocp.geometry.se3 import relative_pose

__all__ = ["RELATIONS", "DELTA_UNITS", "chain_pairs", "RelativeSplit", "relative_split", "relative_pairs",
           "drift_warning"]

#: ``relation`` choices: score each pair's poses, or the motion over ``delta``.
RELATIONS = ("absolute", "relative")
#: ``delta_unit`` choices: frames (pairs) or seconds.
DELTA_UNITS = ("f", "s")


def chain_pairs(timestamps: np.ndarray, delta, delta_unit: str = "f") -> tuple[np.ndarray, np.ndarray]:
    """evo's consecutive relative pairs of time-ordered pairs.

    Parameters
    ----------
    timestamps : numpy.ndarray, shape (N,)
        Times of the pairs, non-decreasing (seconds for ``delta_unit="s"``).
    delta : int or float
        Frames (an integer >= 1) or seconds (> 0).
    delta_unit : {"f", "s"}

    Returns
    -------
    i, j : numpy.ndarray of int, shape (M,)
        Positions of the earlier and the later pair of each relative pair: ``j[n] = i[n + 1]``.

    Examples
    --------
    >>> chain_pairs(np.arange(7.0), 3)
    (array([0, 3]), array([3, 6]))
    >>> chain_pairs(np.array([0.0, 0.4, 1.0, 1.5, 2.2]), 1.0, "s")
    (array([0, 2]), array([2, 4]))
    """
    t = as_real_array(timestamps, "timestamps")
    if delta_unit == "f":
        ids = np.arange(0, len(t), int(delta))
    else:
        chain = [0] if len(t) else []
        while chain:
            k = int(np.searchsorted(t, t[chain[-1]] + float(delta), side="left"))
            if k >= len(t):
                break
            chain.append(max(k, chain[-1] + 1))
        ids = np.asarray(chain, dtype=np.int64)
    return ids[:-1].astype(np.int64), ids[1:].astype(np.int64)


@dataclass(frozen=True)
class RelativeSplit:
    """Which relative pairs calibrate and which test, as positions in the time-ordered pairs.

    Attributes
    ----------
    order : numpy.ndarray of int, shape (N,)
        The absolute pairs' indices in time order.
    cal, test : tuple of two numpy.ndarray of int
        ``(i, j)``: positions in ``order`` of the earlier and later frame of each relative pair.
    n_dropped : int
        Relative pairs of the chain that straddle a cut between the sets (or between groups)
        and belong to neither.
    """

    order: np.ndarray
    cal: tuple
    test: tuple
    n_dropped: int

    def fit_index(self) -> np.ndarray:
        """Indices (into the absolute pairs) of the frames of the calibration relative pairs, in
        time order: what the alignment is fitted on."""
        return self.order[np.unique(np.concatenate(self.cal))]


def relative_split(pairs, split: str, cal_fraction: float, seed: int, segments: int, delta,
                   delta_unit: str) -> tuple[RelativeSplit, Split]:
    """Form the relative pairs of one set of pairs and split them (see the module docstring).

    Parameters
    ----------
    pairs : PosePairs
        Absolute pairs (a ``"group"`` column keeps relative pairs inside one group).
    split, cal_fraction, seed, segments
        As :func:`~egocp.calibrate.splits.split_pairs`; ``none``: every relative pair calibrates.
    delta, delta_unit
        As :func:`chain_pairs`.

    Returns
    -------
    RelativeSplit, Split

    Raises
    ------
    ValueError
        Naming ``delta`` where too few relative pairs are formed, or ``cal_fraction`` where a
        random split of them leaves a set empty; the split's own errors.
    """
    order = np.argsort(pairs.timestamps, kind="stable")
    i, j = chain_pairs(pairs.timestamps[order], delta, delta_unit)
    if len(i) < 2:
        raise ValueError(f"delta {delta} ({_UNIT_WORDS[delta_unit]}): {len(i)} relative pairs from {len(pairs)} pairs; "
                         "give a smaller delta")
    groups = pairs.columns.get("group")
    if split == "random":
        if groups is not None:
            i, j, dropped = _within_runs(i, j, np.asarray(groups)[order])
        else:
            dropped = 0
        n = len(i)
        n_cal = int(round(float(cal_fraction) * n))
        if not 1 <= n_cal < n:
            raise ValueError(f"cal_fraction {cal_fraction}: the random split of {n} relative pairs leaves {n_cal} "
                             f"calibration and {n - n_cal} test pairs; each needs at least one")
        in_cal = np.zeros(n, dtype=bool)
        in_cal[np.random.default_rng(seed).permutation(n)[:n_cal]] = True
        return (RelativeSplit(order, (i[in_cal], j[in_cal]), (i[~in_cal], j[~in_cal]), dropped),
                Split("random", float(cal_fraction), int(seed)))
    _, in_cal, how = split_mask(pairs, split, cal_fraction, seed, segments)
    labels = in_cal[order].astype(str)
    if groups is not None:
        labels = np.char.add(np.char.add(labels, "|"), np.asarray(groups)[order].astype(str))
    i, j, dropped = _within_runs(i, j, labels)
    side = in_cal[order][i]
    if how.method != "none" and (side.sum() == 0 or (~side).sum() == 0):
        raise ValueError(f"delta {delta} ({_UNIT_WORDS[delta_unit]}): the {how.method} split leaves "
                         f"{int(side.sum())} calibration and {int((~side).sum())} test relative pairs; give a "
                         "smaller delta")
    return RelativeSplit(order, (i[side], j[side]), (i[~side], j[~side]), dropped), how


_UNIT_WORDS = {"f": "frames", "s": "seconds"}


def _within_runs(i: np.ndarray, j: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The relative pairs whose frames ``i..j`` all lie in one run of equal ``labels`` (time
    order), and how many were dropped."""
    run = np.concatenate([[0], np.cumsum(labels[1:] != labels[:-1])])
    keep = run[i] == run[j]
    return i[keep], j[keep], int((~keep).sum())


def relative_pairs(pairs, order: np.ndarray, i: np.ndarray, j: np.ndarray):
    """The relative pairs ``(E_est, E_gt)`` of the time-ordered pairs ``pairs.take(order)`` at
    positions ``(i, j)``.

    Parameters
    ----------
    pairs : PosePairs
        Absolute pairs (aligned where an alignment is used).
    order : numpy.ndarray of int, shape (N,)
    i, j : numpy.ndarray of int, shape (M,)

    Returns
    -------
    PosePairs, length M
        ``est = est_i^-1 est_j``, ``gt = gt_i^-1 gt_j`` (relative motions, camera-to-world
        shaped: rotation and the later frame's centre seen from the earlier frame); the later
        frame's timestamp and per-pair columns; the source's counts and notes.
    """
    a, b = order[i], order[j]
    return replace(pairs, est=relative_pose(pairs.est[a], pairs.est[b]), gt=relative_pose(pairs.gt[a], pairs.gt[b]),
                   timestamps=pairs.timestamps[b], columns={k: np.asarray(v)[b] for k, v in pairs.columns.items()})


def drift_warning(method: str, coverage: float | None, test_scores, threshold: float, alpha: float,
                  relation: str = "absolute", margin: float = 0.2) -> str | None:
    """A warning where a time split's test pairs fall outside the region because the error drifts.

    The rule: a ``time`` split of absolute scores whose test coverage is below
    ``1 - alpha - margin`` and whose median test score exceeds the calibration threshold (the
    typical test pair, not a few outliers, lies outside: the error has moved, as odometry's does
    when it drifts). None otherwise.
    """
    if method != "time" or relation != "absolute" or coverage is None or test_scores is None:
        return None
    median = float(np.median(test_scores))
    if not (coverage < 1.0 - alpha - margin and median > threshold):
        return None
    return (f"--split time: the test coverage {coverage:.3f} falls far below the target {1 - alpha:.3g} and the "
            f"median test score ({median:.4g}) exceeds the threshold ({threshold:.4g}): the error drifts along the "
            "trajectory, so no threshold of its first part covers the rest; where the estimate is odometry (VIO, "
            "an open-loop trajectory), score the motion over a short span instead: --relation relative "
            "(--delta N frames, or --delta-unit s)")
