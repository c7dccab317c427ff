"""Load an EPIC-Fields folder: find the video files, read them, pick each video's frame source.

JPEG frames in EPIC-KITCHENS layout by default; a folder that holds a synthetic set's metadata
(``egocp_synthetic.json``) gets frames rendered on demand where no JPEG is on disk. This module
sits above both :mod:`egocp.data.epic_fields` (the file format) and :mod:`egocp.data.synthetic`
(which writes that format), so neither imports the other's internals.
"""

from __future__ import annotations

import re
from pathlib import Path

from egocp._progress import progress_bar
from egocp.data.epic_fields import VIDEO_FILE, read_epic_video
from egocp.data.model import FrameSource, JpegFrames, Participant, participant_of

__all__ = ["load_epic_fields", "find_epic_files"]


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
    demand where no JPEG is on disk), else None. The generator is imported only for such a
    root (it needs ``egocp[vision]``), so real EPIC-Fields poses load with numpy alone."""
    from egocp.data.synthetic.generate import METADATA_NAME, read_metadata

    return read_metadata(root) if (Path(root) / METADATA_NAME).is_file() else None


def load_epic_fields(root, participants=None, frames_root=None, progress: bool = True) -> dict[str, Participant]:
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
    progress : bool
        A progress bar over the files (folders of more than four videos).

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
    if synthetic is not None:
        from egocp.data.synthetic.generate import SyntheticFrames
    for vid, p in progress_bar(files.items(), total=len(files), desc="EPIC-Fields", unit="video",
                               disable=not progress or len(files) <= 4):
        video = read_epic_video(p, images=source)
        if synthetic is not None:
            video.images = SyntheticFrames(synthetic, video, frames_root)
        grouped.setdefault(participant_of(vid), []).append(video)
    return {pid: Participant(pid, grouped[pid]) for pid in sorted(grouped, key=_natural_key)}
