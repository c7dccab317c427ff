"""Data: the video model, EPIC-Fields files, trajectory files (TUM, KITTI, EuRoC, Aria MPS,
CSV; :func:`read_trajectory` reads them all), synthetic kitchens.

Everything loads into :class:`Video` / :class:`Participant` with camera-to-world
:class:`egocp.geometry.Poses`; the synthetic kitchens are written in EPIC-Fields layout so
that one loader serves real and synthetic data.
"""

from egocp._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        'Video': 'egocp.data.model',
        'Participant': 'egocp.data.model',
        'Camera': 'egocp.data.model',
        'FrameSource': 'egocp.data.model',
        'JpegFrames': 'egocp.data.model',
        'frame_name': 'egocp.data.model',
        'participant_of': 'egocp.data.model',
        'load_epic_fields': 'egocp.data.loader',
        'write_epic_fields': 'egocp.data.epic_fields',
        'read_epic_video': 'egocp.data.epic_fields',
        'find_epic_files': 'egocp.data.loader',
        'make_synthetic': 'egocp.data.synthetic',
        'Trajectory': 'egocp.data.trajectories',
        'read_tum': 'egocp.data.trajectories',
        'write_tum': 'egocp.data.trajectories',
        'read_kitti': 'egocp.data.trajectories',
        'write_kitti': 'egocp.data.trajectories',
        'associate': 'egocp.data.trajectories',
        'atomic_write_text': 'egocp.data.trajectories',
        'read_trajectory': 'egocp.data.formats',
        'detect_format': 'egocp.data.formats',
        'read_euroc': 'egocp.data.formats',
        'read_aria': 'egocp.data.formats',
        'read_csv_poses': 'egocp.data.formats',
        'FORMATS': 'egocp.data.formats',
    },
)
