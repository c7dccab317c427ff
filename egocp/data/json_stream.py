"""The streaming JSON scanner behind :func:`egocp.data.epic_fields.read_epic_video`.

An EPIC-Fields file is mostly ``points`` (the sparse COLMAP cloud), which egocp never needs.
:class:`_Stream` reads a file in chunks, skips any value by counting brackets outside strings
without building it, and parses the ``images`` entries one at a time into growing numpy arrays
(:func:`_parse_images`); :class:`_Diagnosis` turns a malformed entry into an error that names
the file, line and entry.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from egocp.geometry.validation import QUAT_NORM_TOL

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
#: A JSON number (RFC 8259: no '+', no leading zeros, no '.5', '1.' or '1_0', all of which
#: Python's float() would read), or the NaN / Infinity that Python's json writes (read, then
#: refused as non-finite with their frame).
_JSON_NUMBER = re.compile(rb"[ \t\r\n]*(?:-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?|NaN|-?Infinity)"
                          rb"[ \t\r\n]*")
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
        for j, p in enumerate(parts):
            if _JSON_NUMBER.fullmatch(p) is None:
                raise s.error(f"images {name}: value {j + 1} of 7 is not a number: "
                              f"{p.strip().decode('utf-8', 'replace')[:40]!r}", pos)
        row = [float(p) for p in parts]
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
