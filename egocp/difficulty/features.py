"""Causal kinematic features of a camera trajectory: the Bridge's 20-dimensional input.

The feature vector of an anchor frame ``i`` uses only the poses of registered frames of
the same video with frame number ``<= i`` (strictly causal, docs/protocol.md). It describes how
the head has been moving up to ``i``: the difficulty signal that the Stage-2 Bridge maps to
the predicted log nonconformity score, without images.

Motion is measured with the body-frame SE(3) twist of each registered step: for
consecutive registered frames ``a < b`` of a video (``dt = b - a`` video frames, 1 unless
there is a registration gap),

    xi_b = log(T_a^{-1} T_b) / dt = [rho_b, omega_b],

``omega_b`` the rotation vector (rad/frame) and ``rho_b`` the translational part
(scene units/frame; 0.5 mm (``score_unit_mm``) on the synthetic kitchens, arbitrary per video on
EPIC-Fields/COLMAP, whose scale is arbitrary). ``|rho|`` is the camera-centre speed for a
pure translation and within ``O(|omega|)`` of it otherwise. On a trajectory of constant
twist ``xi_b`` is constant even across gaps (``log`` of ``exp(dt xi)`` is ``dt xi``), so
all its derivatives, direction changes and the constant-velocity residual vanish there.
"Step ``b``" is the step that ends at registered frame ``b``.

Features (columns, in the order of :data:`FEATURE_NAMES`)
---------------------------------------------------------
====  ========================  ============  ==============================================================
col   name                      unit          definition (at anchor frame ``i``; the last step ends at ``i``)
====  ========================  ============  ==============================================================
0     ``rot_vel``               rad/frame     ``|omega|`` of the last step
1     ``trans_vel``             unit/frame    ``|rho|`` of the last step
2     ``rot_acc``               rad/frame²    ``|omega_i - omega_prev| / h``, ``h`` the spacing of the two
                                              step midpoints (``(dt_i + dt_prev) / 2``)
3     ``trans_acc``             unit/frame²   the same for ``rho``
4     ``rot_jerk``              rad/frame³    finite difference of the last two rotational acceleration
                                              vectors over the spacing of their time stamps
5     ``trans_jerk``            unit/frame³   the same for translation
6     ``rot_speed_mean5``       rad/frame     mean of ``|omega|`` over the steps ending in the last 5 frames
                                              (frame numbers in ``(i - 5, i]``)
7     ``rot_speed_std5``        rad/frame     their standard deviation (population, ``ddof=0``)
8     ``rot_speed_mean15``      rad/frame     mean of ``|omega|`` over the steps ending in ``(i - 15, i]``
9     ``rot_speed_std15``       rad/frame     their standard deviation
10    ``rot_speed_max15``       rad/frame     their maximum
11    ``trans_speed_mean5``     unit/frame    as 6, for ``|rho|``
12    ``trans_speed_std5``      unit/frame    as 7, for ``|rho|``
13    ``trans_speed_mean15``    unit/frame    as 8, for ``|rho|``
14    ``trans_speed_std15``     unit/frame    as 9, for ``|rho|``
15    ``trans_speed_max15``     unit/frame    as 10, for ``|rho|``
16    ``cv_resid_rot``          rad           last-step constant-velocity residual: frame ``i`` predicted
                                              from the two registered frames before it with
                                              :func:`~egocp.predictors.const_vel.extrapolate_constant_velocity`
                                              (``k = 1``, or ``dt_i / dt_prev`` across a gap); the rotation
                                              angle between prediction and truth
17    ``cv_resid_trans``        unit          the same prediction's camera-centre distance
18    ``dir_change``            rad           angle between the translation directions ``rho`` of the last
                                              two steps, in [0, pi]
19    ``axis_change``           rad           angle between the rotation axes ``omega`` of the last two
                                              steps, in [0, pi]
====  ========================  ============  ==============================================================

History and gaps
----------------
Every difference divides by the actual frame-number spacing, so a step across a
registration gap contributes its mean motion per frame. Where the history is too short
(the first frames of a video) a feature uses what exists and is 0 where it cannot be
computed: velocities and the windows need 1 earlier registered frame, accelerations, the
residual and the direction changes 2, jerks 3. A direction change is 0 where either vector
is shorter than 1e-12. No anchor is ever dropped and no value is NaN; ``return_mask=True``
also returns the number of earlier registered frames each anchor had.

Windows are in video frames, not registered steps: a 15-frame window holds the steps that
end in the last 15 frames (15 steps without gaps, fewer across a gap; always at least the
last step). Means and standard deviations are unweighted over those steps.

The leakage ablation
--------------------
:func:`leaky_features` evaluates the same columns, but for the two residuals, at an anchor's
target frame (the last registered frame ``<= i + k``) instead of at ``i``: the local motion
around the frame a horizon-``k`` forecast is scored at, named ``target_<name>``
(:data:`LEAKY_FEATURE_NAMES`). It sees the future: the ablation's input, never a method's.
"""

from __future__ import annotations

import math

import numpy as np

from egocp._jit import njit
from egocp.data.model import Video
from egocp.geometry import Poses, rotation_angle
from egocp.geometry.kernels import relative_twist_at
from egocp.geometry.validation import check_int
from egocp.predictors.const_vel import extrapolate_constant_velocity

__all__ = ["FEATURE_NAMES", "FEATURE_UNITS", "N_FEATURES", "LEAKY_FEATURE_NAMES", "WINDOWS", "kinematic_features",
           "leaky_features"]

#: Column names of :func:`kinematic_features`, in order (see the module docstring).
FEATURE_NAMES = [
    "rot_vel", "trans_vel", "rot_acc", "trans_acc", "rot_jerk", "trans_jerk",
    "rot_speed_mean5", "rot_speed_std5", "rot_speed_mean15", "rot_speed_std15", "rot_speed_max15",
    "trans_speed_mean5", "trans_speed_std5", "trans_speed_mean15", "trans_speed_std15",
    "trans_speed_max15",
    "cv_resid_rot", "cv_resid_trans", "dir_change", "axis_change",
]

#: Units of the columns (``unit`` is the scene's length unit: ``score_unit_mm`` on the synthetic kitchens).
FEATURE_UNITS = [
    "rad/frame", "unit/frame", "rad/frame^2", "unit/frame^2", "rad/frame^3", "unit/frame^3",
    "rad/frame", "rad/frame", "rad/frame", "rad/frame", "rad/frame",
    "unit/frame", "unit/frame", "unit/frame", "unit/frame", "unit/frame",
    "rad", "unit", "rad", "rad",
]

N_FEATURES = len(FEATURE_NAMES)

#: The causal columns the leakage ablation evaluates at the target frame: every one but the
#: constant-velocity residuals (a forecast's miss, which the ablation must not see).
_LEAKY_COLUMNS = tuple(c for c, name in enumerate(FEATURE_NAMES) if not name.startswith("cv_resid"))

#: Column names of :func:`leaky_features`: ``target_<causal name>``, the causal feature
#: evaluated at the target frame ``i + k`` (18 columns, no residual, score or miss).
LEAKY_FEATURE_NAMES = tuple(f"target_{FEATURE_NAMES[c]}" for c in _LEAKY_COLUMNS)

#: Window lengths (video frames) of the speed statistics.
WINDOWS = (5, 15)

_EPS_DIRECTION = 1e-12


@njit()
def _twist_kernel(R, c, dt, out):  # pragma: no cover - compiled
    """Body twists per frame ``log(T_{q-1}^{-1} T_q) / dt_q`` into ``out[q]`` (q >= 1).

    Closed form of :func:`egocp.geometry.kernels.relative_twist_at`; agrees with
    :func:`egocp.geometry.se3_log`.
    """
    for q in range(1, R.shape[0]):
        r0, r1, r2, o0, o1, o2 = relative_twist_at(R, c, q - 1, R, c, q)
        inv = 1.0 / dt[q]
        out[q, 0] = r0 * inv
        out[q, 1] = r1 * inv
        out[q, 2] = r2 * inv
        out[q, 3] = o0 * inv
        out[q, 4] = o1 * inv
        out[q, 5] = o2 * inv


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in [0, pi] between rows of ``a`` and ``b``; 0 where either is (near) zero."""
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    dot = np.einsum("ni,ni->n", a, b)
    ang = np.arctan2(cross, dot)
    ok = (np.linalg.norm(a, axis=1) > _EPS_DIRECTION) & (np.linalg.norm(b, axis=1) > _EPS_DIRECTION)
    return np.where(ok, ang, 0.0)


def _step_features(frames: np.ndarray, poses: Poses) -> dict:
    """Per-position quantities of one video (position ``q`` = step ending at ``frames[q]``).

    Every entry at position ``q`` depends only on the poses at positions ``<= q``.
    """
    n = len(frames)
    f = frames.astype(np.float64)
    dt = np.zeros(n)
    dt[1:] = np.diff(f)
    xi = np.zeros((n, 6))
    if n >= 2:
        _twist_kernel(np.ascontiguousarray(poses.R), np.ascontiguousarray(poses.c), dt, xi)
    rho, omega = xi[:, :3], xi[:, 3:]
    speed_t = np.linalg.norm(rho, axis=1)
    speed_r = np.linalg.norm(omega, axis=1)

    # accelerations at q >= 2: difference of the step velocities over the midpoint spacing
    acc = np.zeros((n, 6))
    h_acc = np.ones(n)
    if n >= 3:
        h_acc[2:] = 0.5 * (dt[2:] + dt[1:-1])
        acc[2:] = (xi[2:] - xi[1:-1]) / h_acc[2:, None]
    # jerks at q >= 3: acceleration time stamps t_q = f_q - dt_q / 2 - h_acc_q / 2
    jerk = np.zeros((n, 6))
    if n >= 4:
        t_acc = f - 0.5 * dt - 0.5 * h_acc
        h_jerk = t_acc[3:] - t_acc[2:-1]
        jerk[3:] = (acc[3:] - acc[2:-1]) / h_jerk[:, None]

    # last-step constant-velocity residual at q >= 2
    res_rot, res_trans = np.zeros(n), np.zeros(n)
    dir_change, axis_change = np.zeros(n), np.zeros(n)
    if n >= 3:
        # k = dt_q / dt_{q-1}: 1 almost everywhere, other values only around gaps
        ratio = dt[2:] / dt[1:-1]
        pred = extrapolate_constant_velocity(poses[:-2], poses[1:-1], 1.0)
        pred_R, pred_c = pred.R, pred.c
        for r in np.unique(ratio[ratio != 1.0]):
            sel = np.flatnonzero(ratio == r)
            p = extrapolate_constant_velocity(poses[sel], poses[sel + 1], float(r))
            pred_R[sel], pred_c[sel] = p.R, p.c
        res_rot[2:] = rotation_angle(pred_R, poses.R[2:], check=False)
        res_trans[2:] = np.linalg.norm(pred_c - poses.c[2:], axis=1)
        dir_change[2:] = _angle_between(rho[2:], rho[1:-1])
        axis_change[2:] = _angle_between(omega[2:], omega[1:-1])

    return {"xi": xi, "speed_r": speed_r, "speed_t": speed_t, "acc": acc, "jerk": jerk,
            "res_rot": res_rot, "res_trans": res_trans, "dir_change": dir_change,
            "axis_change": axis_change}


@njit()
def _window_kernel(frames, pos, speed_r, speed_t, windows, out):  # pragma: no cover - compiled
    """Mean, std (ddof=0) and max of both speeds over the steps ending in ``(f - W, f]``.

    ``out[n]`` = ``[rot mean_w0, rot std_w0, rot mean_w1, rot std_w1, rot max_w1, trans ...]``
    (``windows[0] < windows[1]``). Reads only positions ``<= pos[n]``.
    """
    for n in range(pos.shape[0]):
        p = pos[n]
        f = frames[p]
        for j in range(2):
            sp = speed_r if j == 0 else speed_t
            for w in range(2):
                lim = f - windows[w]
                cnt = 0
                total = 0.0
                vmax = 0.0
                q = p
                while q >= 1 and frames[q] > lim:
                    v = sp[q]
                    total += v
                    if v > vmax:
                        vmax = v
                    cnt += 1
                    q -= 1
                mean = total / cnt if cnt > 0 else 0.0
                ss = 0.0
                q = p
                while q >= 1 and frames[q] > lim:
                    d = sp[q] - mean
                    ss += d * d
                    q -= 1
                std = math.sqrt(ss / cnt) if cnt > 0 else 0.0
                base = 5 * j + 2 * w
                out[n, base] = mean
                out[n, base + 1] = std
                if w == 1:
                    out[n, base + 2] = vmax


def kinematic_features(video: Video, anchors=None, return_mask: bool = False):
    """The 20 causal kinematic features of anchor frames of one video.

    Parameters
    ----------
    video : Video
        Registered frames and camera-to-world poses.
    anchors : array_like of int, shape (N,), optional
        Anchor frame numbers ``i`` (registered frames of ``video``, for example
        ``Prediction.anchors``); default every registered frame.
    return_mask : bool, default False
        Also return ``n_history``.

    Returns
    -------
    features : numpy.ndarray, shape (N, 20), float64
        Columns as :data:`FEATURE_NAMES` (units in :data:`FEATURE_UNITS`); finite, 0 where
        the history is too short to compute a feature.
    n_history : numpy.ndarray of int, shape (N,)
        Only with ``return_mask``: the number of registered frames of the video before
        each anchor. Velocities and windows are defined from 1, accelerations, residual and
        direction changes from 2, jerks from 3.

    Raises
    ------
    KeyError
        When an anchor is not a registered frame of the video.

    Notes
    -----
    Vectorised: the per-step quantities are computed once per video (O(frames)) and
    gathered at the anchors; a few hundred thousand to millions of anchors per second.
    """
    frames = video.frames
    if anchors is None:
        anchors = frames
    anchors = np.asarray(anchors)
    if anchors.ndim != 1 or (anchors.size and not np.issubdtype(anchors.dtype, np.integer)):
        raise ValueError(f"anchors: expected a 1-D integer array of frame numbers, got {anchors.dtype} "
                         f"{anchors.shape}")
    anchors = anchors.astype(np.int64)
    n_anchor = len(anchors)
    out = np.zeros((n_anchor, N_FEATURES))
    n_hist = np.zeros(n_anchor, dtype=np.int64)
    if n_anchor == 0:
        return (out, n_hist) if return_mask else out
    pos = np.searchsorted(frames, anchors)
    bad = (pos >= len(frames)) | (frames[np.minimum(pos, len(frames) - 1)] != anchors)
    if bad.any():
        raise KeyError(f"video {video.id}: anchor frame {int(anchors[np.flatnonzero(bad)[0]])} is not "
                       f"registered ({int(bad.sum())} of {n_anchor} anchors)")
    n_hist[:] = pos

    steps = _step_features(frames, video.poses)
    at = pos

    xi = steps["xi"][at]
    acc, jerk = steps["acc"][at], steps["jerk"][at]
    out[:, 0] = np.linalg.norm(xi[:, 3:], axis=1)
    out[:, 1] = np.linalg.norm(xi[:, :3], axis=1)
    out[:, 2] = np.linalg.norm(acc[:, 3:], axis=1)
    out[:, 3] = np.linalg.norm(acc[:, :3], axis=1)
    out[:, 4] = np.linalg.norm(jerk[:, 3:], axis=1)
    out[:, 5] = np.linalg.norm(jerk[:, :3], axis=1)
    win = np.empty((n_anchor, 10))
    _window_kernel(frames, np.ascontiguousarray(at, dtype=np.int64), steps["speed_r"], steps["speed_t"],
                   np.asarray(WINDOWS, dtype=np.int64), win)
    out[:, 6:16] = win
    out[:, 16] = steps["res_rot"][at]
    out[:, 17] = steps["res_trans"][at]
    out[:, 18] = steps["dir_change"][at]
    out[:, 19] = steps["axis_change"][at]

    # a pose validated as finite gives finite features; guard against overflow anyway
    np.nan_to_num(out, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    return (out, n_hist) if return_mask else out


def leaky_features(video: Video, anchors, k: int) -> np.ndarray:
    """**The leakage ablation's inputs** (never a method's): the local motion of each anchor's
    target frame, which sees the poses up to ``i + k``.

    For anchor ``i`` the target frame ``j`` is the last registered frame ``<= i + k`` (``i + k``
    itself without a registration gap; ``i`` where no frame after it is registered). The
    columns (:data:`LEAKY_FEATURE_NAMES`) are the causal features of :func:`kinematic_features`
    evaluated at ``j`` instead of ``i``: speeds, accelerations and jerks of the steps ending at
    ``j``, their windowed statistics over the steps ending in ``(j - 5, j]`` and
    ``(j - 15, j]``, and the direction and axis changes between the last two steps before
    ``j``. Left out are the two constant-velocity residuals; nothing compares the pose at
    ``i + k`` with a forecast, with frame ``i``'s extrapolation or with frame ``i``'s pose, and
    nothing reads a prediction or a score. What a model on these columns gains over the causal
    features is what knowing how the head moves around the target frame buys: a leak of
    future motion, not of the target itself.

    Parameters
    ----------
    video : Video
    anchors : array_like of int, shape (N,)
        Registered anchor frame numbers.
    k : int
        Horizon in frames (positive).

    Returns
    -------
    numpy.ndarray, shape (N, 18), float64
        Columns as :data:`LEAKY_FEATURE_NAMES` (units those of the causal column each
        renames, :data:`FEATURE_UNITS`).

    Raises
    ------
    ValueError
        Where ``k`` is not a positive integer or an anchor is not a registered frame.
    """
    try:
        k = check_int(k, "k", minimum=1)
    except ValueError:
        raise ValueError(f"k: the look-ahead of the leaky features must be a positive integer, got {k!r}") from None
    anchors = np.asarray(anchors, dtype=np.int64).reshape(-1)
    frames = np.asarray(video.frames)
    i = np.searchsorted(frames, anchors)
    if anchors.size and (i.max() >= len(frames) or np.any(frames[np.minimum(i, len(frames) - 1)] != anchors)):
        raise ValueError(f"video {video.id}: anchors must be registered frames")
    j = np.maximum(np.searchsorted(frames, anchors + k, side="right") - 1, i)
    return kinematic_features(video, frames[j])[:, list(_LEAKY_COLUMNS)]
