"""EPIC-Fields camera files: a streaming reader, a folder loader and a writer.

Format (docs/data.md), one JSON file per video, ``P01_01.json``::

    {"camera": {"model": "OPENCV", "width": 456, "height": 256,
                "params": [fx, fy, cx, cy, k1, k2, p1, p2]},
     "images": {"frame_0000000001.jpg": [qw, qx, qy, qz, tx, ty, tz], ...},
     "points": [[x, y, z, r, g, b], ...]}

Poses are world-to-camera as COLMAP stores them (``R_cw`` as a w-first quaternion and
``t_cw``); egocp converts them to camera-to-world, ``R_wc = R_cw^T`` and
``c = -R_cw^T t_cw`` (:meth:`egocp.geometry.Poses.from_w2c`). ``images`` may also be a
list of ``[qw, qx, qy, qz, tx, ty, tz, "frame_0000000001.jpg"]``. Keys may come in any
order. Registered frames are a subset of the video's frames; gaps are kept as gaps.

Why a hand-written streaming reader
-----------------------------------
A real file is mostly ``points`` (the sparse COLMAP cloud; tens to hundreds of MB), which
egocp never needs. ``json.load`` would build every point as Python floats (about 30 times
the file's size in memory). :func:`read_epic_video` reads the file in 64 KiB chunks, skips
``points`` (and any other unknown key) by counting brackets outside strings without
building anything, parses ``camera`` with :mod:`json`, and parses ``images`` one entry at
a time into growing numpy arrays. Its peak memory is about twice the memory of the poses it
returns plus a few chunks (a 20 MB file with 2000 frames loads under 3x the poses' memory;
see ``tests/test_epic_fields.py``).

The skipped values are checked for balanced brackets and closed strings only; their
content is not validated (a ``points`` entry with a typo inside is not an error).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from egocp.geometry import Poses
from egocp._io import atomic_write
from egocp._read import open_regular
from egocp.data.json_stream import CHUNK_SIZE, VIDEO_FILE, _parse_images, _Stream, frame_number
from egocp.data.model import Camera, FrameSource, Video, frame_name

__all__ = ["read_epic_video", "write_epic_fields", "frame_number", "VIDEO_FILE"]


def read_epic_video(path, images: FrameSource | None = None) -> Video:
    """Read one EPIC-Fields video file, streaming past ``points``.

    Parameters
    ----------
    path : str or Path
        ``<video id>.json``; the video id is the file stem.
    images : FrameSource, optional
        Where the video's RGB frames come from (attached to the result).

    Returns
    -------
    Video
        ``frames`` (N,) int64 registered frame numbers, sorted, gaps kept; ``poses``
        camera-to-world (``R_wc`` (N, 3, 3), centres ``c`` (N, 3) in the reconstruction's
        arbitrary per-video COLMAP units); ``camera`` the OPENCV intrinsics (pixels) or
        None when the file has no ``camera``.

    Raises
    ------
    ValueError
        Naming the file (``path:line:``) and, where there is one, the frame: malformed or
        truncated JSON, a missing ``images`` key, a frame name that is not
        ``frame_%010d.jpg``, an entry without 7 values, a non-finite value, a quaternion
        norm outside ``1 +- 1e-3`` (normalised within it), a frame registered twice, a top
        level that is a JSON list rather than an object.
    egocp._read.NotRegularFileError
        Where ``path`` is a FIFO, socket, device or folder (refused before anything is read).

    Notes
    -----
    Memory: the file is read in :data:`CHUNK_SIZE` chunks; ``points`` and other unknown
    keys are skipped without being built. The peak is about twice the returned poses'
    memory plus a few chunks, whatever the file's size.
    """
    path = Path(path)
    with open_regular(path, "rb", buffering=0) as fh:   # a FIFO or device is refused, never read
        s = _Stream(path, fh, CHUNK_SIZE)
        s.fill()
        if s.buf.startswith(b"\xef\xbb\xbf"):
            s.pos = 3
        first = s.skip_ws()
        if first is None:
            raise ValueError(f"{path}: empty file (expected an EPIC-Fields JSON object)")
        if first == ord("["):
            raise s.error("expected a JSON object {'camera', 'images', 'points'}, got a JSON list at the top level "
                          "(an EPIC-Fields file is one object; a list of [qw, qx, qy, qz, tx, ty, tz, name] entries "
                          "goes under its 'images' key)")
        if first != ord("{"):
            raise s.error(f"expected a JSON object {{'camera', 'images', 'points'}}, got {s.snippet()}")
        s.pos += 1
        camera = frames = vals = None
        seen = set()
        if s.skip_ws() == ord("}"):
            s.pos += 1
        else:
            while True:
                s.skip_ws()
                key_at = s.offset()
                key = s.read_key()
                if key in ("camera", "images") and key in seen:
                    raise s.error(f"key {key!r} appears twice", offset=key_at)
                seen.add(key)
                if key == "images":
                    frames, vals = _parse_images(s)
                elif key == "camera":
                    camera = _read_camera(s, s.skip_value(key, capture=True), key_at)
                else:
                    s.skip_value(key)
                nxt = s.skip_ws()
                if nxt == ord(","):
                    s.pos += 1
                    continue
                if nxt == ord("}"):
                    s.pos += 1
                    break
                if nxt is None:
                    raise s.error("unexpected end of file: expected ',' or '}' (truncated JSON)")
                raise s.error(f"malformed JSON: expected ',' or '}}' after {key!r}, got {s.snippet(20)}")
        if s.skip_ws() is not None:
            raise s.error(f"extra data after the JSON object: {s.snippet(20)}")
        del s
    if frames is None:
        raise ValueError(f"{path}: no 'images' key (the registered frames and their poses)")

    if len(frames) > 1 and not bool((np.diff(frames) > 0).all()):
        order = np.argsort(frames, kind="stable")
        frames, vals = frames[order], vals[order]
        del order
        dup = np.flatnonzero(np.diff(frames) == 0)
        if dup.size:
            name = frame_name(frames[dup[0]])
            lines = ", ".join(map(str, _lines_with(path, f'"{name}"'.encode())))
            raise ValueError(f"{path}: frame {name} is registered twice in 'images' (lines {lines})")
    q, t = vals[:, :4], vals[:, 4:]
    q /= np.linalg.norm(q, axis=1)[:, None]
    poses = Poses.from_w2c(q, t, name=str(path))
    del q, t, vals
    return Video(path.stem, frames, poses, camera=camera, images=images)


def _lines_with(path: Path, needle: bytes, most: int = 2) -> list[int]:
    """Line numbers (1-based) of the first ``most`` occurrences of ``needle`` (error path)."""
    found, line, tail = [], 1, b""
    with open(path, "rb") as fh:
        while len(found) < most:
            block = fh.read(CHUNK_SIZE)
            if not block:
                break
            data = tail + block
            start = 0
            while len(found) < most:
                i = data.find(needle, start)
                if i < 0:
                    break
                found.append(line + data.count(b"\n", 0, i))
                start = i + len(needle)
            keep = min(len(data) - start, len(needle) - 1)
            line += data.count(b"\n", 0, len(data) - keep)
            tail = data[len(data) - keep:]
    return found


def _read_camera(stream: _Stream, raw: bytes, offset: int) -> Camera | None:
    """The ``camera`` value (its raw bytes, found at file ``offset``) as a Camera."""
    try:
        d = json.loads(raw)
    except ValueError as exc:
        raise stream.error(f"malformed JSON in 'camera' ({exc})", offset=offset) from None
    if d is None:
        return None
    try:
        return Camera.from_json(d)
    except ValueError as exc:
        raise stream.error(str(exc), offset=offset) from None


# -- writing ------------------------------------------------------------------------------

def write_epic_fields(root, video: Video, points=None, images_format: str = "dict") -> Path:
    """Write a video as ``root/<video.id>.json`` in EPIC-Fields format, atomically.

    Parameters
    ----------
    root : str or Path
        Output folder (created if missing).
    video : Video
        Frames and camera-to-world poses; written as world-to-camera
        ``[qw, qx, qy, qz, tx, ty, tz]`` (``qw >= 0``) with ``repr`` precision, so reading
        the file back gives the same poses to about 1e-15.
    points : array_like, shape (M, 6), optional
        ``[x, y, z, r, g, b]`` rows for ``points`` (default ``[]``); integer arrays are
        written as integers.
    images_format : {"dict", "list"}
        ``images`` as ``{name: [7 values]}`` or as a list of ``[7 values, name]``.

    Returns
    -------
    Path
        The written file. It is written to a temporary file in ``root`` and renamed, so an
        interrupted write never leaves half a file.
    """
    if images_format not in ("dict", "list"):
        raise ValueError(f"images_format: expected 'dict' or 'list', got {images_format!r}")
    frames = np.asarray(video.frames)
    if len(frames) and (frames.min() < 0 or frames.max() >= 10 ** 10):
        raise ValueError(f"video {video.id}: frame numbers must lie in [0, 1e10) for frame_%010d.jpg")
    q, t = video.poses.to_w2c()
    vals = np.concatenate([q, t], axis=1)
    if not np.isfinite(vals).all():
        i = int(np.flatnonzero(~np.isfinite(vals).all(axis=1))[0])
        raise ValueError(f"video {video.id}: non-finite pose at frame {frames[i]}")
    if points is None:
        pts = np.zeros((0, 6))
    else:
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 6:
            raise ValueError(f"points: expected shape (M, 6) [x, y, z, r, g, b], got {pts.shape}")
        if pts.dtype.kind == "f" and not np.isfinite(pts).all():
            raise ValueError("points: non-finite value")
        if pts.dtype.kind not in "fiu":
            pts = pts.astype(np.float64)

    path = Path(root) / f"{video.id}.json"

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write("{")
            if video.camera is not None:
                fh.write(f'"camera": {json.dumps(video.camera.to_json())},\n')
            as_dict = images_format == "dict"
            fh.write('"images": ' + ("{" if as_dict else "["))
            for i, (f, row) in enumerate(zip(frames.tolist(), vals.tolist())):
                nums = ", ".join(map(repr, row))  # repr: the shortest exact decimal
                entry = f'"{frame_name(f)}": [{nums}]' if as_dict else f'[{nums}, "{frame_name(f)}"]'
                fh.write((",\n" if i else "\n") + entry)
            fh.write(("\n" if len(vals) else "") + ("}" if as_dict else "]"))
            fh.write(',\n"points": [')
            block = 20000
            for i in range(0, len(pts), block):
                text = json.dumps(pts[i:i + block].tolist())[1:-1].replace("], [", "],\n[")
                fh.write(("\n" if i == 0 else ",\n") + text)
            fh.write("\n]}\n" if len(pts) else "]}\n")

    atomic_write(path, write)
    return path
