"""Trajectory file formats, format detection and one reader for them all.

:func:`read_trajectory` reads any of :data:`FORMATS` into a :class:`Trajectory`
(timestamps in seconds or frame numbers, camera-to-world :class:`~egocp.geometry.Poses`);
:func:`detect_format` tells the format from the file's first line where that is
unambiguous. The conventions, as each ecosystem writes its files:

=========  ==========================  ==================  ============  ==========  ===================
format     layout                      pose direction      units         quaternion  timestamps
=========  ==========================  ==================  ============  ==========  ===================
``tum``    ``t tx ty tz qx qy qz qw``  camera-to-world     metres        x, y, z, w  seconds
           a line, ``#`` comments
``kitti``  12 values a line: the row-  camera-to-world     metres        (matrix)    none: frame index
           major 3x4 ``[R | t]``                                                     0..N-1
``euroc``  CSV, header ``#timestamp    body-to-world       metres        w, x, y, z  nanoseconds (read
           [ns], p_RS_R_x [m], ...,    (``T_RS``: sensor                             as seconds)
           q_RS_w [], ...``; 17        S = IMU body, R =
           columns (ground truth) or   world)
           8 (pose only)
``aria``   Project Aria MPS            device-to-world     metres        x, y, z, w  ``tracking_timestamp_us``,
           ``closed_loop_trajectory``  ``T_world_device``                            device clock, µs (read
           ``.csv``, 28 named columns  (open loop:                                   as seconds)
           (or ``open_loop_``)         ``T_odometry_device``)
``csv``    any delimited table with a  camera-to-world     the file's    chosen      chosen column and
           header; columns chosen by                                     columns     ``time_unit``, or
           name (read_csv_poses)                                                     frame index
``epic``   EPIC-Fields JSON (one       stored world-to-    COLMAP's      w, x, y, z  frame number
           video)                      camera, read as     (arbitrary
                                       camera-to-world     per video)
=========  ==========================  ==================  ============  ==========  ===================

Notes per format:

* EuRoC MAV (``state_groundtruth_estimate0/data.csv``, ``vicon0/data.csv``): ``p_RS_R`` is
  the position of the sensor body S in the world R and ``q_RS`` the rotation from S to R,
  so a row is a body-to-world pose with the body's position as centre. The body is the IMU,
  not a camera: a camera's pose needs the extrinsics ``T_BS`` of the dataset's
  ``sensor.yaml``. Columns are found by name (a trailing unit in brackets is ignored), so
  the 17-column ground truth and the 8-column pose files read alike; the header is required.
* Aria MPS (``closed_loop_trajectory.csv``): the pose of the *device* frame (Aria's
  device frame, not the RGB camera's) in the world; columns found by name in any order;
  ``graph_uid`` (a string) names the world frame a row is expressed in: a file mixing
  several is refused unless one is chosen (``read_aria(path, graph_uid=...)``). The other
  columns (UTC time, velocities, gravity, ``quality_score``, ECEF pose) are read past.
* Aria MPS ``open_loop_trajectory.csv`` (the visual-inertial odometry, IMU rate): the same
  layout in the *odometry* frame, ``{tx,ty,tz,qx,qy,qz,qw}_odometry_device`` with
  ``session_uid`` naming the odometry frame instead of ``graph_uid``. It is accurate over short
  spans and drifts over long ones: score it against the closed loop with a relative pose error
  (``egocp calibrate --relation relative``). The reader tells the two from the header.
* Timestamps given in integer nanoseconds or microseconds are converted to seconds exactly
  rounded (``1403636579763555584`` ns becomes the float nearest ``1403636579.763555584``),
  never through a float of the raw count (which loses up to 128 ns).

Every reader refuses malformed input with the file and line (``path:line: ...``): a row of
the wrong width, a value that is not a plain decimal or scientific number (``1_0``, which
Python's ``float`` accepts, is refused), a non-finite value, a quaternion whose norm is
outside ``1 +- 1e-3`` (normalised within it). Text is UTF-8 (a leading byte-order mark is
accepted; other bytes are refused naming the file and line); a file without a single pose is
refused naming the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from egocp._read import open_regular
from egocp.data.epic_fields import read_epic_video
from egocp.data.model import frame_name
from egocp.data.tables import POSE_ROLES as _POSE_ROLES
from egocp.data.tables import _UNIT, _header_names, _read_table, _trajectory
from egocp.data.trajectories import _NUMBER, Trajectory, _check_centres, _no_poses, _text_lines, read_kitti, read_tum

__all__ = ["FORMATS", "TIME_UNITS", "CSV_ROLES", "read_trajectory", "detect_format", "read_euroc",
           "read_aria", "read_csv_poses", "read_csv_columns", "read_epic", "parse_columns"]

#: The formats :func:`read_trajectory` knows ("auto": :func:`detect_format`).
FORMATS = ("auto", "tum", "kitti", "euroc", "aria", "csv", "epic")

#: Time units of a ``csv`` timestamp column: the power of ten per second.
TIME_UNITS = {"s": 0, "ms": 3, "us": 6, "ns": 9}

#: The roles a ``csv`` column can take: time (optional), camera centre, quaternion w-x-y-z.
CSV_ROLES = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")

#: EuRoC's column names (without their units) for each role.
_EUROC_COLUMNS = {"t": "timestamp", "x": "p_RS_R_x", "y": "p_RS_R_y", "z": "p_RS_R_z",
                  "qw": "q_RS_w", "qx": "q_RS_x", "qy": "q_RS_y", "qz": "q_RS_z"}

#: Aria MPS closed-loop trajectory column names for each role.
_ARIA_COLUMNS = {"t": "tracking_timestamp_us", "x": "tx_world_device", "y": "ty_world_device",
                 "z": "tz_world_device", "qw": "qw_world_device", "qx": "qx_world_device",
                 "qy": "qy_world_device", "qz": "qz_world_device"}

#: Aria MPS open-loop (odometry) trajectory column names for each role, and of each kind of
#: Aria file the column naming its frame.
_ARIA_OPEN_COLUMNS = {"t": "tracking_timestamp_us", **{r: c.replace("_world_", "_odometry_")
                                                         for r, c in _ARIA_COLUMNS.items() if r != "t"}}
_ARIA_FRAME_COLUMN = {"closed": "graph_uid", "open": "session_uid"}

# --- the readers ----------------------------------------------------------------------------


def read_euroc(path) -> Trajectory:
    """Read a EuRoC MAV pose CSV (``state_groundtruth_estimate0/data.csv`` or ``vicon0/data.csv``).

    The header ``#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [],
    q_RS_x [], q_RS_y [], q_RS_z [], ...`` is required (17 columns in the ground truth, 8 in
    pose-only files; other columns are read past).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Trajectory
        Timestamps in seconds (from integer nanoseconds, correctly rounded); body-to-world
        poses (the IMU body S in the world R): ``R = R(q_RS)``, centre ``p_RS_R`` in metres.

    Raises
    ------
    ValueError
        ``path:line:`` for a missing header or column, a row of the wrong width, a value that
        is not a plain number or not finite, a quaternion norm outside ``1 +- 1e-3``;
        ``path:`` for text that is not UTF-8 or holds no pose.
    """
    path = Path(path)
    cols, names, lines = _read_table(path, _EUROC_COLUMNS, "EuRoC")
    return _trajectory(cols, names, lines, path, TIME_UNITS["ns"])


def _aria_kind(path: Path) -> str:
    """``open`` where the header of an Aria MPS file names ``*_odometry_device`` columns (an
    ``open_loop_trajectory.csv``) and none of the world frame's, else ``closed``."""
    for _, line in _text_lines(path):
        if line.strip():
            plain = {_UNIT.sub("", n) for n in _header_names(line.strip())[0]}
            odometry = any(n.endswith("_odometry_device") for n in plain)
            return "open" if odometry and not any(n.endswith("_world_device") for n in plain) else "closed"
    return "closed"


def read_aria(path, graph_uid: str | None = None) -> Trajectory:
    """Read a Project Aria MPS ``closed_loop_trajectory.csv`` or ``open_loop_trajectory.csv``.

    Columns are found by name, in any order: ``tracking_timestamp_us``, and
    ``tx_world_device``, ``ty_world_device``, ``tz_world_device``, ``qx_world_device``,
    ``qy_world_device``, ``qz_world_device``, ``qw_world_device`` and (where present)
    ``graph_uid`` in a closed-loop file, ``{tx,ty,tz,qx,qy,qz,qw}_odometry_device`` and
    ``session_uid`` in an open-loop file (told apart by the header); the other columns
    (UTC time, velocities, gravity, quality) are read past.

    Parameters
    ----------
    path : str or Path
    graph_uid : str, optional
        Keep only the rows of this frame: a ``graph_uid`` of a closed-loop file, a
        ``session_uid`` of an open-loop one. Default: all rows, which must then share one
        (poses of different frames cannot be compared).

    Returns
    -------
    Trajectory
        Timestamps in seconds of the device clock (from ``tracking_timestamp_us``, correctly
        rounded); device-to-world poses ``T_world_device`` (closed loop) or device-to-odometry
        poses ``T_odometry_device`` (open loop), centres in metres.

    Raises
    ------
    ValueError
        ``path:line:`` for a missing column, a row of the wrong width, a value that is not a
        plain number or not finite, a quaternion norm outside ``1 +- 1e-3``, rows of more
        than one frame without a choice (the values and their counts are listed);
        ``path:`` for text that is not UTF-8, holds no pose, or no row of ``graph_uid``.
    """
    path = Path(path)
    kind = _aria_kind(path)
    frame = _ARIA_FRAME_COLUMN[kind]
    wanted = {**(_ARIA_OPEN_COLUMNS if kind == "open" else _ARIA_COLUMNS), "graph": frame}
    cols, names, lines = _read_table(path, wanted, "Aria MPS", text_roles=("graph",),
                                     optional=("graph",))
    if "graph" in cols:
        uids = np.array(cols.pop("graph"), dtype=object)
        names.pop("graph")
        if graph_uid is not None:
            keep = np.flatnonzero(uids == graph_uid)
            if len(keep) == 0:
                seen = ", ".join(sorted(set(uids))[:5])
                raise ValueError(f"{path}: no row has {frame} {graph_uid!r} (the file has: {seen})")
            cols = {r: [v[i] for i in keep] for r, v in cols.items()}
            lines = lines[keep]
        else:
            values, first, counts = np.unique(uids, return_index=True, return_counts=True)
            if len(values) > 1:
                order = np.argsort(first)
                desc = ", ".join(f"{values[i]!r} ({counts[i]} rows)" for i in order[:5])
                what = "world" if kind == "closed" else "odometry"
                raise ValueError(
                    f"{path}:{lines[first[order[1]]]}: the rows are in {len(values)} {what} frames "
                    f"({frame} {desc}); choose one (--graph-uid, or read_aria(path, graph_uid=...))")
    elif graph_uid is not None:
        raise ValueError(f"graph_uid: {path} has no {frame} column to select {graph_uid!r} by")
    return _trajectory(cols, names, lines, path, TIME_UNITS["us"])


def parse_columns(columns) -> dict[str, str]:
    """The column mapping of a ``csv`` file: role -> column name.

    Parameters
    ----------
    columns : mapping or str
        ``{"t": "timestamp", "x": "tx", ...}`` or the same as a string
        ``"t=timestamp,x=tx,y=ty,z=tz,qw=qw,qx=qx,qy=qy,qz=qz"`` (roles in any order, spaces
        around names ignored). Roles: :data:`CSV_ROLES`; ``x y z qw qx qy qz`` are required,
        ``t`` is optional (without it the poses are timed by row index).

    Returns
    -------
    dict
        Role -> column name, in :data:`CSV_ROLES` order.

    Raises
    ------
    ValueError
        Naming ``columns``: an unknown or repeated role, a missing required role, an empty
        name, one column given to two roles, an entry without ``=``.

    Examples
    --------
    >>> parse_columns("qw=w, qx=x_q, qy=y_q, qz=z_q, x=px, y=py, z=pz")["qw"]
    'w'
    """
    if isinstance(columns, str):
        spec: dict[str, str] = {}
        for entry in columns.split(","):
            if not entry.strip():
                continue
            role, eq, name = entry.partition("=")
            role = role.strip()
            if not eq:
                raise ValueError(f"columns: expected role=column entries, got {entry.strip()!r} "
                                 f"(roles: {', '.join(CSV_ROLES)})")
            if role in spec:
                raise ValueError(f"columns: role {role!r} given twice")
            spec[role] = name.strip()
    elif isinstance(columns, Mapping):
        spec = {str(k).strip(): v for k, v in columns.items()}
    else:
        raise ValueError(f"columns: expected a mapping or a 'role=column,...' string, "
                         f"got {type(columns).__name__}")
    unknown = [r for r in spec if r not in CSV_ROLES]
    if unknown:
        raise ValueError(f"columns: unknown role {unknown[0]!r} (roles: {', '.join(CSV_ROLES)})")
    missing = [r for r in _POSE_ROLES if r not in spec]
    if missing:
        raise ValueError(f"columns: no column given for {', '.join(missing)} "
                         f"(required: {', '.join(_POSE_ROLES)}; t optional)")
    for role, name in spec.items():
        if not isinstance(name, str) or not name.strip():
            raise ValueError(f"columns: role {role!r} needs a column name, got {name!r}")
    by_name: dict[str, str] = {}
    for role in CSV_ROLES:
        if role in spec:
            name = spec[role].strip()
            if name in by_name:
                raise ValueError(f"columns: column {name!r} given for both {by_name[name]} and {role}")
            by_name[name] = role
    return {role: spec[role].strip() for role in CSV_ROLES if role in spec}


def read_csv_poses(path, columns, time_unit: str = "s") -> Trajectory:
    """Read camera-to-world poses from a delimited table with a header, columns chosen by name.

    The first non-blank line is the header (a leading ``#`` is dropped); its delimiter
    (comma, else tab, else semicolon, else whitespace) splits every row; later ``#`` lines
    are comments. A name matches a header entry exactly, or with the entry's trailing unit in
    brackets left out (``p_x`` matches ``p_x [m]``).

    Parameters
    ----------
    path : str or Path
    columns : mapping or str
        Role -> column name, see :func:`parse_columns`: ``x y z`` the camera centre,
        ``qw qx qy qz`` the camera-to-world rotation as a quaternion, ``t`` (optional) the
        time. A world-to-camera file reads as ``Trajectory(t, poses.inverse())`` after this.
    time_unit : {"s", "ms", "us", "ns"}
        Unit of the ``t`` column; converted to seconds (integer counts correctly rounded).

    Returns
    -------
    Trajectory
        Timestamps in seconds (or row indices 0..N-1 without ``t``); poses with centres in
        the file's units.

    Raises
    ------
    ValueError
        Naming ``columns`` or ``time_unit`` for a bad spec; ``path:line:`` for a missing
        column, a row of the wrong width, a value that is not a plain number or not finite,
        a quaternion norm outside ``1 +- 1e-3``; ``path:`` for text that is not UTF-8 or
        holds no pose.
    """
    return read_csv_columns(path, columns, (), time_unit)[0]


def read_csv_columns(path, columns, extra, time_unit: str = "s") -> tuple[Trajectory, dict[str, np.ndarray]]:
    """Read poses as :func:`read_csv_poses` does and, from the same rows in the same read, further
    columns as text (a group column such as 7-Scenes' ``seq``).

    Parameters
    ----------
    path : str or Path
    columns : mapping or str
        The pose columns (:func:`parse_columns`).
    extra : sequence of str
        Names of further header columns, kept as the text of their cells (strings, integers:
        any values).
    time_unit : {"s", "ms", "us", "ns"}

    Returns
    -------
    trajectory, values : Trajectory, dict of str to numpy.ndarray
        The poses of :func:`read_csv_poses`, and for each name of ``extra`` its cells, shape
        (N,), one per pose and in the same order.

    Raises
    ------
    ValueError
        As :func:`read_csv_poses`; a column of ``extra`` absent from the header is refused as
        ``path:line: the CSV header has no column ...`` with the header's columns listed.
    """
    path = Path(path)
    spec = parse_columns(columns)
    if time_unit not in TIME_UNITS:
        raise ValueError(f"time_unit: expected one of {', '.join(TIME_UNITS)}, got {time_unit!r}")
    roles = {f"extra:{name}": str(name) for name in extra}
    cols, names, lines = _read_table(path, {**spec, **roles}, "CSV", text_roles=tuple(roles))
    values = {roles[r]: np.array(cols.pop(r), dtype=str) for r in roles}
    for r in roles:
        names.pop(r)
    return _trajectory(cols, names, lines, path, TIME_UNITS[time_unit]), values


def read_epic(path) -> Trajectory:
    """One EPIC-Fields video file as a trajectory timed by frame number.

    Parameters
    ----------
    path : str or Path
        ``<video id>.json`` (see :func:`egocp.data.read_epic_video`).

    Returns
    -------
    Trajectory
        Timestamps: the registered frame numbers (float, gaps kept); camera-to-world poses
        in the reconstruction's COLMAP units.

    Raises
    ------
    ValueError
        The reader's errors (:func:`~egocp.data.read_epic_video`); a file whose ``images``
        is empty ("no images"); a camera centre beyond ``MAX_COORDINATE`` (naming the frame).
    """
    video = read_epic_video(path)
    if len(video.frames) == 0:
        raise ValueError(f"{path}: no images: its 'images' holds no registered frame, so there is no pose "
                         "to read (a video whose reconstruction registered nothing)")
    _check_centres(video.poses.c, path, [f"frame {frame_name(f)}" for f in video.frames])
    return Trajectory(video.frames.astype(np.float64), video.poses)


# --- detection and the one entry point ---------------------------------------------------------

_ARIA_MARKERS = frozenset({"tracking_timestamp_us", "tx_world_device", "qw_world_device"})


def _header_kind(names: list[str]) -> str | None:
    """``aria``/``euroc`` for a header naming their columns (even some: the reader then says
    which column is missing), else None."""
    plain = {_UNIT.sub("", n) for n in names}
    if plain & _ARIA_MARKERS or any(n.endswith(("_world_device", "_odometry_device")) for n in plain):
        return "aria"
    if "p_RS_R_x" in plain or "q_RS_w" in plain:
        return "euroc"
    return None


def detect_format(path, time_unit: str | None = None) -> str:
    """The format of a trajectory file, told from its first line where unambiguous.

    Rules, on the first non-blank line (``#`` comment lines skipped, except a EuRoC header):

    * the file starts with ``{`` (after a BOM and whitespace): ``epic`` (EPIC-Fields JSON);
      one that starts with ``[`` (a JSON list) is refused as such;
    * a header naming ``tracking_timestamp_us`` or a ``*_world_device`` or ``*_odometry_device``
      column: ``aria`` (closed- or open-loop);
    * a header naming ``p_RS_R_x`` or ``q_RS_w`` (EuRoC writes it as a ``#`` line):
      ``euroc``;
    * 8 plain numbers: ``tum``; 12 plain numbers: ``kitti``.

    Parameters
    ----------
    path : str or Path

    time_unit : str, optional
        The unit the caller will read the first column in (``ns``, ``us``, ``ms``, ``s``):
        where it is not seconds, an 8-number line with a large first value is TUM in that unit.

    Returns
    -------
    str
        One of ``tum``, ``kitti``, ``euroc``, ``aria``, ``epic``.

    Raises
    ------
    ValueError
        Naming the file (and line) where the format is ambiguous (another header: pass
        ``--format csv`` with ``--columns``; another count of numbers, or an 8-number line
        whose first value is too large for seconds, as headerless EuRoC rows in nanoseconds:
        pass ``--format``), where the file holds no pose or is not UTF-8 text.
    """
    path = Path(path)
    with open_regular(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    if head.lstrip().startswith(b"{"):
        return "epic"
    if head.lstrip().startswith(b"["):
        raise ValueError(f"{path}: a JSON list at the top level; an EPIC-Fields file is one JSON object "
                         "{\"camera\": ..., \"images\": ..., \"points\": ...} (a list of [qw, qx, qy, qz, tx, ty, "
                         "tz, name] entries goes under its \"images\" key)")
    choices = "pass --format with one of tum, kitti, euroc, aria, csv, epic"
    for no, line in _text_lines(path):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            kind = _header_kind(_header_names(text)[0])
            if kind is not None:
                return kind
            continue                                   # a comment (TUM writes them)
        parts = text.replace(",", " ").split()
        if all(_NUMBER.fullmatch(p) for p in parts):
            if len(parts) == 8:
                if abs(float(parts[0])) >= 1e12 and time_unit in (None, "s"):
                    raise ValueError(
                        f"{path}:{no}: 8 numbers but the first ({parts[0]}) is too large for TUM "
                        f"seconds (nanoseconds?); pass --format tum --time-unit ns (or us, ms)")
                return "tum"
            if len(parts) == 12:
                return "kitti"
            raise ValueError(f"{path}:{no}: cannot tell the format from a line of {len(parts)} "
                             f"numbers (TUM has 8, KITTI 12; EuRoC and Aria files need their "
                             f"header line); {choices}")
        kind = _header_kind(_header_names(text)[0])
        if kind is not None:
            return kind
        raise ValueError(f"{path}:{no}: a header that is neither Aria MPS nor EuRoC: "
                         f"{text[:80]!r}; pass --format csv with --columns naming the columns")
    raise _no_poses(path)


def read_trajectory(path, fmt: str = "auto", columns=None, time_unit: str | None = None) -> Trajectory:
    """Read a trajectory file of any of :data:`FORMATS`.

    Parameters
    ----------
    path : str or Path
    fmt : {"auto", "tum", "kitti", "euroc", "aria", "csv", "epic"}
        ``auto``: :func:`detect_format`, or ``csv`` where ``columns`` is given.
    columns : mapping or str, optional
        The ``csv`` column mapping (:func:`parse_columns`); only for ``csv``.
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the ``csv`` time column (default seconds); only for ``csv`` (the other
        formats fix their units, see the module docstring).

    Returns
    -------
    Trajectory
        Timestamps in seconds (frame numbers for ``kitti``, ``epic`` and an untimed
        ``csv``); camera-to-world poses (body/device-to-world for ``euroc``/``aria``).

    Raises
    ------
    ValueError
        Naming ``fmt``, ``columns`` or ``time_unit`` where they do not fit together; the
        reader's errors (``path:line: ...``) otherwise.
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    path = Path(path)
    if fmt == "auto":
        fmt = "csv" if columns is not None else detect_format(path)
    if fmt != "csv":
        if columns is not None:
            raise ValueError(f"columns: only for the csv format, not {fmt} ({path})")
        if time_unit is not None:
            raise ValueError(f"time_unit: only for the csv format; {fmt} fixes its own unit ({path})")
    if fmt == "tum":
        return read_tum(path)
    if fmt == "kitti":
        return read_kitti(path)
    if fmt == "euroc":
        return read_euroc(path)
    if fmt == "aria":
        return read_aria(path)
    if fmt == "epic":
        return read_epic(path)
    if columns is None:
        raise ValueError(f"columns: the csv format needs the column mapping, e.g. "
                         f"'t=timestamp,x=tx,y=ty,z=tz,qw=qw,qx=qx,qy=qy,qz=qz' ({path})")
    return read_csv_poses(path, columns, time_unit or "s")
