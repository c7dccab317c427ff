"""EPIC-Fields camera files: a streaming reader, a folder loader and a writer.

Format (DESIGN §6), one JSON file per video, ``P01_01.json``::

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
import math
import re
from pathlib import Path

import numpy as np

from ..geometry import Poses
from ..geometry.validation import QUAT_NORM_TOL
from .._io import atomic_write
from .model import Camera, FrameSource, JpegFrames, Participant, Video, frame_name, participant_of

__all__ = ["read_epic_video", "load_epic_fields", "write_epic_fields", "find_epic_files",
           "frame_number"]

#: Bytes read from the file at a time.
CHUNK_SIZE = 64 * 1024

#: Bytes of a skipped value scanned per numpy pass (bounds the scanner's temporaries).
_SCAN_BLOCK = 16 * 1024

#: An ``images`` entry longer than this (unparsed bytes ahead) is malformed, not unfinished.
_MAX_ENTRY_BYTES = 256 * 1024

#: Files that hold a video: ``P<digits>_<digits>.json``.
VIDEO_FILE = re.compile(r"P[0-9]+_[0-9]+\.json")

_FRAME_NAME = re.compile(r"frame_([0-9]{10})\.jpg")

# -- byte-level patterns (on bytes, so that a multi-byte UTF-8 character never matters:
# none of its bytes is ASCII) ------------------------------------------------------------
_WS = re.compile(rb"[ \t\r\n]*")
_STR = rb'"([^"\\]*(?:\\.[^"\\]*)*)"'
_STRING = re.compile(_STR, re.S)
#: The rest of an open string, up to (not including) its closing quote or a lone
#: backslash at the end of the buffer.
_STRING_BODY = re.compile(rb'[^"\\]*(?:\\.[^"\\]*)*', re.S)
_SCALAR = re.compile(rb"[^,\]}\s]*")
_FLAT_LIST = rb"\[([^\[\]{}\"]*)\]"
_FLAT_LIST_RE = re.compile(_FLAT_LIST)
_FLAT_BODY = re.compile(rb"[^\[\]{}\"]*")
#: One entry of the dict form: ``"name": [7 numbers]`` and the delimiter after it.
_DICT_ENTRY = re.compile(rb"[ \t\r\n]*" + _STR + rb"[ \t\r\n]*:[ \t\r\n]*" + _FLAT_LIST
                         + rb"[ \t\r\n]*([,}])", re.S)
#: One entry of the list form: ``[7 numbers, "name"]`` and the delimiter after it.
_LIST_ENTRY = re.compile(rb"[ \t\r\n]*\[([^\[\]{}\"]*)" + _STR + rb"[ \t\r\n]*\][ \t\r\n]*([,\]])",
                         re.S)
_KEY = re.compile(rb"[ \t\r\n]*" + _STR + rb"[ \t\r\n]*:[ \t\r\n]*", re.S)

#: +1 for an opening bracket, -1 for a closing one, 0 otherwise (indexed by byte value).
_DEPTH_STEP = np.zeros(256, dtype=np.int8)
_DEPTH_STEP[[ord("["), ord("{")]] = 1
_DEPTH_STEP[[ord("]"), ord("}")]] = -1

_QUOTE, _BACKSLASH = ord('"'), ord("\\")


def frame_number(name: str) -> int | None:
    """Video frame number of an EPIC-KITCHENS frame name (``frame_0000000042.jpg -> 42``).

    Returns ``None`` for any other name (exactly ten digits are required).
    """
    m = _FRAME_NAME.fullmatch(name)
    return int(m.group(1)) if m else None


def _decode_string(raw: bytes) -> str:
    """The text of a JSON string body (between the quotes), escapes resolved."""
    if b"\\" not in raw:
        return raw.decode("utf-8", errors="replace")
    return json.loads(b'"' + raw + b'"')


class _Stream:
    """A JSON byte stream read in chunks: a buffer, a read position and error helpers.

    ``buf[pos:]`` is the unconsumed data; :meth:`fill` drops the consumed part and appends
    the next chunk, so at most one chunk plus one unfinished token is held.
    """

    def __init__(self, path: Path, fh, chunk_size: int):
        self.path, self.fh, self.chunk_size = path, fh, chunk_size
        self.buf = b""
        self.pos = 0
        self.base = 0  # file offset of buf[0]
        self.eof = False

    # buffer ---------------------------------------------------------------------------
    def fill(self) -> bool:
        """Append the next chunk (keeping ``buf[pos:]``); False at end of file."""
        if self.eof:
            return False
        chunk = self.fh.read(self.chunk_size)
        if not chunk:
            self.eof = True
            return False
        tail = self.buf[self.pos:] if self.pos < len(self.buf) else b""
        self.base += self.pos
        self.buf = b""  # release the old buffer before building the new one
        self.buf = tail + chunk if tail else chunk
        self.pos = 0
        return True

    def skip_ws(self) -> int | None:
        """Skip whitespace; the next byte (not consumed) or None at end of file."""
        while True:
            self.pos = _WS.match(self.buf, self.pos).end()
            if self.pos < len(self.buf):
                return self.buf[self.pos]
            if not self.fill():
                return None

    def match(self, pattern: re.Pattern, limit: int = _MAX_ENTRY_BYTES):
        """Match ``pattern`` at the read position, reading more while it is unfinished.

        Returns the match (not consumed), or None when it cannot match: malformed data
        (more than ``limit`` bytes ahead and still no match) or the end of the file.
        """
        while True:
            m = pattern.match(self.buf, self.pos)
            if m is not None:
                return m
            if len(self.buf) - self.pos > limit or not self.fill():
                return None

    # errors ---------------------------------------------------------------------------
    def offset(self, pos: int | None = None) -> int:
        """File offset of buffer position ``pos`` (default: the read position)."""
        return self.base + (self.pos if pos is None else pos)

    def line_at(self, offset: int) -> int:
        """1-based line number of a file offset (re-reads the file: error path only)."""
        lines, done = 1, 0
        with open(self.path, "rb") as fh:
            while done < offset:
                block = fh.read(min(CHUNK_SIZE, offset - done))
                if not block:
                    break
                lines += block.count(b"\n")
                done += len(block)
        return lines

    def error(self, message: str, pos: int | None = None, offset: int | None = None) -> ValueError:
        """``ValueError("path:line: message")`` for a buffer position or a file offset."""
        line = self.line_at(self.offset(pos) if offset is None else offset)
        return ValueError(f"{self.path}:{line}: {message}")

    def snippet(self, n: int = 60) -> str:
        return repr(self.buf[self.pos:self.pos + n].decode("utf-8", errors="replace"))

    # values ---------------------------------------------------------------------------
    def read_key(self) -> str:
        """Read an object key and the colon after it."""
        m = self.match(_KEY)
        if m is None:
            d = _Diagnosis(self, "")
            d.string("a quoted key")
            d.char(b":", "':' after the key")
            raise self.error(f"malformed JSON: expected a quoted key and ':' at {self.snippet()}")
        self.pos = m.end()
        return _decode_string(m.group(1))

    def skip_value(self, what: str, capture: bool = False) -> bytes | None:
        """Skip one JSON value without building it; its bytes when ``capture``.

        Containers are skipped by counting brackets outside strings (numpy over blocks of
        :data:`_SCAN_BLOCK` bytes, :mod:`re` inside strings, escapes honoured); strings
        and scalars by :mod:`re`. Reaching the end of the file inside the value is an error.
        """
        first = self.skip_ws()
        if first is None:
            raise self.error(f"unexpected end of file: expected the value of {what!r} (truncated JSON)")
        pieces = []
        start = self.pos
        if first in b"[{":
            done = self._scan_container
        elif first == _QUOTE:
            self.pos += 1
            done = self._scan_string
        else:
            done = self._scan_scalar
        state = {"depth": 0, "in_string": False}
        while not done(state):
            if capture:
                pieces.append(self.buf[start:self.pos])
            if not self.fill():
                if first not in b"[{\"" and self.pos > start:
                    break  # a number at the very end of the file (malformed, caught later)
                raise self.error(f"unexpected end of file inside the value of {what!r} (truncated JSON)")
            start = self.pos
        if capture:
            pieces.append(self.buf[start:self.pos])
            return b"".join(pieces)
        return None

    def _scan_string(self, state) -> bool:
        """Advance through an open string; True once its closing quote is consumed."""
        end = _STRING_BODY.match(self.buf, self.pos).end()
        if end < len(self.buf) and self.buf[end] == _QUOTE:
            self.pos = end + 1
            return True
        self.pos = end  # at the end of the buffer or before a lone trailing backslash
        return False

    def _scan_scalar(self, state) -> bool:
        self.pos = _SCALAR.match(self.buf, self.pos).end()
        return self.pos < len(self.buf)

    def _scan_container(self, state) -> bool:
        """Advance through an array/object; True once its closing bracket is consumed."""
        buf, n = self.buf, len(self.buf)
        while self.pos < n:
            if state["in_string"]:
                if not self._scan_string(state):
                    return False
                state["in_string"] = False
                continue
            stop = min(n, self.pos + _SCAN_BLOCK)
            quote = buf.find(b'"', self.pos, stop)
            end = stop if quote < 0 else quote
            if end > self.pos:
                depth = state["depth"]
                step = _DEPTH_STEP[np.frombuffer(buf, dtype=np.uint8, count=end - self.pos,
                                                 offset=self.pos)]
                if depth <= end - self.pos:  # the value can only close within reach
                    level = np.cumsum(step, dtype=np.int16)  # |level| <= _SCAN_BLOCK < 2**15
                    closed = level <= -depth
                    i = int(closed.argmax())
                    if closed[i]:
                        self.pos += i + 1
                        return True
                    state["depth"] = depth + int(level[-1])
                else:
                    state["depth"] = depth + int(step.sum(dtype=np.int64))
                self.pos = end
            if quote >= 0:
                state["in_string"] = True
                self.pos = quote + 1
        return False


def _grow(arr: np.ndarray) -> np.ndarray:
    new = np.empty((2 * len(arr),) + arr.shape[1:], dtype=arr.dtype)
    new[:len(arr)] = arr
    return new


def _parse_images(s: _Stream) -> tuple[np.ndarray, np.ndarray]:
    """Parse the ``images`` value entry by entry.

    Returns
    -------
    frames : numpy.ndarray of int64, shape (N,)
        Frame numbers in file order.
    vals : numpy.ndarray of float64, shape (N, 7)
        ``[qw, qx, qy, qz, tx, ty, tz]`` rows (quaternion norms checked, not yet normalised).
    """
    first = s.skip_ws()
    if first == ord("{"):
        pattern, close, as_list = _DICT_ENTRY, ord("}"), False
    elif first == ord("["):
        pattern, close, as_list = _LIST_ENTRY, ord("]"), True
    elif first is None:
        raise s.error("unexpected end of file: expected the value of 'images' (truncated JSON)")
    else:
        raise s.error(f"'images' must be an object {{name: [qw, qx, qy, qz, tx, ty, tz]}} or a list "
                      f"of [qw, qx, qy, qz, tx, ty, tz, name], got {s.snippet()}")
    s.pos += 1
    frames = np.empty(1024, dtype=np.int64)
    vals = np.empty((1024, 7), dtype=np.float64)
    n = 0
    if s.skip_ws() == close:
        s.pos += 1
        return frames[:0].copy(), vals[:0].copy()
    while True:
        m = s.match(pattern)
        if m is None:
            raise _images_entry_error(s, as_list)
        if as_list:
            numbers, raw_name, delim = m.group(1), m.group(2), m.group(3)
            numbers = numbers.rstrip()
            if numbers and not numbers.endswith(b","):
                raise s.error("'images' list entry: expected [qw, qx, qy, qz, tx, ty, tz, name], got "
                              f"{s.snippet()}", m.start(1))
            numbers = numbers[:-1]
        else:
            raw_name, numbers, delim = m.group(1), m.group(2), m.group(3)
        name = _decode_string(raw_name)
        pos = m.start(1)
        frame = frame_number(name)
        if frame is None:
            raise s.error(f"images: frame name {name!r} is not of the form frame_%010d.jpg", pos)
        parts = numbers.split(b",") if numbers.strip() else []
        if len(parts) != 7:
            raise s.error(f"images {name}: expected 7 values [qw, qx, qy, qz, tx, ty, tz], "
                          f"got {len(parts)}", pos)
        try:
            row = [float(p) for p in parts]
        except ValueError:
            raise s.error(f"images {name}: not a number in [{numbers.decode('utf-8', 'replace')}]",
                          pos) from None
        if not all(map(math.isfinite, row)):
            raise s.error(f"images {name}: non-finite value in {row}", pos)
        norm = math.sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2] + row[3] * row[3])
        if abs(1.0 - norm) > QUAT_NORM_TOL:
            raise s.error(f"images {name}: quaternion norm {norm:.6g} is outside "
                          f"1 +- {QUAT_NORM_TOL:g}", pos)
        if n == len(frames):
            frames, vals = _grow(frames), _grow(vals)
        frames[n] = frame
        vals[n] = row
        n += 1
        s.pos = m.end()
        if delim[0] == close:
            break
    if n < len(frames):  # trim the spare capacity (at most as large as the data)
        frames, vals = frames[:n].copy(), vals[:n].copy()
    return frames, vals


class _Diagnosis:
    """Step-by-step re-check of data that a pattern refused, for a precise error.

    Runs only on the error path. Each ``expect`` step either advances or raises: "unexpected
    end of file (truncated JSON)" when the data ends before the step, "malformed JSON"
    otherwise, with the line of the offending byte.
    """

    def __init__(self, s: _Stream, where: str):
        self.s, self.where, self.p = s, where, s.pos

    def _fail(self, expected: str):
        s, p = self.s, self.p
        if p >= len(s.buf):
            raise s.error(f"unexpected end of file{self.where}: expected {expected} (truncated JSON)", p)
        got = s.buf[p:p + 30].decode("utf-8", "replace")
        raise s.error(f"malformed JSON{self.where}: expected {expected}, got {got!r}", p)

    def ws(self):
        self.p = _WS.match(self.s.buf, self.p).end()

    def char(self, chars: bytes, expected: str):
        self.ws()
        if self.p >= len(self.s.buf) or self.s.buf[self.p] not in chars:
            self._fail(expected)
        self.p += 1

    def string(self, expected: str) -> str:
        self.ws()
        if self.p >= len(self.s.buf) or self.s.buf[self.p] != _QUOTE:
            self._fail(expected)
        m = _STRING.match(self.s.buf, self.p)
        if m is None:
            self.p = len(self.s.buf)
            self._fail(f"the end of {expected}")
        self.p = m.end()
        return _decode_string(m.group(1))

    def numbers(self, expected: str):
        """Skip the numbers of a flat list; the next byte must be a quote or ']'."""
        self.p = _FLAT_BODY.match(self.s.buf, self.p).end()
        if self.p >= len(self.s.buf):
            self._fail(expected)


def _images_entry_error(s: _Stream, as_list: bool) -> ValueError:
    """The most specific error for an ``images`` entry that does not parse."""
    d = _Diagnosis(s, " in 'images'")
    shape = "an entry [qw, qx, qy, qz, tx, ty, tz, name]" if as_list else "a quoted frame name"
    try:
        if as_list:
            d.char(b"[", shape)
            d.numbers(shape)
            name = d.string(f"{shape} (the frame name last)")
            d.where = f" in images {name}"
            d.char(b"]", "']' after the frame name")
            d.char(b",]", "',' or ']'")
        else:
            name = d.string(shape)
            d.where = f" in images {name}"
            d.char(b":", "':'")
            d.char(b"[", "a list of 7 numbers [qw, qx, qy, qz, tx, ty, tz]")
            d.numbers("']'")
            d.char(b"]", "a list of 7 numbers [qw, qx, qy, qz, tx, ty, tz]")
            d.char(b",}", "',' or '}'")
    except ValueError as exc:
        return exc
    return s.error(f"malformed 'images' entry at {s.snippet()}")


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
        norm outside ``1 +- 1e-3`` (normalised within it), a frame registered twice.

    Notes
    -----
    Memory: the file is read in :data:`CHUNK_SIZE` chunks; ``points`` and other unknown
    keys are skipped without being built. The peak is about twice the returned poses'
    memory plus a few chunks, whatever the file's size.
    """
    path = Path(path)
    with open(path, "rb", buffering=0) as fh:
        s = _Stream(path, fh, CHUNK_SIZE)
        s.fill()
        if s.buf.startswith(b"\xef\xbb\xbf"):
            s.pos = 3
        first = s.skip_ws()
        if first is None:
            raise ValueError(f"{path}: empty file (expected an EPIC-Fields JSON object)")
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


# -- folders ------------------------------------------------------------------------------

def _natural_key(name: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"([0-9]+)", name)]


def find_epic_files(root) -> dict[str, Path]:
    """The video files under ``root``: ``P<digits>_<digits>.json`` directly in it or in
    one level of subfolders (per-participant folders), keyed by video id in id order.

    Raises
    ------
    ValueError
        If the same video id is found twice.
    """
    root = Path(root)
    found: dict[str, Path] = {}
    for pattern in ("P*_*.json", "*/P*_*.json"):
        for p in root.glob(pattern):
            if not VIDEO_FILE.fullmatch(p.name) or not p.is_file():
                continue
            if p.stem in found:
                raise ValueError(f"{root}: video {p.stem} found twice: {found[p.stem]} and {p}")
            found[p.stem] = p
    return {k: found[k] for k in sorted(found, key=_natural_key)}


def _frame_source(root, frames_root) -> FrameSource:
    """The frame source of the videos loaded from ``root``: JPEGs under ``frames_root``
    in EPIC-KITCHENS layout (``<frames_root>/<P01>/rgb_frames/<P01_01>/frame_%010d.jpg``)."""
    return JpegFrames(Path(frames_root))


def _synthetic_metadata(root: Path) -> dict | None:
    """The synthetic dataset's metadata when ``root`` holds one (frames then render on
    demand where no JPEG is on disk), else None."""
    from .synthetic.generate import METADATA_NAME, read_metadata

    return read_metadata(root) if (Path(root) / METADATA_NAME).is_file() else None


def load_epic_fields(root, participants=None, frames_root=None) -> dict[str, Participant]:
    """Load every EPIC-Fields video file under ``root``, grouped by participant.

    Parameters
    ----------
    root : str or Path
        Folder with ``P01_01.json``-style files, flat or in per-participant subfolders.
    participants : str or iterable of str, optional
        Participant ids to load (``"P01"`` or ``["P01", "P07"]``); default all.
    frames_root : str or Path, optional
        Root of the RGB frames in EPIC-KITCHENS layout; default ``root``. Frames are read
        lazily by :meth:`Video.image`. For the synthetic dataset (a root with
        ``egocp_synthetic.json``) frames missing on disk are rendered on demand.

    Returns
    -------
    dict of str to Participant
        Participants in id order, each with its videos in id order (see
        :func:`read_epic_video` for units and shapes).

    Raises
    ------
    ValueError
        If ``root`` does not exist or holds no video files, if a requested participant
        has no files (naming it and the root), or for any file :func:`read_epic_video`
        refuses.
    """
    from tqdm.auto import tqdm

    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"EPIC-Fields root {root} does not exist or is not a folder")
    files = find_epic_files(root)
    if not files:
        raise ValueError(f"EPIC-Fields root {root} holds no video files (P<digits>_<digits>.json)")
    if participants is not None:
        wanted = [participants] if isinstance(participants, str) else list(participants)
        have = {participant_of(v) for v in files}
        missing = [p for p in wanted if p not in have]
        if missing:
            raise ValueError(f"participant(s) {', '.join(missing)}: no video files under {root} "
                             f"(found {', '.join(sorted(have, key=_natural_key))})")
        keep = set(wanted)
        files = {v: p for v, p in files.items() if participant_of(v) in keep}
    frames_root = root if frames_root is None else frames_root
    source = _frame_source(root, frames_root)
    synthetic = _synthetic_metadata(root)
    grouped: dict[str, list] = {}
    for vid, p in tqdm(files.items(), total=len(files), desc="EPIC-Fields", unit="video",
                       disable=len(files) <= 4):
        video = read_epic_video(p, images=source)
        if synthetic is not None:
            from .synthetic import SyntheticFrames

            video.images = SyntheticFrames(synthetic, video, frames_root)
        grouped.setdefault(participant_of(vid), []).append(video)
    return {pid: Participant(pid, grouped[pid]) for pid in sorted(grouped, key=_natural_key)}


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
