"""Scores of a user's estimated trajectory against its ground truth.

This is what ``egocp calibrate`` runs: pair estimate and ground-truth poses (by nearest
timestamp, or by index for KITTI files, which carry no times) and score every pair.
Unmatched estimate poses are counted and reported, never silently dropped.

Pairing by time is one-to-one, as evo's ``associate_trajectories`` (what ``evo_ape`` runs):
each ground-truth pose serves at most one estimate pose, the nearest in time, so swapping
the two files gives the same pairs. Where several estimate poses compete for one
ground-truth pose (a ground truth sparser than the estimate: the files swapped, or a
mismatched rate), :meth:`Pairing.note` says how many lost out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egocp.data.trajectories import Trajectory, associate
from egocp.geometry import score

__all__ = ["PairedScores", "Pairing", "match_poses", "pair_indices", "paired_scores"]


@dataclass(frozen=True)
class PairedScores:
    """Scores (N,) of matched pairs and the indices ``est_index``, ``gt_index`` (N,)."""

    scores: np.ndarray
    est_index: np.ndarray
    gt_index: np.ndarray
    n_estimate: int

    @property
    def n_unmatched(self) -> int:
        """Estimate poses with no ground truth within the time tolerance."""
        return self.n_estimate - len(self.scores)


@dataclass(frozen=True)
class Pairing:
    """Which estimate pose is paired with which ground-truth pose.

    Attributes
    ----------
    est_index, gt_index : numpy.ndarray of int, shape (N,)
        The pairs, in the estimate's order; each index appears at most once.
    n_estimate, n_gt : int
        Poses in the estimate and in the ground truth.
    n_in_range : int
        Estimate poses with at least one ground-truth pose within the tolerance (``N`` for
        index pairing). ``n_in_range - N`` of them lost their nearest ground-truth pose to
        a nearer estimate pose (:attr:`n_competing`).
    max_diff : float or None
        The time tolerance (seconds); None for index pairing.
    """

    est_index: np.ndarray
    gt_index: np.ndarray
    n_estimate: int
    n_gt: int
    n_in_range: int
    max_diff: float | None

    @property
    def n_competing(self) -> int:
        """Estimate poses within the tolerance of a ground-truth pose that a nearer estimate pose took."""
        return self.n_in_range - len(self.est_index)

    def note(self, name: str = "estimate") -> str | None:
        """A warning where many estimate poses competed for few ground-truth poses, with the counts.

        It is given where the estimate has more poses than the ground truth and some of them
        competed, or where more than 1% of the estimate poses in range lost out (a dense
        ground truth leaves a few near-equal-time estimate poses competing: on TUM fr2/desk
        with ORB-SLAM at 0.02 s, 2 of 2225; those are counted as unmatched, not warned of).

        Parameters
        ----------
        name : str
            The estimate's label (its option and file name).

        Returns
        -------
        str or None
        """
        if self.n_competing == 0 or (self.n_estimate <= self.n_gt and self.n_competing <= 0.01 * self.n_in_range):
            return None
        text = (f"{name}: {self.n_in_range} of its {self.n_estimate} poses lie within {self.max_diff:g} s of one of "
                f"the {self.n_gt} ground-truth poses, but each ground-truth pose is paired once (with the nearest "
                f"estimate pose in time, as evo pairs), so {self.n_competing} estimate poses that compete for an "
                f"already taken ground-truth pose stay unpaired; {len(self.est_index)} pairs")
        if self.n_estimate > self.n_gt:
            text += (f". The estimate has more poses than the ground truth ({self.n_estimate} > {self.n_gt}): "
                     "check that the estimate and ground-truth files are not swapped")
        return text


def match_poses(est: Trajectory, gt: Trajectory, max_diff: float | None = 0.02,
                name: str = "estimate") -> Pairing:
    """Pair an estimate with its ground truth: one-to-one by nearest time, or by index.

    Parameters
    ----------
    est, gt : Trajectory
        Estimated and ground-truth trajectories.
    max_diff : float or None
        Time tolerance (seconds, >= 0) for one-to-one nearest-timestamp association
        (:func:`egocp.data.associate` with ``one_to_one=True``); ``None`` pairs by index and
        requires equal lengths. evo's default is 0.01 s, egocp's 0.02 s (the TUM benchmark's
        ``associate.py``).
    name : str
        Label of the estimate in error messages (for example its file name).

    Returns
    -------
    Pairing
        At least one pair (no match at all is refused, naming ``name``).
    """
    if max_diff is None:
        if len(est) != len(gt):
            raise ValueError(f"{name}: {len(est)} poses but the ground truth has {len(gt)}; "
                             "index pairing needs equal lengths")
        ia = ib = np.arange(len(est))
        n_in_range = len(est)
    else:
        ia, ib = associate(est.timestamps, gt.timestamps, max_diff, one_to_one=True)
        n_in_range = len(associate(est.timestamps, gt.timestamps, max_diff)[0]) if len(ia) else 0
    if len(ia) == 0:
        raise ValueError(f"{name}: no pose matched the ground truth within {max_diff} s{_time_ranges(est, gt)}")
    return Pairing(ia, ib, len(est), len(gt), n_in_range, max_diff)


def _time_ranges(est: Trajectory, gt: Trajectory) -> str:
    """Both files' time ranges where they do not overlap (a unit mix-up shows there)."""
    if not (len(est) and len(gt)):
        return ""
    (a0, a1), (b0, b1) = (float(est.timestamps.min()), float(est.timestamps.max())), \
        (float(gt.timestamps.min()), float(gt.timestamps.max()))
    if a0 <= b1 and b0 <= a1:
        return ""
    return (f" (its times run {a0:.10g}..{a1:.10g} s, the ground truth's {b0:.10g}..{b1:.10g} s: check the time "
            "units, --time-unit for the estimate and --gt-time-unit for the ground truth)")


def pair_indices(est: Trajectory, gt: Trajectory, max_diff: float | None = 0.02,
                 name: str = "estimate") -> tuple[np.ndarray, np.ndarray]:
    """Indices of the matched (estimate, ground-truth) pairs, in the estimate's order.

    Parameters
    ----------
    est, gt : Trajectory
        Estimated and ground-truth trajectories.
    max_diff : float or None
        Time tolerance (seconds) for one-to-one nearest-timestamp association
        (:func:`match_poses`); ``None`` pairs by index and requires equal lengths.
    name : str
        Label of the estimate in error messages (for example its file name).

    Returns
    -------
    est_index, gt_index : numpy.ndarray of int, shape (N,)
        ``N >= 1`` (no match at all is refused, naming ``name``).
    """
    m = match_poses(est, gt, max_diff, name)
    return m.est_index, m.gt_index


def paired_scores(est: Trajectory, gt: Trajectory, kind: str = "geodesic", w_rot: float = 1.0,
                  w_trans: float = 1.0, max_diff: float | None = 0.02,
                  name: str = "estimate") -> PairedScores:
    """Pair an estimate with ground truth and compute non-conformity scores.

    Parameters
    ----------
    est, gt : Trajectory
        Estimated and ground-truth camera-to-world trajectories in the same world frame
        and units.
    kind : {"geodesic", "chordal", "vector"}
        Score (see :mod:`egocp.geometry.scores`).
    w_rot, w_trans : float
        Fixed score weights.
    max_diff : float or None
        Time tolerance (seconds) for one-to-one nearest-timestamp association
        (:func:`match_poses`); ``None`` pairs by index and requires equal lengths.
    name : str
        Label of the estimate in error messages (for example its file name).
    """
    ia, ib = pair_indices(est, gt, max_diff=max_diff, name=name)
    s = score(gt.poses[ib], est.poses[ia], kind=kind, w_rot=w_rot, w_trans=w_trans)
    return PairedScores(s, ia, ib, len(est))
