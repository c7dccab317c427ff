"""On-disk cache of predictions, keyed by everything that determines them.

An entry is one (video, predictor configuration, horizon k). Its key hashes the video's
*content* (:func:`egocp.data.identity.video_content_hash`: frame numbers, poses, camera and
the image source, e.g. the synthetic generator's version and seed; a changed dataset or a
re-rendered world never hits an old entry), the video id, the predictor's
:meth:`~egocp.predictors.base.Predictor.config` and ``k``, plus :data:`CACHE_VERSION`.
Entries are ``.npz`` files written to a temporary name and renamed, so an interrupted run
leaves only complete entries and resumes from them. An entry stores the anchors, both pose
sets, the fallback flags and their causes (a unicode array), the backend, the video id,
``k`` and the configuration; loading uses ``allow_pickle=False``.

Layout: ``<cache_dir>/<predictor name>/<video id>/k<k>-<key[:16]>.npz``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..data.identity import video_content_hash
from ..data.model import Video
from ..geometry import Poses
from .base import CAUSE_DTYPE, Prediction

__all__ = ["CACHE_VERSION", "video_fingerprint", "cache_key", "cache_path", "save_prediction",
           "load_prediction"]

#: Bumped whenever the meaning of cached predictions changes (2: entries carry
#: ``fallback_cause``; the key covers the image source).
CACHE_VERSION = 2


def video_fingerprint(video: Video) -> str:
    """SHA-256 (hex) of a video's frames, poses, camera and image source
    (:func:`egocp.data.identity.video_content_hash`)."""
    return video_content_hash(video)


def cache_key(fingerprint: str, video_id: str, config: dict, k: int) -> str:
    """Hex key of one entry; any change of its inputs changes it."""
    payload = json.dumps({"v": CACHE_VERSION, "fingerprint": fingerprint, "video": video_id,
                          "config": config, "k": int(k)}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()


def cache_path(cache_dir, video: Video, config: dict, k: int, fingerprint: str | None = None) -> Path:
    """Where the entry of ``(video, config, k)`` lives."""
    fp = fingerprint or video_fingerprint(video)
    key = cache_key(fp, video.id, config, k)
    name = str(config.get("name", "predictor"))
    return Path(cache_dir) / name / video.id / f"k{int(k)}-{key[:16]}.npz"


def save_prediction(path: Path, pred: Prediction, config: dict) -> None:
    """Write one entry atomically (temporary file in the same folder, then rename)."""
    atomic_write(path, lambda tmp: np.savez(
        tmp, anchors=pred.anchors, pred_R=pred.pred.R, pred_c=pred.pred.c, true_R=pred.true.R,
        true_c=pred.true.c, fallback=pred.fallback,
        fallback_cause=np.asarray(pred.fallback_cause, dtype=CAUSE_DTYPE), backend=np.array(pred.backend),
        video_id=np.array(pred.video_id), k=np.array(pred.k),
        config=np.array(json.dumps(config, sort_keys=True, default=str))), suffix=".npz")


def load_prediction(path: Path) -> Prediction:
    """Read one entry (no pickle); the causes are validated against the fallback flags."""
    with np.load(path, allow_pickle=False) as z:
        cause = z["fallback_cause"].astype(CAUSE_DTYPE) if "fallback_cause" in z.files else None
        return Prediction(str(z["video_id"]), int(z["k"]), z["anchors"].copy(),
                          Poses(z["pred_R"], z["pred_c"], validate=False),
                          Poses(z["true_R"], z["true_c"], validate=False),
                          z["fallback"].copy(), str(z["backend"]), cause)
