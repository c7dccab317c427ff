"""Scores of a user's estimated trajectory against its ground truth.

This is what ``egocp calibrate`` runs: pair estimate and ground-truth poses (by nearest
timestamp, or by index for KITTI files, which carry no times) and score every pair.
Unmatched estimate poses are counted and reported, never silently dropped.

Pairing by time is one-to-one, as evo's ``associate_trajectories`` (what ``evo_ape`` runs):
each ground-truth pose serves at most one estimate pose, the nearest in time, so swapping
the two files gives the same pairs. Where several estimate poses compete for one
ground-truth pose, :meth:`Pairing.note` says how many lost out, and asks to check whether the
files are swapped only where their rates and time extents say so
(:meth:`Pairing.looks_swapped`): a legitimate high-rate tracker (a 72 Hz headset against
30 Hz motion capture) is not warned of.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.data.trajectories import Trajectory, associate
from egocp.geometry import score

__all__ = ["PairedScores", "Pairing", "match_poses", "pair_indices", "paired_scores", "median_rate",
           "SWAP_RATE_RATIO", "SWAP_OVERHANG_INTERVALS"]

#: The "estimate" looks like the ground truth only where its median rate is at least this many
#: times the ground truth's (motion capture runs at 100-300 Hz, cameras at 30 Hz).
SWAP_RATE_RATIO = 1.5
#: ... and where it runs on beyond the ground truth's time extent (before its first pose and
#: after its last together) for more than this many ground-truth intervals.
SWAP_OVERHANG_INTERVALS = 10


def median_rate(timestamps) -> float | None:
    """Poses per second from the median positive step between sorted timestamps (None with fewer
    than two distinct times)."""
    t = np.sort(as_real_array(timestamps, "timestamps"))
    steps = np.diff(t)
    steps = steps[steps > 0]
    return None if len(steps) == 0 else float(1.0 / np.median(steps))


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
    est_rate, gt_rate : float or None
        Median rates (poses per second, :func:`median_rate`) of the two files; None for index
        pairing or fewer than two distinct times.
    est_extent, gt_extent : tuple of float or None
        ``(first, last)`` timestamp of each file (seconds); None for index pairing.
    """

    est_index: np.ndarray
    gt_index: np.ndarray
    n_estimate: int
    n_gt: int
    n_in_range: int
    max_diff: float | None
    est_rate: float | None = None
    gt_rate: float | None = None
    est_extent: tuple | None = None
    gt_extent: tuple | None = None

    @property
    def n_competing(self) -> int:
        """Estimate poses within the tolerance of a ground-truth pose that a nearer estimate pose took."""
        return self.n_in_range - len(self.est_index)

    @property
    def overhang(self) -> float | None:
        """Seconds of the estimate's time extent outside the ground truth's (before its first pose
        plus after its last); None for index pairing."""
        if self.est_extent is None or self.gt_extent is None:
            return None
        (e0, e1), (g0, g1) = self.est_extent, self.gt_extent
        return max(0.0, g0 - e0) + max(0.0, e1 - g1)

    def denser_estimate(self) -> bool:
        """Whether the estimate is the denser stream (by median rate; by count where a rate is unknown),
        so that several of its poses are expected to compete for each ground-truth pose."""
        if self.est_rate is None or self.gt_rate is None:
            return self.n_estimate > self.n_gt
        return self.est_rate > self.gt_rate

    def looks_swapped(self) -> bool:
        """Whether the rates and time extents say that the estimate and ground-truth files are swapped.

        A ground truth (motion capture, a reference trajectory) is recorded around the run of the
        estimator, so an estimator's poses lie within the ground truth's time extent; an
        estimator may run faster than its ground truth (a 72 Hz headset against 30 Hz OptiTrack)
        without that meaning anything. The rule asks for both signs of the roles reversed:

        * the estimate is the denser file, by median rate at least :data:`SWAP_RATE_RATIO` times
          the ground truth's, and some of its poses competed for a ground-truth pose; and
        * the estimate runs on beyond the ground truth's time extent (before its first pose and
          after its last, together: :attr:`overhang`) for more than
          :data:`SWAP_OVERHANG_INTERVALS` ground-truth intervals, and more than ``max_diff``.

        TUM fr1/xyz swapped (the 100 Hz ground truth as the estimate, the 31 Hz RGBD-SLAM estimate
        as the ground truth): overhang 3.5 s, 108 intervals, flagged; fr2/desk swapped (303 Hz
        against ORB-SLAM's 31 Hz): 0.54 s, 17 intervals, flagged; the Quest 2 pair (72 Hz headset,
        30 Hz OptiTrack, both cut to one window): 0.03 s, under one interval, not flagged. A denser
        tracker whose recording truly overhangs its ground truth by more than ten intervals is
        flagged too: the note asks the user to check and gives the numbers.
        """
        if self.n_competing == 0 or self.est_rate is None or self.gt_rate is None or self.overhang is None:
            return False
        if self.est_rate < SWAP_RATE_RATIO * self.gt_rate:
            return False
        return self.overhang > max(SWAP_OVERHANG_INTERVALS / self.gt_rate, self.max_diff or 0.0)

    def note(self, name: str = "estimate") -> str | None:
        """A warning where estimate poses competed for ground-truth poses in a way the user must check.

        It is given where the files look swapped (:meth:`looks_swapped`, with the rates and the
        overhang), or where the estimate is not the denser stream and more than 1% of its poses
        in range lost out (a mismatched clock, repeated times; a dense ground truth leaves a few
        near-equal-time estimate poses competing: on TUM fr2/desk with ORB-SLAM at 0.02 s, 2 of
        2225; those are counted as unmatched, not warned of). A denser estimate whose poses
        compete as its rate implies (several estimate poses for each ground-truth pose) is no
        warning: its unpaired poses are counted (``n_unmatched``, the JSON's ``n_competing``).

        Parameters
        ----------
        name : str
            The estimate's label (its option and file name).

        Returns
        -------
        str or None
        """
        if self.n_competing == 0:
            return None
        swapped = self.looks_swapped()
        if not swapped and (self.denser_estimate() or self.n_competing <= 0.01 * self.n_in_range):
            return None
        text = (f"{name}: {self.n_in_range} of its {self.n_estimate} poses lie within {self.max_diff:g} s of one of "
                f"the {self.n_gt} ground-truth poses, but each ground-truth pose is paired once (with the nearest "
                f"estimate pose in time, as evo pairs), so {self.n_competing} estimate poses that compete for an "
                f"already taken ground-truth pose stay unpaired; {len(self.est_index)} pairs")
        if swapped:
            text += (f". The estimate is the denser file ({self.est_rate:.3g} Hz against {self.gt_rate:.3g} Hz, "
                     f"{self.n_estimate} > {self.n_gt} poses) and runs {self.overhang:.3g} s beyond the ground "
                     "truth's time extent, as a ground truth does around an estimate: check that the estimate and "
                     "ground-truth files are not swapped")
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
    if max_diff is None:
        return Pairing(ia, ib, len(est), len(gt), n_in_range, max_diff)
    extent = [(float(np.min(x.timestamps)), float(np.max(x.timestamps))) for x in (est, gt)]
    return Pairing(ia, ib, len(est), len(gt), n_in_range, max_diff, median_rate(est.timestamps),
                   median_rate(gt.timestamps), *extent)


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
