"""Data: the video model, EPIC-Fields files, trajectory files (TUM, KITTI, EuRoC, Aria MPS,
CSV; :func:`read_trajectory` reads them all), synthetic kitchens.

Everything loads into :class:`Video` / :class:`Participant` with camera-to-world
:class:`egocp.geometry.Poses`; the synthetic kitchens are written in EPIC-Fields layout so
that one loader serves real and synthetic data.
"""

from .epic_fields import read_epic_video, write_epic_fields
from .formats import FORMATS, detect_format, read_aria, read_csv_poses, read_euroc, read_trajectory
from .loader import find_epic_files, load_epic_fields
from .model import Camera, FrameSource, JpegFrames, Participant, Video, frame_name, participant_of
from .synthetic import make_synthetic
from .trajectories import (
    Trajectory,
    associate,
    atomic_write_text,
    read_kitti,
    read_tum,
    write_kitti,
    write_tum,
)

__all__ = [
    "Video", "Participant", "Camera", "FrameSource", "JpegFrames", "frame_name", "participant_of",
    "load_epic_fields", "write_epic_fields", "read_epic_video", "find_epic_files", "make_synthetic",
    "Trajectory", "read_tum", "write_tum", "read_kitti", "write_kitti", "associate", "atomic_write_text",
    "read_trajectory", "detect_format", "read_euroc", "read_aria", "read_csv_poses", "FORMATS",
]
