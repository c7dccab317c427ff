"""A difficulty known before the outcome: the estimate's own recent speed.

Conditional coverage is only honest when the strata are fixed before the frame's error is
seen. The estimate's recent motion is: it needs the estimated poses up to the frame and their
timestamps, never the ground truth. :class:`CausalSpeed` measures it as the mean speed over a
window of ``window`` seconds that ends at the frame,

    speed(t) = (L(j) - L(i)) / (t_j - t_i),

``j`` the latest estimate pose at or before ``t``, ``i`` the latest at or before
``t - window`` (the first pose where the window reaches past the start, the latest pose of an
earlier timestamp than ``t_j`` where the window is shorter than one frame interval, so that a
window of 0.5 frames is the step from the previous frame), and ``L`` the path length of the estimate along
its poses: the summed rotation angles of consecutive poses (``angular``, rad/s) or the summed
camera-centre distances (``linear``, the file's length unit per second). Path length rather than
the displacement from ``i`` to ``j``, so that a head that turns and comes back within the window
counts as moving.

Both are invariant under a rigid change of world frame (the angle of ``R_a^T R_b`` and the
distance of two centres do not change when both poses move together), so the speed of an
estimate before its SE(3) alignment is the speed after it; a Sim(3) alignment scales the linear
speed by its scale, which leaves its quantiles (the strata) where they were.

A frame without a defined speed (before the estimate's second pose, or whose window holds
poses of one timestamp only) gets NaN: callers flag and count such frames, never drop them.

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.geometry import Poses, rotation_angle

__all__ = ["CausalSpeed", "DIFFICULTY_KINDS", "DEFAULT_WINDOW_S", "causal_speed", "path_length"]

#: ``kind`` choices of :class:`CausalSpeed`.
DIFFICULTY_KINDS = ("angular", "linear")

#: Default window (seconds): the shortest that holds several poses of a 30 Hz tracker (3
#: frames), so that the speed is the frame's and not the minute's. Chosen on the development
#: trajectories, where shorter windows rank the errors better: the Spearman correlation of the
#: causal angular speed with the rotation error over all pairs (``split="none"``) is, for
#: windows of 0.05 / 0.1 / 0.2 / 0.5 / 1 s, 0.07 / 0.07 / 0.06 / 0.03 / -0.03 on TUM fr1/xyz
#: (RGBD-SLAM, no alignment) and 0.08 / 0.06 / 0.04 / 0.01 / -0.03 on TUM fr2/desk (ORB-SLAM,
#: Sim(3)-aligned). The Quest 2 pair (SE(3)-aligned), held out from that choice, confirms it:
#: 0.39 / 0.38 / 0.33 / 0.19 / 0.14. ``python benchmarks/bench_difficulty_window.py`` prints
#: the table.
DEFAULT_WINDOW_S = 0.1


def path_length(poses: Poses, kind: str = "angular") -> np.ndarray:
    """Cumulative path length (M,) along ``poses`` in their order, 0 at the first pose.

    ``angular``: summed rotation angles of consecutive poses (rad); ``linear``: summed
    camera-centre distances (the poses' length unit).
    """
    if kind not in DIFFICULTY_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(DIFFICULTY_KINDS)}, got {kind!r}")
    n = len(poses)
    steps = np.zeros(n)
    if n > 1:
        if kind == "angular":
            steps[1:] = rotation_angle(poses.R[:-1], poses.R[1:], check=False)
        else:
            steps[1:] = np.linalg.norm(np.diff(poses.c, axis=0), axis=1)
    return np.cumsum(steps)


def causal_speed(times, poses: Poses, kind: str = "angular", window: float = DEFAULT_WINDOW_S,
                 at=None) -> np.ndarray:
    """Mean speed of a trajectory over the ``window`` before each query time (see the module).

    Parameters
    ----------
    times : array_like, shape (M,)
        The trajectory's timestamps (seconds; frame indices for a file without times, which
        makes the speed per frame and ``window`` a number of frames). Sorted here (stably)
        where they are not.
    poses : Poses, length M
        The estimated camera-to-world poses at ``times`` (never the ground truth).
    kind : {"angular", "linear"}
    window : float
        Length of the window ending at the query time (> 0, in the unit of ``times``).
    at : array_like, shape (N,), optional
        Query times; default ``times``. Only trajectory poses at or before a query time are used.

    Returns
    -------
    numpy.ndarray, shape (N,)
        rad per time unit (``angular``) or length unit per time unit (``linear``); NaN where
        undefined (a query before the second pose, or a window of one timestamp).

    Raises
    ------
    ValueError
        Naming ``kind``, ``window``, ``times`` (not finite, or not as long as ``poses``) or ``at``.
    """
    if kind not in DIFFICULTY_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(DIFFICULTY_KINDS)}, got {kind!r}")
    w = _window(window)
    t = as_real_array(times, "times").reshape(-1)
    if len(t) != len(poses):
        raise ValueError(f"times: {len(t)} timestamps for {len(poses)} poses")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"times: timestamp {int(np.argmin(np.isfinite(t)))} is not finite")
    q = t if at is None else as_real_array(at, "at").reshape(-1)
    if not np.all(np.isfinite(q)):
        raise ValueError(f"at: query time {int(np.argmin(np.isfinite(q)))} is not finite")
    order = np.argsort(t, kind="stable")
    t, poses = t[order], poses[order]
    length = path_length(poses, kind)
    out = np.full(len(q), np.nan)
    if len(t) == 0:
        return out
    j = np.searchsorted(t, q, side="right") - 1                       # latest pose at or before q
    i = np.clip(np.searchsorted(t, q - w, side="right") - 1, 0, None)  # latest at or before q - window
    jj = np.clip(j, 0, None)
    before = np.searchsorted(t, t[jj], side="left") - 1               # latest pose of an earlier time than t_j
    ok = (j >= 1) & (before >= 0)
    ii = np.minimum(i, before)[ok]                                    # a window shorter than a frame interval
    jj = jj[ok]
    out[ok] = (length[jj] - length[ii]) / (t[jj] - t[ii])             # t[ii] <= t[before] < t[jj]
    return out


def _window(window) -> float:
    if isinstance(window, bool) or not isinstance(window, (int, float, np.floating, np.integer)):
        raise ValueError(f"window: must be a number of seconds > 0, got {window!r}")
    w = float(window)
    if not math.isfinite(w) or w <= 0:
        raise ValueError(f"window: must be a number of seconds > 0, got {window!r}")
    return w


@dataclass(frozen=True)
class CausalSpeed:
    """The estimate's mean angular or linear speed over the ``window`` before a frame.

    A difficulty in the sense of crepes' ``DifficultyEstimator``: a per-frame value that is
    known before the frame's outcome, computed from the estimate's own poses and timestamps
    (:func:`causal_speed`), used to stratify coverage (calibration-edged quartiles) and to
    scale or bin conformal regions.

    Parameters
    ----------
    kind : {"angular", "linear"}
        Rotation speed (rad/s) or camera-centre speed (length unit/s).
    window : float
        Seconds (> 0) before the frame over which the speed is averaged (default
        :data:`DEFAULT_WINDOW_S`, 0.1 s).
    timed : bool
        Whether the times are seconds; False for a file timed by row index (KITTI without a
        frame rate), which makes the speed per frame and ``window`` a number of frames.

    Examples
    --------
    >>> import numpy as np
    >>> from egocp.geometry import Poses, so3_exp
    >>> t = np.arange(5) / 10.0                                   # 10 Hz
    >>> R = so3_exp(np.outer(t, [0.0, 0.0, 1.0]))                 # 1 rad/s about z
    >>> p = Poses(R, np.zeros((5, 3)))
    >>> np.round(CausalSpeed(window=0.2).values(t, p), 6)
    array([nan,  1.,  1.,  1.,  1.])
    """

    kind: str = "angular"
    window: float = DEFAULT_WINDOW_S
    timed: bool = True

    def __post_init__(self):
        if self.kind not in DIFFICULTY_KINDS:
            raise ValueError(f"kind: expected one of {', '.join(DIFFICULTY_KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "window", _window(self.window))

    @property
    def unit(self) -> str:
        """The speed's unit (``rad/s``, ``length unit/s``; per frame where untimed)."""
        per = "s" if self.timed else "frame"
        return f"rad/{per}" if self.kind == "angular" else f"length unit/{per}"

    def values(self, times, poses: Poses, at=None) -> np.ndarray:
        """The speed (N,) at each query time ``at`` (default ``times``): :func:`causal_speed`."""
        return causal_speed(times, poses, self.kind, self.window, at)

    def definition(self) -> dict:
        """What the difficulty is, for a JSON summary: its name, kind, window, unit and source."""
        per = "s" if self.timed else "frames"
        return {
            "name": f"causal_{self.kind}_speed", "kind": self.kind, "window": self.window,
            "window_unit": per, "unit": self.unit,
            "description": (f"the estimate's mean {self.kind} speed (path length / time) over the "
                            f"{self.window:g} {per} up to the frame, from the estimate's own poses and "
                            "timestamps at or before the frame, never the ground truth"),
        }
