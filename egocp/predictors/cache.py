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

Entries are checked when read (:func:`load_prediction`): a truncated, empty or garbage
file, a missing key, an entry of another video, horizon or configuration (a file copied or
swapped by hand), inconsistent array lengths, anchors that are not frames of the video,
non-finite poses, rotation matrices that are not rotations (all ones, a reflection,
columns not orthonormal), or an entry that is not a regular file (a symbolic link, e.g. to
another video's entry, a FIFO or a device: never opened, so a pipe cannot block the run)
raise :class:`CacheEntryError`, which names the file and what is wrong.
:func:`egocp.predictors.predict_dataset` then warns (:class:`CacheEntryWarning`, naming
the file and the reason), recomputes the prediction and overwrites the entry; a bad entry
never crashes later runs and is never returned as if it were right. Writes never follow a
symbolic link (:func:`save_prediction`): a link in the cache is replaced by a regular file,
and the entry it pointed to is left as it was. Orphan temporary files
of writers killed before their rename are removed when a video's folder is opened
(:func:`clean_video_folder`, files older than :data:`egocp._io.STALE_TEMP_AGE_S`).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path

import numpy as np

from egocp._io import STALE_TEMP_AGE_S, atomic_write, clean_stale_temps
from egocp.data.identity import video_content_hash
from egocp.data.model import Video
from egocp.geometry import Poses
from egocp.geometry.validation import check_rotations
from egocp.predictors.base import CAUSE_DTYPE, Prediction, check_horizon

__all__ = ["CACHE_VERSION", "CacheEntryError", "CacheEntryWarning", "video_fingerprint", "cache_key", "cache_path",
           "save_prediction", "load_prediction", "config_text", "clean_video_folder", "ENTRY_KEYS"]

#: Bumped whenever the meaning of cached predictions changes (2: entries carry
#: ``fallback_cause``; the key covers the image source).
CACHE_VERSION = 2

#: The arrays of one entry (all required on read).
ENTRY_KEYS = ("anchors", "pred_R", "pred_c", "true_R", "true_c", "fallback", "fallback_cause", "backend",
              "video_id", "k", "config")


class CacheEntryError(ValueError):
    """A prediction cache entry that cannot be used: unreadable, incomplete or not the entry
    that was asked for.

    Attributes
    ----------
    path : Path
        The entry's file.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"prediction cache entry {self.path}: {reason}")


class CacheEntryWarning(UserWarning):
    """A bad prediction cache entry was found; the prediction is recomputed and the entry
    overwritten (the message names the file and the reason)."""


def video_fingerprint(video: Video) -> str:
    """SHA-256 (hex) of a video's frames, poses, camera and image source
    (:func:`egocp.data.identity.video_content_hash`)."""
    return video_content_hash(video)


def config_text(config: dict) -> str:
    """The configuration as an entry stores it (canonical JSON, keys sorted)."""
    return json.dumps(config, sort_keys=True, default=str)


def cache_key(fingerprint: str, video_id: str, config: dict, k: int) -> str:
    """Hex key of one entry; any change of its inputs changes it."""
    payload = json.dumps({"v": CACHE_VERSION, "fingerprint": fingerprint, "video": video_id,
                          "config": config, "k": check_horizon(k)}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()


def _folder(cache_dir, video: Video, config: dict) -> Path:
    return Path(cache_dir) / str(config.get("name", "predictor")) / video.id


def cache_path(cache_dir, video: Video, config: dict, k: int, fingerprint: str | None = None) -> Path:
    """Where the entry of ``(video, config, k)`` lives."""
    k = check_horizon(k)
    fp = fingerprint or video_fingerprint(video)
    key = cache_key(fp, video.id, config, k)
    return _folder(cache_dir, video, config) / f"k{k}-{key[:16]}.npz"


def clean_video_folder(cache_dir, video: Video, config: dict, older_than_s: float = STALE_TEMP_AGE_S) -> list[Path]:
    """Remove orphan temporary entries (``.k<k>-<key>.npz.<random>.npz``, left by a writer
    killed before its rename) older than ``older_than_s`` seconds from the folder of
    ``video``'s entries; see :func:`egocp._io.clean_stale_temps`.

    Returns
    -------
    list of Path
        The files removed.
    """
    return clean_stale_temps(_folder(cache_dir, video, config), suffix=".npz", older_than_s=older_than_s)


def save_prediction(path: Path, pred: Prediction, config: dict) -> None:
    """Write one entry atomically (temporary file in the same folder, then rename).

    Writes never follow a symbolic link: a link at ``path`` (to another entry, say) is
    removed and the entry written as a regular file in its place, so the file it pointed to is
    never written (:func:`egocp._io.atomic_write` alone would keep the link and replace its
    target). So is a FIFO, socket or device node there (only the cache's name of it is
    removed); a folder there is refused (``IsADirectoryError``).
    """
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        os.unlink(path)     # the link itself (or the pipe's name), never what it points to
    atomic_write(path, lambda tmp: np.savez(
        tmp, anchors=pred.anchors, pred_R=pred.pred.R, pred_c=pred.pred.c, true_R=pred.true.R,
        true_c=pred.true.c, fallback=pred.fallback,
        fallback_cause=np.asarray(pred.fallback_cause, dtype=CAUSE_DTYPE), backend=np.array(pred.backend),
        video_id=np.array(pred.video_id), k=np.array(pred.k),
        config=np.array(config_text(config))), suffix=".npz")


def _check_regular(path: Path) -> None:
    """Refuse, without opening it, an entry that is not a regular file: a symbolic link (a
    link to another entry would be read as that entry and, once found wrong, rewritten
    through), a FIFO (opening one with no writer blocks forever), a device or a folder."""
    try:
        st = os.lstat(path)
    except OSError as exc:
        raise CacheEntryError(path, f"cannot be opened ({exc})") from exc
    if stat.S_ISLNK(st.st_mode):
        raise CacheEntryError(path, f"is a symbolic link (to {os.readlink(path)}), not a regular file: cache "
                                    "entries are never links")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "a device")
        raise CacheEntryError(path, f"is {kind}, not a regular file")


def _read(path: Path) -> dict:
    """Every array of the entry, or :class:`CacheEntryError` (not a regular file, or any
    low-level error of the file: empty, truncated, not an archive, a member that does not
    decompress)."""
    _check_regular(path)
    try:
        f = open(path, "rb")  # our own handle: numpy leaks its own when the archive is bad
    except OSError as exc:
        raise CacheEntryError(path, f"cannot be opened ({exc})") from exc
    with f:
        try:
            z = np.load(f, allow_pickle=False)
        except ValueError as exc:  # numpy's "pickled data ... allow_pickle=True" is advice we never take
            raise CacheEntryError(path, "unreadable: not a numpy archive of plain arrays (garbage, or an object "
                                        "array that would need pickle)") from exc
        except Exception as exc:  # EOFError, BadZipFile, OSError, ...
            raise CacheEntryError(path, f"unreadable ({type(exc).__name__}: {exc})") from exc
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise CacheEntryError(path, f"not an .npz archive (a single {type(z).__name__})")
        with z:
            missing = [key for key in ENTRY_KEYS if key not in z.files]
            if missing:
                raise CacheEntryError(path, f"missing key(s) {missing} (has {sorted(z.files)})")
            try:
                return {key: z[key] for key in ENTRY_KEYS}
            except Exception as exc:  # a truncated or corrupt member
                raise CacheEntryError(path, f"unreadable ({type(exc).__name__}: {exc})") from exc


def _scalar_text(path: Path, arrays: dict, key: str) -> str:
    a = arrays[key]
    if a.shape != () or a.dtype.kind != "U":
        raise CacheEntryError(path, f"{key} must be one string, got dtype {a.dtype} shape {a.shape}")
    return str(a)


def _check_arrays(path: Path, arrays: dict) -> int:
    """Shapes, dtypes and finiteness of the per-anchor arrays; returns N."""
    anchors = arrays["anchors"]
    if anchors.ndim != 1 or (anchors.size and not np.issubdtype(anchors.dtype, np.integer)):
        raise CacheEntryError(path, f"anchors must be a 1-D integer array, got dtype {anchors.dtype} "
                                    f"shape {anchors.shape}")
    n = len(anchors)
    want = {"pred_R": (n, 3, 3), "pred_c": (n, 3), "true_R": (n, 3, 3), "true_c": (n, 3), "fallback": (n,),
            "fallback_cause": (n,)}
    for key, shape in want.items():
        if arrays[key].shape != shape:
            raise CacheEntryError(path, f"{key} has shape {arrays[key].shape}, expected {shape} for {n} anchors")
    for key in ("pred_R", "pred_c", "true_R", "true_c"):
        a = arrays[key]
        if a.dtype.kind not in "fi":
            raise CacheEntryError(path, f"{key} must hold numbers, got dtype {a.dtype}")
        bad = ~np.isfinite(a.reshape(n, -1)).all(axis=1)
        if bad.any():
            raise CacheEntryError(path, f"{key}: non-finite pose at anchor index {int(np.flatnonzero(bad)[0])}")
    for key in ("pred_R", "true_R"):
        try:
            check_rotations(arrays[key].astype(np.float64), key)
        except ValueError as exc:       # all ones, a reflection, columns not orthonormal
            raise CacheEntryError(path, str(exc)) from None
    if n and arrays["fallback"].dtype != bool:
        raise CacheEntryError(path, f"fallback must be booleans, got dtype {arrays['fallback'].dtype}")
    if n and arrays["fallback_cause"].dtype.kind != "U":
        raise CacheEntryError(path, f"fallback_cause must be strings, got dtype {arrays['fallback_cause'].dtype}")
    return n


def _check_video(path: Path, arrays: dict, video: Video, k: int) -> None:
    """Anchors and targets are frames of ``video`` and the true poses are its poses."""
    anchors = arrays["anchors"].astype(np.int64)
    frames = video.frames
    for what, f in (("anchor", anchors), ("target frame (anchor + k)", anchors + k)):
        bad = ~np.isin(f, frames)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise CacheEntryError(path, f"{what} {int(f[i])} (anchor index {i}) is not a registered frame of "
                                        f"video {video.id}")
    target = np.searchsorted(frames, anchors + k)
    for key, ref in (("true_R", video.poses.R[target]), ("true_c", video.poses.c[target])):
        a = arrays[key].astype(np.float64)
        bad = ~np.isclose(a, ref, rtol=1e-9, atol=1e-12).reshape(len(a), -1).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise CacheEntryError(path, f"{key} at anchor index {i} (frame {int(anchors[i]) + k}) differs from "
                                        f"video {video.id}'s pose of that frame")


def load_prediction(path: Path, video: Video | str | None = None, k: int | None = None,
                    config: dict | None = None) -> Prediction:
    """Read and check one entry (no pickle).

    Parameters
    ----------
    path : Path
        The entry's file.
    video : Video or str, optional
        The video the entry must belong to: its id must equal the stored ``video_id``; with a
        :class:`~egocp.data.Video` the anchors and targets ``anchor + k`` must also be
        registered frames of it and the stored true poses its poses of those frames.
    k : int, optional
        The horizon the entry must have.
    config : dict, optional
        The predictor configuration the entry must have been computed with (compared as
        :func:`config_text`).

    Returns
    -------
    Prediction

    Raises
    ------
    CacheEntryError
        Naming the file and the problem: not a regular file (a symbolic link, a FIFO, a
        device), unreadable (empty, truncated, not an ``.npz``), a missing key, inconsistent
        lengths or dtypes, non-finite poses, matrices that are not rotations, causes that do not
        match the fallback flags, or another video, horizon or configuration than expected.
    """
    path = Path(path)
    arrays = _read(path)
    vid = _scalar_text(path, arrays, "video_id")
    backend = _scalar_text(path, arrays, "backend")
    stored_config = _scalar_text(path, arrays, "config")
    ka = arrays["k"]
    if ka.shape != () or ka.dtype.kind not in "iu" or int(ka) < 1:
        raise CacheEntryError(path, f"k must be one positive integer, got {ka!r}")
    stored_k = int(ka)
    if video is not None:
        want_id = video.id if isinstance(video, Video) else str(video)
        if vid != want_id:
            raise CacheEntryError(path, f"holds video {vid!r}, expected {want_id!r}")
    if k is not None and stored_k != check_horizon(k):
        raise CacheEntryError(path, f"holds horizon k={stored_k}, expected k={int(k)}")
    if config is not None and stored_config != config_text(config):
        raise CacheEntryError(path, f"was computed with configuration {stored_config}, expected "
                                    f"{config_text(config)}")
    _check_arrays(path, arrays)
    if isinstance(video, Video):
        _check_video(path, arrays, video, stored_k)
    try:
        return Prediction(vid, stored_k, arrays["anchors"].copy(),
                          Poses(arrays["pred_R"].astype(np.float64), arrays["pred_c"].astype(np.float64),
                                validate=False),
                          Poses(arrays["true_R"].astype(np.float64), arrays["true_c"].astype(np.float64),
                                validate=False),
                          arrays["fallback"].astype(bool), backend, arrays["fallback_cause"])
    except ValueError as exc:  # causes that contradict the fallback flags, an unknown cause
        raise CacheEntryError(path, str(exc)) from exc
