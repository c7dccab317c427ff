"""Data: trajectory files (TUM, KITTI) and timestamp association.

The EPIC-Fields reader/writer and the synthetic egocentric kitchens join this package in
the data issue; everything is returned as :class:`egocp.geometry.Poses`.
"""

from .trajectories import (
    Trajectory,
    associate,
    atomic_write_text,
    read_kitti,
    read_tum,
    write_kitti,
    write_tum,
)

__all__ = ["Trajectory", "read_tum", "write_tum", "read_kitti", "write_kitti", "associate",
           "atomic_write_text"]
