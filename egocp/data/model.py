"""The data model: cameras, videos, participants, and where frames come from.

A :class:`Video` is a user-buildable dataclass: registered frame numbers (gaps kept, never
filled), their camera-to-world :class:`~egocp.geometry.Poses`, the OPENCV intrinsics and a
frame source that turns a frame number into an RGB image. EPIC-Fields files and the
synthetic kitchens both load into it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from egocp.geometry import Poses

__all__ = ["Camera", "FrameSource", "DepthFrameSource", "has_depth", "JpegFrames", "Video", "Participant",
           "frame_name", "participant_of"]

#: EPIC-KITCHENS frame file names: 1-based video frame numbers, zero padded to 10 digits.
FRAME_PATTERN = "frame_{:010d}.jpg"


def frame_name(frame: int) -> str:
    """File name of a video frame number, ``frame_0000000042.jpg``."""
    return FRAME_PATTERN.format(int(frame))


def natural_key(name: str) -> list:
    """Sort key that orders digit runs numerically: ``P01_11`` before ``P01_101``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"([0-9]+)", name)]


def participant_of(video_id: str) -> str:
    """Participant id of a video id: ``P01_03 -> P01``."""
    return video_id.split("_")[0]


@dataclass(frozen=True)
class Camera:
    """Pinhole camera with OPENCV distortion (COLMAP's ``OPENCV`` model).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    params : sequence of float, length 8
        ``[fx, fy, cx, cy, k1, k2, p1, p2]`` (pixels; distortion coefficients unitless).
    model : str
        Always ``"OPENCV"`` here.
    """

    width: int
    height: int
    params: tuple
    model: str = "OPENCV"

    def __post_init__(self):
        for i, p in enumerate(self.params):
            if isinstance(p, (bool, str, bytes)) or not isinstance(p, (int, float, np.integer, np.floating)):
                raise ValueError(f"camera params: value {i + 1} of 8 is not a number: {p!r}")
        params = tuple(float(p) for p in self.params)
        if self.model != "OPENCV":
            raise ValueError(f"camera model: only 'OPENCV' is supported, got {self.model!r}")
        if len(params) != 8:
            raise ValueError(f"camera params: expected 8 values [fx, fy, cx, cy, k1, k2, p1, p2], got {len(params)}")
        if not all(np.isfinite(params)) or params[0] <= 0 or params[1] <= 0:
            raise ValueError(f"camera params: need finite values and fx, fy > 0, got {params}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"camera size: need positive width and height, got {self.width}x{self.height}")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3) in pixels."""
        fx, fy, cx, cy = self.params[:4]
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def dist(self) -> np.ndarray:
        """OpenCV distortion vector ``[k1, k2, p1, p2]``."""
        return np.array(self.params[4:])

    def to_json(self) -> dict:
        """The EPIC-Fields ``camera`` entry."""
        return {"model": self.model, "width": self.width, "height": self.height, "params": list(self.params)}

    @classmethod
    def from_json(cls, d: dict, name: str = "camera") -> "Camera":
        """Read an EPIC-Fields ``camera`` entry (``name`` labels errors)."""
        if not isinstance(d, dict):
            raise ValueError(f"{name}: expected an object with width, height and params, got {type(d).__name__}")
        missing = [k for k in ("width", "height", "params") if k not in d]
        if missing:
            raise ValueError(f"{name}: malformed camera entry (missing {', '.join(missing)})")
        if not isinstance(d["params"], (list, tuple)):
            raise ValueError(f"{name}: params must be a list of 8 numbers, got {d['params']!r}")
        return cls(_pixels(d["width"], f"{name} width"), _pixels(d["height"], f"{name} height"),
                   tuple(d["params"]), d.get("model", "OPENCV"))


def _pixels(value, name: str) -> int:
    """An image side in pixels: a whole number (``640`` or ``640.0``), never a boolean, a
    string, a fraction or an infinity."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected a whole number of pixels, got {value!r}")
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise ValueError(f"{name}: expected a whole number of pixels, got {value!r}")
    return int(value)


@runtime_checkable
class FrameSource(Protocol):
    """Anything that returns the RGB image (H, W, 3) uint8 of a video frame number."""

    def read(self, video_id: str, frame: int) -> np.ndarray: ...


@runtime_checkable
class DepthFrameSource(FrameSource, Protocol):
    """A frame source that also knows each frame's metric depth (the synthetic renderer).

    ``depth`` gives the z-depth (H, W) float32 along the optical axis in the poses' units;
    ``render_with_depth`` gives ``(rgb, depth)`` from one rendering where the image has to be
    rendered anyway, and ``None`` where the image comes from elsewhere (a JPEG on disk), so
    that a caller that needs both pays for one rendering. Predictors ask a video's source for
    this capability (:func:`has_depth`) instead of checking its type.
    """

    def depth(self, video_id: str, frame: int) -> np.ndarray: ...

    def render_with_depth(self, video_id: str, frame: int): ...


def has_depth(source) -> bool:
    """Whether a frame source provides metric depth (:class:`DepthFrameSource`)."""
    return isinstance(source, DepthFrameSource)


@dataclass(frozen=True)
class JpegFrames:
    """Frames on disk in EPIC-KITCHENS layout: ``<root>/<P01>/rgb_frames/<P01_01>/frame_%010d.jpg``."""

    root: Path

    def path(self, video_id: str, frame: int) -> Path:
        return Path(self.root) / participant_of(video_id) / "rgb_frames" / video_id / frame_name(frame)

    def read(self, video_id: str, frame: int) -> np.ndarray:
        import cv2

        p = self.path(video_id, frame)
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is None:
            raise FileNotFoundError(f"video {video_id} frame {frame}: no readable image at {p}")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


@dataclass
class Video:
    """One recording: registered frames and their poses.

    Parameters
    ----------
    id : str
        Video id, ``P01_01``.
    frames : array_like of int, shape (N,)
        Video frame numbers of the registered frames, strictly increasing; gaps (frames
        without a pose) are kept as gaps.
    poses : Poses, length N
        Camera-to-world poses of those frames.
    camera : Camera, optional
        Intrinsics.
    images : FrameSource, optional
        Where :meth:`image` reads from.
    """

    id: str
    frames: np.ndarray
    poses: Poses
    camera: Camera | None = None
    images: FrameSource | None = field(default=None, repr=False)

    def __post_init__(self):
        f = np.asarray(self.frames)
        if f.ndim != 1 or (f.size and not np.issubdtype(f.dtype, np.integer)):
            raise ValueError(f"video {self.id}: frames must be a 1-D integer array, got {f.dtype} {f.shape}")
        f = f.astype(np.int64)
        if len(f) != len(self.poses):
            raise ValueError(f"video {self.id}: {len(f)} frames but {len(self.poses)} poses")
        if len(f) > 1:
            bad = np.flatnonzero(np.diff(f) <= 0)
            if bad.size:
                i = int(bad[0]) + 1
                raise ValueError(f"video {self.id}: frame numbers must increase; frame {f[i]} at "
                                 f"index {i} follows {f[i - 1]}")
        self.frames = f

    @property
    def participant(self) -> str:
        return participant_of(self.id)

    def __len__(self) -> int:
        return len(self.frames)

    def index_of(self, frame: int) -> int:
        """Position of a registered frame number; ``KeyError`` naming it otherwise."""
        i = int(np.searchsorted(self.frames, frame))
        if i >= len(self.frames) or self.frames[i] != frame:
            raise KeyError(f"video {self.id}: frame {frame} is not registered")
        return i

    def image(self, frame: int) -> np.ndarray:
        """RGB image (H, W, 3) uint8 of a video frame number."""
        if self.images is None:
            raise ValueError(f"video {self.id}: has no image source (load with frames_root or render)")
        return self.images.read(self.id, int(frame))

    def gaps(self) -> np.ndarray:
        """Frame numbers between the first and last registered frame that have no pose."""
        if len(self.frames) == 0:
            return np.zeros(0, dtype=np.int64)
        full = np.arange(self.frames[0], self.frames[-1] + 1)
        return np.setdiff1d(full, self.frames, assume_unique=True)


@dataclass
class Participant:
    """A participant's videos, in id order."""

    id: str
    videos: list = field(default_factory=list)

    def __post_init__(self):
        self.videos = sorted(self.videos, key=lambda v: natural_key(v.id))

    @property
    def n_frames(self) -> int:
        return sum(len(v) for v in self.videos)

    def video(self, video_id: str) -> Video:
        for v in self.videos:
            if v.id == video_id:
                return v
        raise KeyError(f"participant {self.id}: no video {video_id}")
