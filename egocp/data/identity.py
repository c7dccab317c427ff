"""Content identity of a video: one hash of everything that determines its images and poses.

Caches of per-video results (the predictions of :mod:`egocp.predictors.cache`, the frame
embeddings of :mod:`egocp.difficulty.backbones`) are keyed by :func:`video_content_hash`,
so a changed dataset never hits an old entry. The hash covers

- the video id and its registered frame numbers (int64),
- the camera-to-world poses (``R`` and ``c``, float64),
- the camera (the EPIC-Fields ``camera`` entry),
- the image source (:func:`source_identity`): which frames an image-based predictor sees.

The image source is identified by what determines its pixels, not by reading them (that
would cost a pass over every frame): the resolved root of JPEG frames; for a synthetic video
the generator version, seed, image size, render settings, whether the set was rendered, a
hash of the scene and the folder of any frames on disk. A new synthetic world (another
generator version or seed) therefore never reuses an entry of the old one.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from egocp.data.model import JpegFrames, Video

__all__ = ["source_identity", "video_content_hash"]


def source_identity(images) -> object:
    """A JSON-serialisable description of what determines a frame source's images.

    Parameters
    ----------
    images : FrameSource or None
        A video's ``images``.

    Returns
    -------
    None, or dict
        ``None`` without a source. :class:`~egocp.data.model.JpegFrames`: its resolved root.
        A source with ``meta`` (:class:`egocp.data.synthetic.SyntheticFrames`): generator
        version, seed, image size, render settings, ``rendered``, the SHA-256 of the scene and
        the resolved folder of frames on disk. A source with an ``identity()`` method: what it
        returns. Any other source: its type's qualified name, plus the identity of the source
        it wraps where it keeps one as ``.inner`` (frame caches).
    """
    if images is None:
        return None
    if isinstance(images, JpegFrames):
        return {"type": "JpegFrames", "root": str(Path(images.root).resolve())}
    meta = getattr(images, "meta", None)
    if isinstance(meta, dict):  # egocp.data.synthetic.SyntheticFrames (duck-typed: no import cycle)
        disk = getattr(images, "disk", None)
        scene = meta.get("scene")
        scene_sha = None if scene is None else hashlib.sha256(
            json.dumps(scene, sort_keys=True, default=str).encode()).hexdigest()
        return {"type": type(images).__name__, "generator": meta.get("generator"),
                "version": meta.get("generator_version"), "seed": meta.get("seed"),
                "image_size": meta.get("image_size"), "render_settings": meta.get("render_settings"),
                "rendered": meta.get("rendered"), "scene": scene_sha,
                "disk": None if disk is None else str(Path(disk.root).resolve())}
    out = {"type": f"{type(images).__module__}.{type(images).__qualname__}"}
    identity = getattr(images, "identity", None)
    if callable(identity):
        out["identity"] = identity()
    inner = getattr(images, "inner", None)
    if inner is not None and inner is not images:
        out["inner"] = source_identity(inner)
    return out


def video_content_hash(video: Video) -> str:
    """SHA-256 (hex, 64 digits) of a video's id, frames, poses, camera and image source.

    Parameters
    ----------
    video : Video

    Returns
    -------
    str
        Changes whenever any of the inputs listed in the module docstring changes.
    """
    h = hashlib.sha256()
    h.update(video.id.encode())
    h.update(np.ascontiguousarray(video.frames, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(video.poses.R, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(video.poses.c, dtype=np.float64).tobytes())
    cam = None if video.camera is None else video.camera.to_json()
    h.update(json.dumps({"camera": cam, "images": source_identity(video.images)}, sort_keys=True,
                        default=str).encode())
    return h.hexdigest()
