"""Write the synthetic egocentric-kitchen dataset in EPIC-Fields layout.

``make_synthetic(root)`` simulates every participant's recordings (see
:mod:`~egocp.data.synthetic.motion`), removes registration gaps, writes one EPIC-Fields
JSON per video (world-to-camera poses, OPENCV camera) and, with ``render=True``, the RGB
frames as ``<root>/<P01>/rgb_frames/<P01_01>/frame_%010d.jpg``. A metadata file
``egocp_synthetic.json`` beside them records the generator version, seed, units,
per-participant parameters, gap frames, every frame's activity label (run-length coded; for
analysis only, never a model input) and the scene, so that frames not written to disk
are rendered on demand by :class:`SyntheticFrames` with identical results.
"""

from __future__ import annotations

from egocp._extras import needs

needs("cv2", "tqdm", extra="vision", what="egocp.data.synthetic (the synthetic renderer)")   # one line naming the extra, not a bare error

import json
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from egocp.geometry import Poses
from egocp.geometry.validation import check_int
from egocp.data.model import Camera, JpegFrames, Video
from egocp._io import atomic_write_text
from egocp.data.synthetic.motion import FPS, HIGH_GROUP, STYLES, simulate_video
from egocp.data.synthetic.render import KitchenRenderer, RenderSettings
from egocp.data.synthetic.scene import Kitchen, default_kitchen

__all__ = ["make_synthetic", "check_image_size", "MIN_IMAGE_SIDE", "MAX_IMAGE_SIDE", "SyntheticFrames", "METADATA_NAME", "GENERATOR_VERSION", "read_metadata",
           "registration_gaps", "activity_labels", "SCORE_UNIT_MM", "check_existing_set", "remove_stale_set"]

METADATA_NAME = "egocp_synthetic.json"
#: 2.0: head motion calibrated to real recordings (docs/data.md), activities and their labels.
#: 3.0: head turns, gaze shifts and glances slowed so that every participant's p90 angular speed
#: lies within [0.5x, 2x] of a real head-worn trajectory's (Quest traj1's OptiTrack ground truth).
GENERATOR_VERSION = "3.0"
#: Length of one scene unit in millimetres: the poses (camera centres), depths and scores of the
#: synthetic set are in this unit. EPIC-Fields' COLMAP scale is arbitrary; here it is fixed and
#: recorded (``score_unit_mm`` in the metadata), and chosen so that the participants' median
#: const-vel scores at k = 10 fall on the paper's scale (High 70.9-141.1, Low 8.0-34.5) while the
#: motion itself is calibrated in mm and deg/s against real recordings. The scene (``scene`` in
#: the metadata) stays in millimetres.
SCORE_UNIT_MM = 0.5
PARTICIPANTS = tuple(STYLES)


def _camera(image_size) -> Camera:
    w, h = int(image_size[0]), int(image_size[1])
    f = 0.55 * w  # about 85 degrees horizontal field of view
    return Camera(w, h, (f, f, w / 2.0, h / 2.0, 0.0, 0.0, 0.0, 0.0))


def registration_gaps(n: int, angular_speed: np.ndarray, rate: float, rng) -> np.ndarray:
    """Frame indices (sorted) that structure-from-motion failed to register.

    About ``rate * n`` frames: 40% as single dropped frames, the rest as holes of 2-40
    frames, placed preferably where the head turns fast (blurred frames).

    Parameters
    ----------
    n : int
        Frames in the video.
    angular_speed : numpy.ndarray, shape (n,)
        Clean head rotation per frame (rad), used as the failure propensity.
    rate : float
        Fraction of frames to remove (0.01-0.05 in the dataset).
    """
    weight = 1.0 + 4.0 * angular_speed / max(float(angular_speed.max()), 1e-9)
    p = weight / weight.sum()
    target = int(round(rate * n))
    removed = np.zeros(n, dtype=bool)
    while removed.sum() < target:
        start = int(rng.choice(n, p=p))
        length = 1 if rng.uniform() < 0.4 else int(rng.integers(2, 41))
        length = min(length, target - int(removed.sum()))  # never overshoot the rate
        removed[start: min(n, start + length)] = True
        removed[0] = False
    return np.flatnonzero(removed)


#: Smallest and largest frame side (pixels) :func:`make_synthetic` renders: below 32 no feature
#: detector finds enough structure; above 4096 one frame holds more than 16 million pixels.
MIN_IMAGE_SIDE, MAX_IMAGE_SIDE = 32, 4096


def check_image_size(image_size) -> tuple[int, int]:
    """``image_size`` as ``(width, height)`` integers within [:data:`MIN_IMAGE_SIDE`,
    :data:`MAX_IMAGE_SIDE`], or a ``ValueError`` naming ``image_size`` (``egocp synth`` says
    ``--size``)."""
    try:
        w, h = image_size
    except (TypeError, ValueError):
        raise ValueError(f"image_size: expected (width, height) in pixels, got {image_size!r}") from None
    try:
        w, h = check_int(w, "image_size"), check_int(h, "image_size")
    except ValueError:
        raise ValueError(f"image_size: width and height must be whole numbers of pixels, got {image_size!r}") from None
    if not (MIN_IMAGE_SIDE <= w <= MAX_IMAGE_SIDE and MIN_IMAGE_SIDE <= h <= MAX_IMAGE_SIDE):
        raise ValueError(f"image_size: width and height must each lie in [{MIN_IMAGE_SIDE}, {MAX_IMAGE_SIDE}] pixels, "
                         f"got {w} x {h}")
    return w, h


def make_synthetic(root, participants=None, frames: int = 20000, image_size=(228, 128), seed: int = 0,
                   render: bool = True, settings: RenderSettings = RenderSettings(),
                   progress: bool = True) -> Path:
    """Generate the synthetic dataset under ``root``.

    Parameters
    ----------
    root : str or Path
        Output folder (created). Existing files of the same videos are replaced.
    participants : list of str, optional
        Subset of ``P01`` .. ``P12`` (default all twelve).
    frames : int
        Frames per participant (before gaps), split over its 3-5 videos.
    image_size : (int, int)
        Width and height of the frames in pixels, each in [:data:`MIN_IMAGE_SIDE`,
        :data:`MAX_IMAGE_SIDE`] (:func:`check_image_size`).
    seed : int
        Everything (motion, gaps, textures, noise) is deterministic given the seed.
    render : bool
        Write JPEG frames; otherwise only poses (frames then render on demand).
    settings : RenderSettings
        Camera effects.

    Returns
    -------
    Path
        The metadata file.
    """
    root = Path(root)
    chosen = list(PARTICIPANTS) if participants is None else list(participants)
    unknown = [p for p in chosen if p not in STYLES]
    if unknown:
        raise ValueError(f"participants: unknown id(s) {unknown}; the synthetic set has {list(PARTICIPANTS)}")
    frames = check_int(frames, "frames")
    if frames < 200:
        raise ValueError(f"frames: need at least 200 frames per participant, got {frames}")
    seed = check_int(seed, "seed", minimum=0)
    image_size = check_image_size(image_size)
    root.mkdir(parents=True, exist_ok=True)
    from egocp.data.epic_fields import write_epic_fields

    kitchen = default_kitchen(texture_seed=seed)
    camera = _camera(image_size)
    meta = {
        "generator": "egocp.data.synthetic", "generator_version": GENERATOR_VERSION, "seed": int(seed),
        "units": {"length": f"scene unit of {SCORE_UNIT_MM:g} mm (camera centres, depths, scores; the scene "
                            "geometry is in mm)", "rotation": "radian", "time": f"frame at {FPS:g} fps"},
        "score_unit_mm": SCORE_UNIT_MM,
        "fps": FPS, "image_size": [camera.width, camera.height], "camera": camera.to_json(),
        "rendered": bool(render), "render_settings": asdict(settings), "high_group": list(HIGH_GROUP),
        "scene": kitchen.to_json(), "participants": {},
    }
    existing = check_existing_set(root, seed, meta["image_size"])
    if existing is not None:
        meta["participants"].update({k: v for k, v in existing["participants"].items() if k not in chosen})
    renderer = KitchenRenderer(kitchen, camera.width, camera.height, camera.K, settings, seed) if render else None
    videos_out = []
    for pid in tqdm(chosen, desc="synthetic participants", disable=not progress):
        pnum = int(pid[1:])
        rng = np.random.default_rng([seed, pnum])
        style = STYLES[pid]
        n_videos = int(rng.integers(3, 6))
        share = rng.dirichlet(np.full(n_videos, 4.0))
        counts = np.maximum((share * frames).astype(int), 100)
        counts[-1] = max(100, frames - counts[:-1].sum())
        gap_rate = float(rng.uniform(0.01, 0.05))
        info = {"group": "High" if pid in HIGH_GROUP else "Low", "style": style.to_json(),
                "gap_rate": gap_rate, "videos": {}}
        for j, n in enumerate(counts):
            vid = f"{pid}_{j + 1:02d}"
            sim = simulate_video(style, kitchen, int(n), rng, second_style=style.second())
            gaps = registration_gaps(int(n), sim["angular_speed"], gap_rate, rng)
            keep = np.setdiff1d(np.arange(n), gaps)
            frame_numbers = keep + 1  # EPIC frame names are 1-based
            poses = Poses(sim["R"][keep], sim["c"][keep] / SCORE_UNIT_MM, validate=False)
            video = Video(vid, frame_numbers, poses, camera)
            write_epic_fields(root, video)
            info["videos"][vid] = {"index": _video_index(vid), "n_frames": int(n),
                                   "n_registered": int(len(keep)), "gap_frames": (gaps + 1).tolist(),
                                   "walking_fraction": float(sim["walking"].mean()),
                                   "activity_runs": _runs(sim["activity"])}
            videos_out.append(video)
        meta["participants"][pid] = info
    atomic_write_text(root / METADATA_NAME, json.dumps(meta, indent=1) + "\n")
    if render:
        total = sum(len(v) for v in videos_out)
        with tqdm(total=total, desc="rendering frames", disable=not progress) as bar:
            for video in videos_out:
                source = SyntheticFrames(meta, video, frames_root=None, renderer=renderer)
                folder = JpegFrames(root).path(video.id, 1).parent
                folder.mkdir(parents=True, exist_ok=True)
                for f in video.frames:
                    rgb = source.render(int(f))[0]
                    _write_jpeg(folder / f"frame_{int(f):010d}.jpg", rgb)
                    bar.update(1)
    return root / METADATA_NAME


def _runs(labels: np.ndarray) -> list:
    """Run-length code of per-frame labels: ``[[first_frame, last_frame, label], ...]`` (1-based)."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cut = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [labels.size]])
    return [[int(a) + 1, int(b), str(labels[a])] for a, b in zip(starts, ends)]


def activity_labels(meta: dict, video_id: str, frames=None) -> np.ndarray:
    """Activity label of frames of a synthetic video (for analysis only, never a model input).

    Parameters
    ----------
    meta : dict
        The dataset metadata (:func:`read_metadata`).
    video_id : str
    frames : array_like of int, optional
        Frame numbers (1-based); default every frame of the video.

    Returns
    -------
    numpy.ndarray of str, shape (N,)
        ``chopping``, ``stirring``, ... (a station's activity), ``walk`` or ``glance``.
    """
    pid = video_id.split("_")[0]
    try:
        info = meta["participants"][pid]["videos"][video_id]
        runs = info["activity_runs"]
    except KeyError:
        raise KeyError(f"video {video_id}: no activity labels in the synthetic metadata (generator "
                       f"{meta.get('generator_version')}; labels exist from 2.0)") from None
    n = int(info["n_frames"])
    full = np.empty(n, dtype=object)
    for a, b, label in runs:
        full[int(a) - 1: int(b)] = label
    f = np.arange(1, n + 1) if frames is None else np.asarray(frames, dtype=np.int64)
    if f.size and (f.min() < 1 or f.max() > n):
        raise ValueError(f"video {video_id}: frames must lie in 1..{n}")
    return full[f - 1].astype(str)


def _video_index(video_id: str) -> int:
    p, v = video_id.split("_")
    return int(p[1:]) * 100 + int(v)


def _write_jpeg(path: Path, rgb: np.ndarray) -> None:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    if not ok:
        raise OSError(f"could not encode {path}")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(buf.tobytes())
    tmp.replace(path)


def read_metadata(root) -> dict:
    """The ``egocp_synthetic.json`` of a synthetic dataset root."""
    path = Path(root) / METADATA_NAME
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the synthetic metadata ({exc})") from None


def check_existing_set(root, seed: int, image_size=None) -> dict | None:
    """The metadata of the synthetic set already at ``root`` (``None`` where there is none),
    refusing one made with another seed, image size or generator version.

    Adding participants of another seed to such a folder would leave the old videos beside the
    new ones, and a loader would read both.

    Raises
    ------
    ValueError
        Naming ``root``, the seed (or image size) it holds and the one asked for.
    """
    root = Path(root)
    if not (root / METADATA_NAME).is_file():
        return None
    meta = read_metadata(root)
    if meta.get("generator_version") != GENERATOR_VERSION:
        raise ValueError(f"{root}: holds a synthetic set of generator version {meta.get('generator_version')}, "
                         f"not {GENERATOR_VERSION} (another synthetic world); choose another folder or delete "
                         "this one (egocp reproduce replaces its own sets)")
    if meta.get("seed") != int(seed):
        raise ValueError(f"{root}: holds a synthetic set made with seed {meta.get('seed')}, not {seed}; "
                         "choose another folder or delete this one")
    if image_size is not None and list(meta.get("image_size", [])) != list(image_size):
        raise ValueError(f"{root}: holds a synthetic set of image size {meta.get('image_size')}, not "
                         f"{list(image_size)}; choose another folder or delete this one")
    return meta


def remove_stale_set(root) -> bool:
    """Delete a synthetic set of another generator version at ``root``; ``True`` if one was removed.

    Only what the generator wrote is removed: the metadata, each listed video's EPIC-Fields
    JSON and its ``<participant>/rgb_frames/<video>`` folder. Used for the sets that
    ``egocp reproduce`` and the notebooks generate themselves (``data/synthetic/<profile>``),
    which are derived data: a new generator makes another world, never to be mixed with the old.
    """
    import shutil

    root = Path(root)
    if not (root / METADATA_NAME).is_file():
        return False
    meta = read_metadata(root)
    if meta.get("generator_version") == GENERATOR_VERSION:
        return False
    for pid, info in meta.get("participants", {}).items():
        for vid in info.get("videos", {}):
            (root / f"{vid}.json").unlink(missing_ok=True)
            shutil.rmtree(root / pid / "rgb_frames" / vid, ignore_errors=True)
    (root / METADATA_NAME).unlink()
    return True


_RENDERERS: dict = {}


def _renderer_for(meta: dict) -> KitchenRenderer:
    key = (meta["seed"], tuple(meta["image_size"]), json.dumps(meta["render_settings"], sort_keys=True))
    if key not in _RENDERERS:
        cam = Camera.from_json(meta["camera"])
        _RENDERERS[key] = KitchenRenderer(Kitchen.from_json(meta["scene"]), cam.width, cam.height, cam.K,
                                          RenderSettings(**meta["render_settings"]), meta["seed"])
    return _RENDERERS[key]


class SyntheticFrames:
    """Frames of one synthetic video: read from disk when present, otherwise rendered.

    Rendering uses only what the dataset stores (the scene in the metadata and the video's
    registered poses), so on-demand frames equal the written ones up to JPEG compression.
    Motion blur uses the previous registered frame when it is the adjacent one, else the
    next one, else none.

    Parameters
    ----------
    meta : dict
        The dataset metadata (:func:`read_metadata`).
    video : Video
        The video (frames and poses).
    frames_root : str or Path, optional
        Where JPEG frames may exist (EPIC-KITCHENS layout); ``None`` always renders.
    """

    def __init__(self, meta: dict, video: Video, frames_root=None, renderer: KitchenRenderer | None = None):
        self.meta, self.video = meta, video
        self.disk = JpegFrames(Path(frames_root)) if frames_root is not None else None
        self._renderer = renderer
        self.video_index = _video_index(video.id)

    def __getstate__(self):
        # the renderer (textures, ray tables) is rebuilt on demand in the receiving process
        state = dict(self.__dict__)
        state["_renderer"] = None
        return state

    @property
    def renderer(self) -> KitchenRenderer:
        if self._renderer is None:
            self._renderer = _renderer_for(self.meta)
        return self._renderer

    def _neighbour(self, i: int):
        f = self.video.frames
        if i > 0 and f[i - 1] == f[i] - 1:
            return i - 1
        if i + 1 < len(f) and f[i + 1] == f[i] + 1:
            return i + 1
        return None

    @property
    def unit_mm(self) -> float:
        """Millimetres per scene unit of the poses (``score_unit_mm``; 1 before generator 2.0)."""
        return float(self.meta.get("score_unit_mm", 1.0))

    def render(self, frame: int):
        """``(rgb (H, W, 3) uint8, depth (H, W) float32)`` of a registered frame.

        The depth is the z-depth in the set's scene units (:attr:`unit_mm` mm each), the
        unit of the poses, so that depth and poses agree.
        """
        i = self.video.index_of(frame)
        P = self.video.poses
        u = self.unit_mm
        j = self._neighbour(i)
        prev = (None, None) if j is None else (P.R[j], P.c[j] * u)
        rgb, depth_mm = self.renderer.render(P.R[i], P.c[i] * u, self.video_index, int(frame), prev[0], prev[1])
        return rgb, depth_mm / np.float32(u)

    def read(self, video_id: str, frame: int) -> np.ndarray:
        if video_id != self.video.id:
            raise KeyError(f"this frame source serves video {self.video.id}, not {video_id}")
        if self.disk is not None:
            path = self.disk.path(video_id, frame)
            if path.is_file():
                return self.disk.read(video_id, frame)
        return self.render(frame)[0]

    def depth(self, video_id: str, frame: int) -> np.ndarray:
        """Metric z-depth (H, W) float32 in scene units of a registered frame (always rendered)."""
        if video_id != self.video.id:
            raise KeyError(f"this frame source serves video {self.video.id}, not {video_id}")
        return self.render(frame)[1]

    def render_with_depth(self, video_id: str, frame: int):
        """``(rgb, depth)`` from one rendering, or ``None`` where the frame's JPEG is on disk
        (:class:`~egocp.data.model.DepthFrameSource`)."""
        if video_id != self.video.id:
            raise KeyError(f"this frame source serves video {self.video.id}, not {video_id}")
        if self.disk is not None and self.disk.path(video_id, frame).is_file():
            return None
        return self.render(frame)
