"""Facts and descriptive statistics of a loaded dataset: its label, unit, groups and video
lengths, the first videos' paths, speeds, gaps, image sharpness.

These are the computations behind ``notebooks/00_data.ipynb`` (the notebook only plots
them; the motion-group rule is :func:`egocp.study.protocol.motion_groups`);
:func:`data_description` also names the data on page 03. Everything works on
:class:`~egocp.data.Video` / :class:`~egocp.data.Participant` objects, real or synthetic.

Units: lengths in the data's units (millimetres for the synthetic kitchens; arbitrary per
video for COLMAP reconstructions), angles in radians inside, reported speeds in m/s and
deg/s at ``fps`` frames per second.

Speeds come from finite differences of *adjacent* registered frames only (frame numbers
that differ by 1): a difference across a registration gap would spread several frames of
motion over one step. They include whatever per-frame jitter the reconstruction carries,
which dominates at low speeds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import pandas as pd

from egocp.geometry import rotation_angle
from egocp.data.model import Participant, Video

__all__ = [
    "adjacent_steps", "step_speeds", "frame_angular_speed", "missing_frames", "run_lengths",
    "synthetic_lengths", "video_length", "gap_table", "hole_table",
    "laplacian_sharpness", "sharpness_table", "data_description", "world_facts", "first_video_paths",
]

#: Frame rate of EPIC-KITCHENS and of the synthetic kitchens.
DEFAULT_FPS = 30.0


def _participants(participants) -> list[Participant]:
    if isinstance(participants, Participant):
        return [participants]
    if isinstance(participants, Mapping):
        return list(participants.values())
    return list(participants)


def adjacent_steps(video: Video) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-frame steps between adjacent registered frames.

    Returns
    -------
    frames : numpy.ndarray of int, shape (M,)
        Frame number of the step's later frame (``frame - 1`` is also registered).
    distance : numpy.ndarray, shape (M,)
        Camera-centre displacement of the step (data units, mm for the synthetic set).
    angle : numpy.ndarray, shape (M,)
        Rotation angle of the step (radians, in [0, pi]).
    """
    f = video.frames
    j = np.flatnonzero(np.diff(f) == 1) + 1  # index of the later frame of each adjacent pair
    if j.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
    P = video.poses
    dist = np.linalg.norm(P.c[j] - P.c[j - 1], axis=1)
    ang = rotation_angle(P.R[j - 1], P.R[j], check=False)
    return f[j], dist, np.asarray(ang, dtype=float)


def step_speeds(participants, fps: float = DEFAULT_FPS, length_scale: float = 1e-3) -> pd.DataFrame:
    """Translational and angular speed of every adjacent step, one row per step.

    Parameters
    ----------
    participants : Participant, mapping of id to Participant, or iterable of Participant
    fps : float
        Frames per second.
    length_scale : float
        Data length unit in metres (1e-3: the data are in millimetres).

    Returns
    -------
    pandas.DataFrame
        Columns ``participant, video, frame, speed_m_s, angular_deg_s``.
    """
    rows = []
    for p in _participants(participants):
        for v in p.videos:
            frames, dist, ang = adjacent_steps(v)
            rows.append(pd.DataFrame({
                "participant": p.id, "video": v.id, "frame": frames,
                "speed_m_s": dist * fps * length_scale, "angular_deg_s": np.degrees(ang) * fps,
            }))
    cols = ["participant", "video", "frame", "speed_m_s", "angular_deg_s"]
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=cols)


def frame_angular_speed(video: Video, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Angular speed (deg/s) at every registered frame, NaN where it has no adjacent frame.

    Uses the step from the previous frame when it is registered, else the step to the next
    one (the same neighbour the synthetic renderer blurs towards).

    Returns
    -------
    numpy.ndarray, shape (N,)
        One value per entry of ``video.frames``.
    """
    f = video.frames
    out = np.full(len(f), np.nan)
    if len(f) < 2:
        return out
    R = video.poses.R
    step = np.degrees(np.asarray(rotation_angle(R[:-1], R[1:], check=False), dtype=float)) * fps
    adjacent = np.diff(f) == 1
    nxt = np.where(adjacent, step, np.nan)          # frame i -> i + 1, for i in [0, N-1)
    out[1:] = nxt                                    # from the previous frame
    missing = np.isnan(out[:-1])
    out[:-1][missing] = nxt[missing]                 # else towards the next frame
    return out


def missing_frames(video: Video, n_frames: int | None = None) -> np.ndarray:
    """Frame numbers of the video without a pose.

    With ``n_frames`` (the video's length, frames numbered ``1 .. n_frames``), unregistered
    frames before the first and after the last registered frame count too; without it only
    the interior gaps (:meth:`Video.gaps`) are known.
    """
    if n_frames is None:
        return video.gaps()
    full = np.arange(1, int(n_frames) + 1)
    if len(video.frames) and (video.frames[0] < 1 or video.frames[-1] > n_frames):
        raise ValueError(f"video {video.id}: registered frames {video.frames[0]}..{video.frames[-1]} "
                         f"lie outside 1..{n_frames}")
    return np.setdiff1d(full, video.frames, assume_unique=True)


def run_lengths(frames: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive integers in a sorted array (holes of a video)."""
    frames = np.asarray(frames)
    if frames.size == 0:
        return np.zeros(0, dtype=np.int64)
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [frames.size]])
    return (ends - starts).astype(np.int64)


def synthetic_lengths(meta: dict) -> dict[str, int]:
    """Video id -> number of frames (before gaps) from the synthetic metadata."""
    return {vid: int(info["n_frames"]) for p in meta.get("participants", {}).values()
            for vid, info in p.get("videos", {}).items()}


def video_length(video: Video, lengths: Mapping | None = None) -> int:
    """Frames in a video: ``lengths[video.id]`` if given, else first to last registered frame."""
    if lengths is not None and video.id in lengths:
        return int(lengths[video.id])
    if len(video.frames) == 0:
        return 0
    return int(video.frames[-1] - video.frames[0] + 1)


def gap_table(participants, lengths: Mapping | None = None) -> pd.DataFrame:
    """Registered and missing frames per video.

    Parameters
    ----------
    participants : Participant, mapping, or iterable of Participant
    lengths : mapping of video id to int, optional
        Video lengths in frames (:func:`synthetic_lengths`); a video without one spans its
        first to last registered frame.

    Returns
    -------
    pandas.DataFrame
        Columns ``participant, video, n_frames, n_registered, n_missing, n_holes,
        missing_fraction``.
    """
    rows = []
    for p in _participants(participants):
        for v in p.videos:
            n = video_length(v, lengths)
            known = lengths is not None and v.id in lengths
            miss = missing_frames(v, n if known else None)
            rows.append({"participant": p.id, "video": v.id, "n_frames": n, "n_registered": len(v),
                         "n_missing": len(miss), "n_holes": len(run_lengths(miss)),
                         "missing_fraction": len(miss) / n if n else np.nan})
    return pd.DataFrame(rows, columns=["participant", "video", "n_frames", "n_registered", "n_missing",
                                       "n_holes", "missing_fraction"])


def hole_table(participants, lengths: Mapping | None = None) -> pd.DataFrame:
    """One row per hole (run of consecutive unregistered frames).

    Returns
    -------
    pandas.DataFrame
        Columns ``participant, video, start, length`` (``start``: first missing frame).
    """
    rows = []
    for p in _participants(participants):
        for v in p.videos:
            known = lengths is not None and v.id in lengths
            miss = missing_frames(v, video_length(v, lengths) if known else None)
            runs = run_lengths(miss)
            starts = miss[np.concatenate([[0], np.cumsum(runs)[:-1]])] if runs.size else np.zeros(0, int)
            rows.extend({"participant": p.id, "video": v.id, "start": int(s), "length": int(n)}
                        for s, n in zip(starts, runs))
    return pd.DataFrame(rows, columns=["participant", "video", "start", "length"])


def laplacian_sharpness(rgb: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image: low for blurred or texture-poor frames."""
    import cv2

    img = np.asarray(rgb)
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def sharpness_table(videos: Iterable[Video], n_samples: int = 120, fps: float = DEFAULT_FPS,
                    seed: int = 0) -> pd.DataFrame:
    """Image sharpness of a random sample of registered frames with a defined angular speed.

    Parameters
    ----------
    videos : iterable of Video
        Videos with an image source.
    n_samples : int
        Frames sampled in all (without replacement, spread over all videos' frames).
    seed : int
        Sampling seed.

    Returns
    -------
    pandas.DataFrame
        Columns ``video, frame, sharpness, angular_deg_s``, sorted by sharpness.
    """
    videos = list(videos)
    cands = []
    for vi, v in enumerate(videos):
        w = frame_angular_speed(v, fps)
        ok = np.flatnonzero(np.isfinite(w))
        cands.append(np.column_stack([np.full(ok.size, vi), ok, w[ok]]))
    cand = np.concatenate(cands) if cands else np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    pick = cand[np.sort(rng.choice(len(cand), size=min(int(n_samples), len(cand)), replace=False))]
    rows = []
    for vi, i, w in pick:
        v = videos[int(vi)]
        f = int(v.frames[int(i)])
        rows.append({"video": v.id, "frame": f, "sharpness": laplacian_sharpness(v.image(f)),
                     "angular_deg_s": float(w)})
    df = pd.DataFrame(rows, columns=["video", "frame", "sharpness", "angular_deg_s"])
    return df.sort_values("sharpness", ignore_index=True)


# -- what the data are -----------------------------------------------------------------------

def data_description(meta: dict | None, root) -> tuple:
    """How the pages and captions name the data and its length unit.

    Parameters
    ----------
    meta : dict or None
        The synthetic set's metadata (its ``score_unit_mm``: millimetres per scene unit;
        1 mm before generator 2.0); None for EPIC-Fields data.
    root : path-like
        Where the data was loaded from.

    Returns
    -------
    tuple of (str, float or None, str)
        ``(label, unit_mm, unit)``: the data's label for captions, millimetres per scene unit
        (None on EPIC-Fields, whose COLMAP units have no scale) and the unit's name.
    """
    if meta is None:
        return f"EPIC-Fields data from {root}", None, "COLMAP units"
    unit_mm = float(meta.get("score_unit_mm", 1.0))
    return "the synthetic egocentric kitchens (not EPIC-Fields)", unit_mm, f"scene units of {unit_mm:g} mm"


def world_facts(meta: Mapping | None, participants) -> tuple:
    """The data's motion groups, video lengths and kitchen, as the data page draws them.

    Parameters
    ----------
    meta : dict or None
        The synthetic set's metadata; None for EPIC-Fields data (groups then by the paper's
        :data:`~egocp.data.synthetic.HIGH_GROUP`, no lengths, no kitchen).
    participants : iterable of str

    Returns
    -------
    tuple
        ``(groups, lengths, kitchen)``: ``{participant: "High" | "Low"}``, ``{video: frames}``
        or None, a :class:`~egocp.data.synthetic.Kitchen` or None.
    """
    from egocp.data.synthetic import HIGH_GROUP, Kitchen

    if meta is None:
        return {pid: ("High" if pid in HIGH_GROUP else "Low") for pid in participants}, None, None
    return ({pid: info["group"] for pid, info in meta["participants"].items()}, synthetic_lengths(meta),
            Kitchen.from_json(meta["scene"]))


def first_video_paths(dataset: Mapping, length_scale: float = 1e-3) -> pd.DataFrame:
    """The camera centres of each participant's first video, one row per registered frame.

    Parameters
    ----------
    dataset : dict of str to Participant
    length_scale : float
        Plot units per data unit (``1e-3`` for millimetres to metres).

    Returns
    -------
    pandas.DataFrame
        ``participant, video, frame, x, y``: the camera centre's x and y (camera-to-world) in
        plot units, participants in the order of ``dataset``.
    """
    parts = []
    for pid, p in dataset.items():
        v = p.videos[0]
        xy = v.poses.c[:, :2] * length_scale
        parts.append(pd.DataFrame({"participant": pid, "video": v.id, "frame": np.asarray(v.frames),
                                   "x": xy[:, 0], "y": xy[:, 1]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["participant", "video", "frame", "x", "y"])
