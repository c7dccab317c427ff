"""The real trajectories of the real-motion arm: which files a folder holds, at what rate, in what unit.

A folder (``--real-data DIR``, default ``shared/data/real`` beside the project folder) holds
one or more *sequences*, each a ground truth and optionally an estimate of the same run:

- ``<name>_groundtruth.<ext>``: the camera-to-world ground truth (TUM, KITTI, EuRoC, Aria or
  any format :func:`egocp.calibrate.steps.read_input` detects); every sequence gets the
  forecasting task (:mod:`egocp.study.real_motion_tasks`);
- ``<name>_estimate.<ext>``, optional: an estimator's poses of the same run, paired with the
  ground truth by nearest timestamp; the sequence then also gets the tracking task.

Where the rate or the format cannot be told from a file (a KITTI file has no timestamps; a
trajectory in millimetres looks like one in metres), a small manifest says so:
``manifest.json`` (a list of objects, or an object of objects keyed by name) or
``manifest.csv`` (a header line), with the fields

=================  ===========================================================================
field              meaning
=================  ===========================================================================
``name``           the sequence's ``<name>`` (required)
``format``         the files' format (:data:`egocp.data.formats.FORMATS`; default ``auto``)
``fps``            frames per second of a file without timestamps (required for ``kitti``)
``length_unit``    ``m`` (default), ``cm`` or ``mm``: converted to metres on reading
``kind``           a free label of the motion (``head``, ``handheld``, ``car``; default ``user``)
``groundtruth``    the ground-truth file, where it is not ``<name>_groundtruth.<ext>``
``estimate``       the estimate file, where it is not ``<name>_estimate.<ext>``
=================  ===========================================================================

Every error is one line naming the file (``manifest.json: entry 2: fps ...``). The project's
own folder of real trajectories needs no manifest: :data:`KNOWN_SEQUENCES` describes its files
(their names predate the convention: the Quest 2 estimate is ``quest2_traj1_estimate.txt``).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["RealSequence", "KNOWN_SEQUENCES", "MANIFEST_NAMES", "MANIFEST_FIELDS", "LENGTH_UNITS",
           "FORECAST_FPS", "read_manifest", "find_sequences", "load_sequence", "default_real_folder"]

#: Manifest file names, tried in this order.
MANIFEST_NAMES = ("manifest.json", "manifest.csv")
#: The manifest's fields (see the module docstring).
MANIFEST_FIELDS = ("name", "format", "fps", "length_unit", "kind", "groundtruth", "estimate")
#: Metres per length unit.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: The rate (frames/s) a timed ground truth is resampled to for the forecasting task.
FORECAST_FPS = 30.0

#: The project's folder of real trajectories (``shared/data/real``): name -> manifest entry.
KNOWN_SEQUENCES = {
    "tum_fr1_xyz": {"groundtruth": "tum_fr1_xyz_groundtruth.txt", "format": "tum", "kind": "handheld",
                    "label": "TUM fr1/xyz (handheld)"},
    "tum_fr2_desk": {"groundtruth": "tum_fr2_desk_groundtruth.txt", "format": "tum", "kind": "handheld",
                     "label": "TUM fr2/desk (handheld)"},
    "quest_traj1": {"groundtruth": "quest_traj1_groundtruth.txt", "estimate": "quest2_traj1_estimate.txt",
                    "format": "tum", "kind": "head", "label": "Quest traj1 (OptiTrack, head trajectory)"},
    "kitti_00": {"groundtruth": "kitti_00_groundtruth.txt", "format": "kitti", "fps": 10.0, "kind": "car",
                 "label": "KITTI 00 (car, 10 frames/s, non-head control)"},
}

_GT_SUFFIX, _EST_SUFFIX = "_groundtruth", "_estimate"


@dataclass(frozen=True)
class RealSequence:
    """One real sequence: its files and how to read them.

    Attributes
    ----------
    name : str
        Short id (``quest_traj1``).
    label : str
        For tables and pages.
    kind : str
        The motion's label (``head``, ``handheld``, ``car``, ``user``).
    groundtruth : Path
    estimate : Path or None
    format : str
        The files' format (``auto``: detected per file).
    fps : float or None
        Frames per second of an untimed file (KITTI); None where the file has timestamps.
    length_unit : str
        A key of :data:`LENGTH_UNITS`.
    """

    name: str
    label: str
    kind: str
    groundtruth: Path
    estimate: Path | None
    format: str = "auto"
    fps: float | None = None
    length_unit: str = "m"

    @property
    def forecast_fps(self) -> float:
        """The rate of the forecasting task: :data:`FORECAST_FPS` for a timed file, the file's
        own rate for an untimed one (KITTI 00 at 10 frames/s)."""
        return FORECAST_FPS if self.fps is None else float(self.fps)


def default_real_folder(project) -> Path:
    """``shared/data/real`` beside the project folder (the default of ``--real-data``)."""
    return Path(project).expanduser().resolve().parent / "shared" / "data" / "real"


def _entry_error(source: str, where: str, message: str) -> ValueError:
    return ValueError(f"{source}: {where}: {message}")


def _check_entry(raw: dict, source: str, where: str) -> dict:
    """One manifest entry, checked: a dict of :data:`MANIFEST_FIELDS` with typed values."""
    from egocp.data.formats import FORMATS

    if not isinstance(raw, dict):
        raise _entry_error(source, where, f"expected an object of fields, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(MANIFEST_FIELDS))
    if unknown:
        raise _entry_error(source, where, f"unknown field {unknown[0]!r} (fields: {', '.join(MANIFEST_FIELDS)})")
    out = {k: (v.strip() if isinstance(v, str) else v) for k, v in raw.items() if v not in (None, "")}
    name = out.get("name")
    if not isinstance(name, str) or not name or "/" in name or "\\" in name:
        raise _entry_error(source, where, f"name: expected a file-name prefix, got {raw.get('name')!r}")
    where = f"{where} ({name})"
    fmt = out.get("format", "auto")
    if fmt not in FORMATS or fmt == "epic":
        raise _entry_error(source, where, f"format: expected one of {', '.join(f for f in FORMATS if f != 'epic')}, "
                                          f"got {fmt!r}")
    out["format"] = fmt
    if "fps" in out:
        try:
            fps = float(out["fps"])
        except (TypeError, ValueError):
            fps = math.nan
        if isinstance(out["fps"], bool) or not math.isfinite(fps) or fps <= 0:
            raise _entry_error(source, where, f"fps: expected a positive number of frames per second, got "
                                              f"{out['fps']!r}")
        out["fps"] = fps
    elif fmt == "kitti":
        raise _entry_error(source, where, "fps: required for format kitti (its files have no timestamps)")
    unit = out.get("length_unit", "m")
    if unit not in LENGTH_UNITS:
        raise _entry_error(source, where, f"length_unit: expected one of {', '.join(LENGTH_UNITS)}, got {unit!r}")
    out["length_unit"] = unit
    for key in ("kind", "groundtruth", "estimate"):
        if key in out and not isinstance(out[key], str):
            raise _entry_error(source, where, f"{key}: expected a string, got {out[key]!r}")
    return out


def read_manifest(folder) -> dict:
    """The manifest of ``folder`` (:data:`MANIFEST_NAMES`), checked: ``{name: entry}``; {} where none.

    Raises
    ------
    ValueError
        One line naming the manifest file: unreadable, not a list or object of entries, an
        entry with an unknown field, a missing name, a repeated name, or a bad format, fps or
        length unit.
    """
    folder = Path(folder)
    for fname in MANIFEST_NAMES:
        path = folder / fname
        if path.is_file():
            break
    else:
        return {}
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{source}: cannot be read ({exc})") from None
    if path.suffix == ".json":
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise ValueError(f"{source}: not valid JSON ({exc})") from None
        if isinstance(data, dict):
            data = [{"name": k, **v} if isinstance(v, dict) else v for k, v in data.items()]
        if not isinstance(data, list):
            raise ValueError(f"{source}: expected a list of entries or an object of entries by name")
    else:
        reader = csv.DictReader(text.splitlines())
        if reader.fieldnames is None or "name" not in [f.strip() for f in reader.fieldnames]:
            raise ValueError(f"{source}: expected a header line naming at least the column 'name'")
        data = [{(k or "").strip(): v for k, v in row.items()} for row in reader]
        for i, row in enumerate(data, 1):
            if None in row.values() or "" in row:
                raise ValueError(f"{source}: entry {i}: not as many values as the header has columns")
    out = {}
    for i, raw in enumerate(data, 1):
        entry = _check_entry(raw, source, f"entry {i}")
        if entry["name"] in out:
            raise ValueError(f"{source}: entry {i}: name {entry['name']!r} is given twice")
        out[entry["name"]] = entry
    return out


def _named(folder: Path, name: str, suffix: str) -> Path | None:
    hits = sorted(p for p in folder.glob(f"{name}{suffix}.*") if p.is_file())
    return hits[0] if hits else None


def find_sequences(folder) -> list[RealSequence]:
    """The sequences of a real-data folder, checked before anything is read.

    :data:`KNOWN_SEQUENCES` whose ground truth is there, then every ``<name>_groundtruth.<ext>``
    (in name order) with its manifest entry where it has one. A manifest entry without a
    ground-truth file, or naming an estimate that is not there, is refused.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    list of RealSequence
        Empty where the folder holds none.

    Raises
    ------
    ValueError
        One line naming the file: the folder is not one, the manifest is bad
        (:func:`read_manifest`) or names a file that is absent.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of real trajectories")
    manifest = read_manifest(folder)
    source = next((str(folder / n) for n in MANIFEST_NAMES if (folder / n).is_file()), str(folder))
    found: dict[str, RealSequence] = {}
    entries = {n: dict(e) for n, e in KNOWN_SEQUENCES.items() if (folder / e["groundtruth"]).is_file()}
    for gt in sorted(folder.glob(f"*{_GT_SUFFIX}.*")):
        name = gt.name[: gt.name.rfind(_GT_SUFFIX)]
        if gt.is_file() and name not in entries:
            entries[name] = {"groundtruth": gt.name}
    for name, entry in manifest.items():
        entries[name] = {**entries.get(name, {}), **entry}
    for name, entry in entries.items():
        gt = folder / entry["groundtruth"] if "groundtruth" in entry else _named(folder, name, _GT_SUFFIX)
        if gt is None or not gt.is_file():
            raise ValueError(f"{source}: sequence {name!r}: no ground-truth file "
                             f"{entry.get('groundtruth', name + _GT_SUFFIX + '.<ext>')} in {folder}")
        est = folder / entry["estimate"] if "estimate" in entry else _named(folder, name, _EST_SUFFIX)
        if est is not None and not est.is_file():
            raise ValueError(f"{source}: sequence {name!r}: estimate file {est.name} not found in {folder}")
        fmt = entry.get("format", "auto")
        fps = entry.get("fps")
        if fmt == "kitti" and fps is None:
            raise ValueError(f"{gt}: a KITTI file has no timestamps: give its fps in {folder / MANIFEST_NAMES[0]}")
        found[name] = RealSequence(name, entry.get("label", name), entry.get("kind", "user"), gt, est, fmt,
                                   None if fps is None else float(fps), entry.get("length_unit", "m"))
    return list(found.values())


def load_sequence(seq: RealSequence):
    """Read a sequence's files: ``(groundtruth, estimate or None)`` as Trajectories in metres and
    seconds (an untimed file's rows at its ``fps``).

    Raises
    ------
    ValueError
        Naming the file: unreadable or malformed, fewer than 2 poses, an untimed file without
        an fps, timestamps that are not finite.
    """
    from egocp.calibrate.steps import read_input, is_timed
    from egocp.data.trajectories import Trajectory
    from egocp.geometry import Poses

    def one(path: Path):
        try:
            traj, fmt = read_input(path, seq.format, option=str(path))
        except ValueError as exc:
            msg = str(exc)
            raise ValueError(msg if str(path) in msg else f"{path}: {msg}") from None
        if len(traj) < 2:
            raise ValueError(f"{path}: {len(traj)} pose(s); a sequence needs at least 2")
        t = traj.timestamps
        if not is_timed(fmt):
            if seq.fps is None:
                raise ValueError(f"{path}: read as {fmt}, which has no timestamps: give the sequence's fps in a "
                                 f"manifest ({', '.join(MANIFEST_NAMES)})")
            t = np.arange(len(traj), dtype=float) / seq.fps
        if not np.all(np.isfinite(t)):
            raise ValueError(f"{path}: a timestamp is not finite")
        scale = LENGTH_UNITS[seq.length_unit]
        poses = traj.poses if scale == 1.0 else Poses(traj.poses.R, traj.poses.c * scale, validate=False)
        return Trajectory(np.asarray(t, dtype=float), poses)

    return one(seq.groundtruth), (None if seq.estimate is None else one(seq.estimate))
