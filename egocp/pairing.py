"""Scores of a user's estimated trajectory against its ground truth.

This is what ``egocp calibrate`` runs: pair estimate and ground-truth poses (by nearest
timestamp, or by index for KITTI files, which carry no times) and score every pair.
Unmatched estimate poses are counted and reported, never silently dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egocp.data.trajectories import Trajectory, associate
from egocp.geometry import score

__all__ = ["PairedScores", "pair_indices", "paired_scores"]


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


def pair_indices(est: Trajectory, gt: Trajectory, max_diff: float | None = 0.02,
                 name: str = "estimate") -> tuple[np.ndarray, np.ndarray]:
    """Indices of the matched (estimate, ground-truth) pairs, in the estimate's order.

    Parameters
    ----------
    est, gt : Trajectory
        Estimated and ground-truth trajectories.
    max_diff : float or None
        Time tolerance (seconds) for nearest-timestamp association; ``None`` pairs by
        index and requires equal lengths.
    name : str
        Label of the estimate in error messages (for example its file name).

    Returns
    -------
    est_index, gt_index : numpy.ndarray of int, shape (N,)
        ``N >= 1`` (no match at all is refused, naming ``name``).
    """
    if max_diff is None:
        if len(est) != len(gt):
            raise ValueError(f"{name}: {len(est)} poses but the ground truth has {len(gt)}; "
                             "index pairing needs equal lengths")
        ia = ib = np.arange(len(est))
    else:
        ia, ib = associate(est.timestamps, gt.timestamps, max_diff)
    if len(ia) == 0:
        raise ValueError(f"{name}: no pose matched the ground truth within {max_diff} s")
    return ia, ib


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
        Time tolerance (seconds) for nearest-timestamp association; ``None`` pairs by
        index and requires equal lengths.
    name : str
        Label of the estimate in error messages (for example its file name).
    """
    ia, ib = pair_indices(est, gt, max_diff=max_diff, name=name)
    s = score(gt.poses[ib], est.poses[ia], kind=kind, w_rot=w_rot, w_trans=w_trans)
    return PairedScores(s, ia, ib, len(est))
