"""Depth + PnP predictor (``"monodepth2"``): a metric relative pose from one depth map.

For an anchor frame ``i`` and horizon ``k``:

1. depth of frame ``i`` (:class:`MonoDepth2Network`, :class:`SimulatedDepth` or
   :class:`ExactDepth`);
2. feature matches ``i -> i + k`` with a matcher of :mod:`egocp.predictors.matching` (the
   ``features``/``match`` protocol that :func:`~egocp.predictors.matching.match_frames`
   uses; SIFT + ratio test by default), each frame's features computed once; a private
   OpenCV SIFT matcher stands in if that module cannot be imported;
3. each match of frame ``i`` lifted to 3-D with frame ``i``'s depth and intrinsics
   (undistorted ray times z-depth, inverse depth interpolated bilinearly; points on
   occlusion edges of the depth are dropped);
4. ``cv2.solvePnPRansac(objectPoints, imagePoints, K, dist, params=cv2.UsacParams())``
   (OpenCV's USAC overload, checked against OpenCV 5.1: it takes no ``flags``, USAC fixes its
   own minimal and non-minimal solvers; the random state is seeded for reproducibility),
   then a Levenberg-Marquardt refinement on the inliers (``cv2.solvePnPRefineLM``);
5. the predicted pose ``T_{i+k} = T_i · rel`` (:func:`egocp.geometry.compose`).

Pose conventions
----------------
PnP returns ``(R_ba, t_ba)`` that maps points from frame ``i``'s camera coordinates into
frame ``i + k``'s camera, ``X_b = R_ba X_a + t_ba``: the *world-to-camera* transform of frame
``i + k`` with frame ``i``'s camera as the world. egocp poses are camera-to-world, so the
relative motion is its inverse, ``rel = (R_ba^T, -R_ba^T t_ba)`` (the rotation of camera
``b`` and its centre, both expressed in camera ``a``), and ``T_{i+k} = compose(T_i, rel)``.

Pixel coordinates: matches are in the convention of the intrinsics (COLMAP and the
synthetic renderer: the centre of the top-left pixel at ``(0.5, 0.5)``), as the matchers
of :mod:`egocp.predictors.matching` return them; a depth map's element ``[r, c]`` is the
pixel centred at ``(c + 0.5, r + 0.5)``, so depth is sampled at ``(x - 0.5, y - 0.5)``.

Metric scale
------------
Monocular depth has an unknown scale (MonoDepth2 learns depth up to scale; the simulated
depth carries an unknown per-video factor), and the PnP translation inherits it. It is
recovered causally, as monocular visual odometry does, from the known past motion. At each
frame ``g`` its own depth and the matches ``g -> g - m`` (a past frame, ``m = scale_lag`` or
the largest registered lag below it) give by PnP the past camera's centre in depth units,
``d_g = ||t_past||``; the known poses give the same displacement in scene units,
``w_g = ||c_g - c_{g-m}||``. The scale at anchor ``i`` pools the frames of a causal window,
``s_i = sum_g w_g / sum_g d_g`` over registered ``g`` in ``(i - scale_window, i]`` whose
PnP succeeded, and multiplies the forward translation. Pooling is needed because egocentric
video is mostly head rotation with little translation: a single frame's baseline (a few mm
when the head is still) measures the scale only as noise, whereas the sum is dominated by the
frames that really moved. Only poses and images up to frame ``i`` enter (frame ``i + k`` is
never looked at). The price of pooling is that a per-image scale change of the depth (the
network's) is averaged over the window instead of cancelled per frame; the simulated
depth's scale is per video, so nothing is lost there. Where no frame of the window has a
usable past PnP the anchor falls back to const-vel. ``scale="none"`` keeps the depth's own
units (for :class:`ExactDepth`, whose depth is metric; ``scale="auto"`` picks that for
metric sources and ``"causal"`` otherwise).

Failures are never dropped: where matching, lifting, PnP (fewer than ``min_inliers``
inliers) or the scale fail, the anchor gets the const-vel prediction, ``fallback=True`` and
its ``fallback_cause`` (:data:`~egocp.predictors.base.FALLBACK_CAUSES`), the first step that
failed:

- ``no_scale``: no frame of the scale window has a usable past motion (checked first: the
  forward PnP is not even tried then);
- ``few_matches``: fewer matches ``i -> i + k`` than ``min_inliers``;
- ``no_depth_points``: fewer than ``min_inliers`` of them lift to 3-D (invalid depth,
  occlusion edges);
- ``pnp_failed``: ``solvePnPRansac`` found no pose;
- ``few_inliers``: it did, with fewer than ``min_inliers`` inliers.

:meth:`MonoDepth2Predictor.predict_many` computes each frame's depth at most once (the
anchors', plus registered non-anchor frames of the scale window) and each frame's features
once (LRU caches over the sliding window of frames ``i - m .. i + max(k)``), and reuses them
across horizons; :meth:`~MonoDepth2Predictor.predict` is ``predict_many`` with one horizon,
and both give identical numbers (the prediction cache relies on it).
"""

from __future__ import annotations

from egocp._extras import needs

needs("cv2", "torch", "tqdm", extra="vision", what="egocp.predictors.depth")   # one line naming the extra, not a bare error

import dataclasses
import hashlib
import os
import zlib
from collections import OrderedDict
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from egocp.data.model import Video, has_depth
from egocp.geometry import Poses, compose
from egocp.predictors.base import (CAUSE_DTYPE, Prediction, Predictor, check_anchor_stride, check_horizon, estimate_or_fallback,
                   thin_anchors, valid_anchors)
from egocp.predictors.const_vel import ConstantVelocity
from egocp.predictors.matching import make_matcher
from egocp.predictors.two_view import _edge_strength, lift_points, solve_pnp

__all__ = ["MonoDepth2Predictor", "MonoDepth2Network", "SimulatedDepth", "ExactDepth", "DepthSource",
           "DEFAULT_WEIGHTS_DIR", "default_weights_dir", "lift_points", "solve_pnp", "renderer_depth"]

#: Environment variable naming the folder with MonoDepth2's ``encoder.pth`` and ``depth.pth``.
WEIGHTS_ENV = "EGOCP_MONODEPTH2_DIR"
#: Folder used when neither ``weights_dir`` nor :data:`WEIGHTS_ENV` is given.
DEFAULT_WEIGHTS_DIR = Path("~/.cache/egocp/monodepth2")


def default_weights_dir() -> Path:
    """``$EGOCP_MONODEPTH2_DIR`` or ``~/.cache/egocp/monodepth2``."""
    return Path(os.environ.get(WEIGHTS_ENV, str(DEFAULT_WEIGHTS_DIR))).expanduser()


def _video_key(video_id: str) -> int:
    """A stable integer of a video id (Python's ``hash`` is salted per process)."""
    return zlib.crc32(video_id.encode("utf-8"))


# -- depth sources --------------------------------------------------------------------------
class DepthSource:
    """Something with ``depth(video, frame) -> (H, W) float32`` (z-depth along the optical axis).

    Attributes
    ----------
    backend : str
        Reported as :attr:`Prediction.backend`.
    metric : bool
        Whether the depth is in the video's pose units (no scale recovery needed).
    """

    backend = "depth"
    metric = False

    def depth(self, video: Video, frame: int) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def config(self) -> dict:
        return {"source": self.backend}


def _depth_source(video: Video):
    """The video's frame source where it provides metric depth, else a ValueError that says
    what to use instead."""
    src = video.images
    src = getattr(src, "inner", src)  # the predictor's frame cache wraps the source
    if not has_depth(src):
        kind = "no image source" if src is None else f"a {type(src).__name__} image source"
        raise ValueError(
            f"video {video.id}: renderer depth needs a synthetic video (a frame source with depth, such as "
            f"the SyntheticFrames that load_epic_fields gives for a synthetic root), but it has {kind}; on "
            f"real frames use the MonoDepth2 network (depth='network' with encoder.pth and depth.pth in "
            f"{default_weights_dir()} or weights_dir=...)")
    return src


def renderer_depth(video: Video, frame: int) -> np.ndarray:
    """The synthetic renderer's metric z-depth (H, W) float32 of a frame, in the set's scene units (those of its poses)."""
    src = video.images
    if hasattr(src, "inner"):
        _depth_source(video)
        return src.depth(video.id, int(frame))
    return _depth_source(video).depth(video.id, int(frame))


class ExactDepth(DepthSource):
    """The renderer's depth as is (synthetic videos only): the accuracy reference of the tests."""

    backend = "monodepth2-exact-depth"
    metric = True

    def depth(self, video: Video, frame: int) -> np.ndarray:
        return renderer_depth(video, frame)


class SimulatedDepth(DepthSource):
    """Monocular-depth stand-in for synthetic videos: renderer depth with realistic errors.

    ``D = s_v · Z · exp(f + σ · n)`` where

    - ``Z`` is the renderer's metric z-depth (scene units);
    - ``s_v`` is an unknown global scale, fixed per video: drawn once, log-uniform in
      ``scale_range``, from ``numpy.random.default_rng([seed, crc32(video id), 1])``
      (monocular depth has no metric scale; see the module docstring for its recovery);
    - ``f`` is a smooth multiplicative error field: a ``(field_cells + 1)²`` grid of
      standard normals, bicubically upsampled to the image (a few bumps across the frame),
      times ``field_amplitude`` (default 3 %);
    - ``σ`` is a per-pixel noise level ``noise + edge_noise · e + texture_noise · (1 - τ)``
      with ``e`` in [0, 1] the depth-edge strength (relative depth jump in a 5x5
      neighbourhood, saturating at 10 %) and ``τ`` in [0, 1] the local image texture (the
      Gaussian-weighted standard deviation of the grey image, saturating at 4 % of full
      scale): errors grow near depth edges and on texture-poor surfaces, where monocular
      networks are least reliable;
    - ``n`` is unit-variance noise: white noise blurred with a Gaussian of ``noise_scale``
      pixels (2.5; network depth is smooth at the pixel scale, its errors are blobs).

    The field and noise come from ``default_rng([seed, crc32(video id), frame])``, so the
    depth is a deterministic function of (seed, video, frame) (and the dataset's image).
    """

    backend = "monodepth2-simulated-depth"
    metric = False

    def __init__(self, seed: int = 0, scale_range=(0.2, 5.0), field_amplitude: float = 0.03,
                 field_cells: int = 3, noise: float = 0.005, edge_noise: float = 0.08,
                 texture_noise: float = 0.03, noise_scale: float = 2.5):
        lo, hi = (float(x) for x in scale_range)
        if not 0 < lo <= hi:
            raise ValueError(f"scale_range: need 0 < low <= high, got {scale_range!r}")
        for name, v in (("field_amplitude", field_amplitude), ("noise", noise), ("edge_noise", edge_noise),
                        ("texture_noise", texture_noise)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if not (np.isfinite(noise_scale) and noise_scale > 0):
            raise ValueError(f"noise_scale: must be a finite number > 0 pixels, got {noise_scale!r}")
        if int(field_cells) != field_cells or field_cells < 1:
            raise ValueError(f"field_cells: must be a positive integer, got {field_cells!r}")
        self.seed, self.scale_range = int(seed), (lo, hi)
        self.field_amplitude, self.field_cells = float(field_amplitude), int(field_cells)
        self.noise, self.edge_noise, self.texture_noise = float(noise), float(edge_noise), float(texture_noise)
        self.noise_scale = float(noise_scale)

    def config(self) -> dict:
        return {"source": self.backend, "seed": self.seed, "scale_range": list(self.scale_range),
                "field_amplitude": self.field_amplitude, "field_cells": self.field_cells, "noise": self.noise,
                "edge_noise": self.edge_noise, "texture_noise": self.texture_noise,
                "noise_scale": self.noise_scale}

    def global_scale(self, video_id: str) -> float:
        """The video's unknown depth scale ``s_v``."""
        rng = np.random.default_rng([self.seed, _video_key(video_id), 1])
        lo, hi = np.log(self.scale_range[0]), np.log(self.scale_range[1])
        return float(np.exp(rng.uniform(lo, hi)))

    def error_terms(self, video: Video, frame: int, Z: np.ndarray, rgb: np.ndarray):
        """``(field f, sigma σ, noise n)``, each (H, W) float32: the log-error is ``f + σ n``."""
        H, W = Z.shape
        rng = np.random.default_rng([self.seed, _video_key(video.id), int(frame)])
        g = rng.standard_normal((self.field_cells + 1, self.field_cells + 1)).astype(np.float32)
        field = cv2.resize(g, (W, H), interpolation=cv2.INTER_CUBIC) * self.field_amplitude
        white = rng.standard_normal((H, W)).astype(np.float32)
        n = cv2.GaussianBlur(white, (0, 0), self.noise_scale, borderType=cv2.BORDER_REFLECT)
        n /= max(float(n.std()), 1e-6)
        k = np.ones((5, 5), np.uint8)
        zmax, zmin = cv2.dilate(Z, k), cv2.erode(Z, k)
        edge = np.clip((zmax / np.maximum(zmin, 1e-6) - 1.0) / 0.10, 0.0, 1.0)
        grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        mu = cv2.GaussianBlur(grey, (0, 0), 3.0)
        var = np.maximum(cv2.GaussianBlur(grey * grey, (0, 0), 3.0) - mu * mu, 0.0)
        texture = np.clip(np.sqrt(var) / 0.04, 0.0, 1.0)
        sigma = self.noise + self.edge_noise * edge + self.texture_noise * (1.0 - texture)
        return field.astype(np.float32), sigma.astype(np.float32), n.astype(np.float32)

    def depth(self, video: Video, frame: int) -> np.ndarray:
        Z = renderer_depth(video, frame)
        rgb = video.image(int(frame))
        field, sigma, n = self.error_terms(video, frame, Z, rgb)
        s = self.global_scale(video.id)
        return (s * Z * np.exp(field + sigma * n)).astype(np.float32)


class MonoDepth2Network(DepthSource):
    """MonoDepth2 (ResNet-18, :mod:`egocp.predictors.monodepth2`) depth of real frames.

    Parameters
    ----------
    weights_dir : str or Path, optional
        Folder with ``encoder.pth`` and ``depth.pth`` in the reference layout (default
        :func:`default_weights_dir`: ``$EGOCP_MONODEPTH2_DIR`` or ``~/.cache/egocp/monodepth2``).
    device : str
        Torch device.
    min_depth, max_depth : float
        :func:`~egocp.predictors.monodepth2.disp_to_depth` range (0.1, 100 as the reference).
    model : MonoDepth2, optional
        An already built network (then ``weights_dir`` is not read).
    rescale : callable, optional
        Hook ``rescale(depth, video, frame) -> depth`` applied to each depth map (for example
        a median scaling against an external metric source).

    Notes
    -----
    Scale: the network's depth is known only up to an unknown (and slightly per-image)
    scale. The default (no ``rescale``) leaves it to the predictor: PnP runs in the network's
    units and the translation is scaled causally with the known past motion pooled over a
    window (see the module docstring). A per-frame median scaling would need a metric
    reference in each frame (ground-truth depth, which a monocular system does not have);
    ``rescale`` is the hook for users who have one (an IMU, a depth sensor).
    """

    backend = "monodepth2-network"
    metric = False

    def __init__(self, weights_dir=None, device: str = "cpu", min_depth: float = 0.1, max_depth: float = 100.0,
                 model=None, rescale=None):
        from egocp.predictors.monodepth2 import load_monodepth2

        self.weights_dir = Path(weights_dir).expanduser() if weights_dir is not None else default_weights_dir()
        self.device = str(device)
        self.model = model if model is not None else load_monodepth2(self.weights_dir, device, min_depth,
                                                                     max_depth)
        self.model.eval()
        self.rescale = rescale

    def config(self) -> dict:
        return {"source": self.backend, "weights_dir": str(self.weights_dir),
                "height": self.model.height, "width": self.model.width,
                "min_depth": self.model.min_depth, "max_depth": self.model.max_depth}

    def depth(self, video: Video, frame: int) -> np.ndarray:
        d = self.model.predict_depth(video.image(int(frame)))
        if self.rescale is not None:
            d = np.asarray(self.rescale(d, video, int(frame)), dtype=np.float32)
        return d


def _weights_fingerprint(folder: Path) -> str:
    h = hashlib.sha256()
    for name in ("encoder.pth", "depth.pth"):
        with open(folder / name, "rb") as f:
            while chunk := f.read(1 << 20):
                h.update(chunk)
    return h.hexdigest()[:16]


# -- features and matches --------------------------------------------------------------------
class _FrameCache:
    """LRU over a video's frame source: each frame's image (and renderer depth) read once.

    A frame of a source with depth (:class:`~egocp.data.model.DepthFrameSource`) that has to
    be rendered is rendered once for both its image and its depth.
    """

    def __init__(self, inner, capacity: int):
        self.inner, self.capacity = inner, max(int(capacity), 4)
        self._rgb: OrderedDict = OrderedDict()
        self._depth: OrderedDict = OrderedDict()

    def _put(self, store: OrderedDict, key, value):
        store[key] = value
        store.move_to_end(key)
        while len(store) > self.capacity:
            store.popitem(last=False)

    def _render_both(self, video_id: str, frame: int) -> bool:
        if not has_depth(self.inner):
            return False
        both = self.inner.render_with_depth(video_id, frame)
        if both is None:
            return False
        rgb, depth = both
        self._put(self._rgb, frame, rgb)
        self._put(self._depth, frame, depth)
        return True

    def read(self, video_id: str, frame: int) -> np.ndarray:
        frame = int(frame)
        if frame in self._rgb:
            self._rgb.move_to_end(frame)
            return self._rgb[frame]
        if not self._render_both(video_id, frame):
            self._put(self._rgb, frame, self.inner.read(video_id, frame))
        return self._rgb[frame]

    def depth(self, video_id: str, frame: int) -> np.ndarray:
        frame = int(frame)
        if frame in self._depth:
            self._depth.move_to_end(frame)
            return self._depth[frame]
        if not self._render_both(video_id, frame):
            self._put(self._depth, frame, self.inner.depth(video_id, frame))
        return self._depth[frame]




class _FeatureCache:
    """Each frame's features computed once (LRU over the sliding window of frames)."""

    def __init__(self, matcher, video: Video, capacity: int):
        self.matcher, self.video, self.capacity = matcher, video, max(int(capacity), 4)
        self._cache: OrderedDict = OrderedDict()
        self.computed: dict = {}

    def get(self, frame: int):
        if frame in self._cache:
            self._cache.move_to_end(frame)
            return self._cache[frame]
        feats = self.matcher.features(self.video.image(int(frame)))
        self.computed[frame] = self.computed.get(frame, 0) + 1
        self._cache[frame] = feats
        while len(self._cache) > self.capacity:
            self._cache.popitem(last=False)
        return feats

    def __call__(self, fa: int, fb: int):
        pa, pb = self.matcher.match(self.get(fa), self.get(fb))
        return np.asarray(pa, np.float64).reshape(-1, 2), np.asarray(pb, np.float64).reshape(-1, 2)


# -- the predictor --------------------------------------------------------------------------
_SCALE_MODES = ("auto", "causal", "none")
_DEPTH_NAMES = ("auto", "network", "simulated", "exact")


class MonoDepth2Predictor(Predictor):
    """Depth + PnP predictor (registry name ``"monodepth2"``); see the module docstring.

    Parameters
    ----------
    depth : {"auto", "network", "simulated", "exact"} or DepthSource
        Depth source. ``"network"``: :class:`MonoDepth2Network` from ``weights_dir``;
        ``"simulated"``: :class:`SimulatedDepth` (synthetic videos); ``"exact"``:
        :class:`ExactDepth` (tests); ``"auto"`` is resolved when the predictor is built:
        ``"network"`` if ``encoder.pth`` and ``depth.pth`` are in ``weights_dir``, else
        ``"simulated"`` (which refuses real videos with a message naming the weights folder).
        A :class:`DepthSource` object is used as is (its ``config()`` enters the cache key).
    weights_dir : str or Path, optional
        MonoDepth2 weights folder (default :func:`default_weights_dir`).
    weights_sha256 : str, optional
        Fingerprint of the weights (first 16 hex digits of the SHA-256 of both files); filled
        in by :meth:`config`; if given it must match the files.
    device : str
        Torch device of the network.
    matcher : None, "sift", "lightglue", dict or matcher object
        Feature matcher of :mod:`egocp.predictors.matching` (``None``/``"sift"``:
        :class:`~egocp.predictors.matching.SiftMatcher` with its defaults, the matcher
        :func:`~egocp.predictors.matching.match_frames` uses); a dict is a matcher's
        ``config()`` (``{"matcher": "sift", "nfeatures": ...}``), as :meth:`config` returns it.
    min_inliers : int
        PnP inliers needed (fewer: const-vel fallback). 6: a 3-D-to-2-D pose has six
        unknowns and RANSAC's minimal set is four points. On the synthetic kitchens (generator
        2.0, the High-motion P01 and P07, every 10th anchor) 12 / 8 / 6 inliers fall back on
        10.9% / 5.7% / 4.1% of the anchors at k = 10 (k = 30: 31.7% / 25.8% / 22.3%) while the
        median rotation error where PnP succeeded moves from 0.30 to 0.31 and 0.32 deg (p90
        0.96 / 1.14 / 1.26 deg): a fallback's const-vel guess is far worse (median 3 deg at
        k = 10), so the lower bar gives the better column.
    threshold : float
        USAC inlier threshold (reprojection error, pixels).
    confidence, max_iters : float, int
        USAC confidence and iteration cap.
    refine : bool
        Levenberg-Marquardt refinement on the inliers.
    edge_tol : float
        Edge strength (:func:`lift_points`) above which a point is not lifted.
    scale : {"auto", "causal", "none"}
        Metric scale recovery (module docstring); ``"auto"``: ``"none"`` for metric depth
        sources, ``"causal"`` otherwise.
    scale_lag : int
        Past frame used for the scale (``i - scale_lag``, or the largest registered lag below).
    scale_window : int
        Frames of past motion pooled into the causal scale (``(i - scale_window, i]``).
    scale_stride : int
        Pool only every n-th frame of that window (frame numbers divisible by it, plus the
        anchor itself): the scale then costs one depth map and one PnP per n frames, which
        is what makes ``anchor_stride`` save time (set both to the same value). In
        :meth:`config` when not 1.
    seed : int
        Seed of the simulated depth and of USAC's random state.
    progress : bool
        tqdm bar over anchor frames, for videos of ``progress_min_frames`` or more anchors (does
        not change predictions; not in :meth:`config`).
    anchor_stride : int
        Predict only anchors whose frame number is a multiple of this (1: every anchor; see
        :func:`~egocp.predictors.base.thin_anchors`). In :meth:`config` when not 1.

    Attributes
    ----------
    depth_calls, feature_calls : dict
        ``{frame: times computed}`` during the last :meth:`predict_many` (each 1).
    """

    name = "monodepth2"
    #: The progress bar appears for videos with at least this many anchor frames.
    progress_min_frames = 300

    def __init__(self, depth="auto", weights_dir=None, weights_sha256: str | None = None, device: str = "cpu",
                 matcher=None, min_inliers: int = 6, threshold: float = 1.5, confidence: float = 0.999,
                 max_iters: int = 2000, refine: bool = True, edge_tol: float = 0.05, scale: str = "auto",
                 scale_lag: int = 10, scale_window: int = 300, seed: int = 0, progress: bool = True,
                 anchor_stride: int = 1, scale_stride: int = 1):
        if int(min_inliers) != min_inliers or min_inliers < 4:
            raise ValueError(f"min_inliers: must be an integer >= 4, got {min_inliers!r}")
        if int(scale_lag) != scale_lag or scale_lag < 1:
            raise ValueError(f"scale_lag: must be a positive integer, got {scale_lag!r}")
        if int(scale_window) != scale_window or scale_window < 1:
            raise ValueError(f"scale_window: must be a positive integer, got {scale_window!r}")
        if scale not in _SCALE_MODES:
            raise ValueError(f"scale: expected one of {list(_SCALE_MODES)}, got {scale!r}")
        if not threshold > 0:
            raise ValueError(f"threshold: must be > 0 pixels, got {threshold!r}")
        if not 0 < confidence < 1:
            raise ValueError(f"confidence: must lie in (0, 1), got {confidence!r}")
        self.weights_dir = Path(weights_dir).expanduser() if weights_dir is not None else default_weights_dir()
        self.device = str(device)
        self.matcher = make_matcher(matcher)
        self.min_inliers, self.threshold = int(min_inliers), float(threshold)
        self.confidence, self.max_iters, self.refine = float(confidence), int(max_iters), bool(refine)
        self.edge_tol = float(edge_tol)
        self.scale_lag, self.scale_window = int(scale_lag), int(scale_window)
        self.seed, self.progress = int(seed), bool(progress)
        self.anchor_stride = check_anchor_stride(anchor_stride)
        self.scale_stride = check_anchor_stride(scale_stride, "scale_stride")
        self.weights_sha256 = None
        if isinstance(depth, DepthSource):
            self.source, self.depth = depth, "custom"
        else:
            if depth not in _DEPTH_NAMES:
                raise ValueError(f"depth: expected one of {list(_DEPTH_NAMES)} or a DepthSource, got {depth!r}")
            if depth == "auto":
                have = all((self.weights_dir / n).is_file() for n in ("encoder.pth", "depth.pth"))
                depth = "network" if have else "simulated"
            self.depth = depth
            if depth == "network":
                self.source = MonoDepth2Network(self.weights_dir, self.device)
                self.weights_sha256 = _weights_fingerprint(self.weights_dir)
                if weights_sha256 is not None and weights_sha256 != self.weights_sha256:
                    raise ValueError(f"weights_sha256: the weights in {self.weights_dir} have fingerprint "
                                     f"{self.weights_sha256}, not {weights_sha256} (they changed)")
            elif depth == "simulated":
                self.source = SimulatedDepth(seed=self.seed)
            else:
                self.source = ExactDepth()
        self.scale = ("none" if self.source.metric else "causal") if scale == "auto" else scale
        self.depth_calls: dict = {}
        self.feature_calls: dict = {}

    @property
    def backend(self) -> str:
        """What runs: ``"monodepth2-network"``, ``"monodepth2-simulated-depth"`` or ``"monodepth2-exact-depth"``."""
        return self.source.backend

    def config(self) -> dict:
        """Every parameter that changes the predictions (the cache key); round-trips through
        ``get_predictor("monodepth2", **config)`` except for a custom depth source."""
        cfg = {"name": self.name, "depth": self.depth,
               "weights_dir": str(self.weights_dir) if self.depth == "network" else None,
               "weights_sha256": self.weights_sha256, "device": self.device, "matcher": self.matcher.config(),
               "min_inliers": self.min_inliers, "threshold": self.threshold, "confidence": self.confidence,
               "max_iters": self.max_iters, "refine": self.refine, "edge_tol": self.edge_tol,
               "scale": self.scale, "scale_lag": self.scale_lag, "scale_window": self.scale_window,
               "seed": self.seed}
        if self.depth == "custom":
            cfg["depth_source"] = self.source.config()
        if self.anchor_stride != 1:  # absent at the default, so earlier cache keys stay valid
            cfg["anchor_stride"] = self.anchor_stride
        if self.scale_stride != 1:
            cfg["scale_stride"] = self.scale_stride
        return cfg

    # -- public ------------------------------------------------------------------------
    def predict(self, video: Video, k: int) -> Prediction:
        """Predictions of frame ``i + k`` at every anchor (``valid_anchors(video, k, history=1)``)."""
        k = check_horizon(k)
        return self.predict_many(video, [k])[k]

    def predict_many(self, video: Video, ks) -> dict:
        """``{k: Prediction}``; each anchor frame's depth and each frame's features once.

        Anchors are those of const-vel (``valid_anchors(video, k, history=1)``), processed
        in frame order; a failed anchor carries const-vel's prediction and ``fallback=True``.
        """
        ks = sorted({check_horizon(k) for k in ks})
        for k in ks:
            valid_anchors(video, k, history=1)  # validates k
        if not ks:
            return {}
        if video.camera is None:
            raise ValueError(f"video {video.id}: the depth predictor needs the camera intrinsics")
        K, dist = video.camera.K, video.camera.dist
        cv = ConstantVelocity(window=1)
        cvp = {k: thin_anchors(cv.predict(video, k), self.anchor_stride) for k in ks}
        idx = {k: valid_anchors(video, k, history=1) for k in ks}
        idx = {k: i[video.frames[i] % self.anchor_stride == 0] for k, i in idx.items()}
        union = np.unique(np.concatenate([idx[k] for k in ks]))
        capacity = 2 * (max(ks) + self.scale_lag) + 8
        cached = dataclasses.replace(video, images=_FrameCache(video.images, capacity)) \
            if video.images is not None else video
        match = _FeatureCache(self.matcher, cached, capacity)
        registered = set(video.frames.tolist())
        results = {k: {} for k in ks}  # k -> {anchor index: ((R, c) or None, cause)}
        motions: dict = {}  # frame -> (metric, depth-unit) past baseline, or None
        self.depth_calls = {}
        in_k = {k: set(idx[k].tolist()) for k in ks}
        show = self.progress and len(union) >= self.progress_min_frames
        for a in tqdm(union, desc=f"monodepth2 {video.id}", unit="frame", disable=not show, leave=False):
            a = int(a)
            f = int(video.frames[a])
            D = self._depth(cached, f)
            er = _edge_strength(D)
            s, why = 1.0, ""
            if self.scale == "causal":
                s, why = self._scale_at(cached, f, D, er, K, dist, match, registered, motions)
            for k in ks:
                if a not in in_k[k]:
                    continue
                results[k][a] = (None, why) if s is None else \
                    self._forward(cached, a, f, f + k, D, er, K, dist, match, s)
        self.feature_calls = dict(match.computed)
        out = {}
        for k in ks:
            base = cvp[k]
            n = len(idx[k])
            ok, R, c = np.zeros(n, bool), np.zeros((n, 3, 3)), np.zeros((n, 3))
            cause = np.zeros(n, CAUSE_DTYPE)
            for j, a in enumerate(idx[k]):
                r, why = results[k][int(a)]
                if r is None:
                    cause[j] = why
                else:
                    ok[j] = True
                    R[j], c[j] = r
            out[k] = estimate_or_fallback(base, ok, R, c, cause, self.backend)
        return out

    # -- internals -----------------------------------------------------------------------
    def _depth(self, video: Video, frame: int) -> np.ndarray:
        self.depth_calls[frame] = self.depth_calls.get(frame, 0) + 1
        D = np.asarray(self.source.depth(video, frame), np.float32)
        if D.shape != (video.camera.height, video.camera.width):
            raise ValueError(f"video {video.id} frame {frame}: depth has shape {D.shape}, the camera is "
                             f"{video.camera.height}x{video.camera.width}")
        return D

    def _pnp(self, fa, fb, D, er, K, dist, match):
        """PnP of frame ``fb`` against frame ``fa``'s lifted matches.

        Returns ``((R_ba, t_ba, inlier X), "")``, or ``(None, cause)`` with cause
        ``"few_matches"``, ``"no_depth_points"``, ``"pnp_failed"`` or ``"few_inliers"``.
        """
        pa, pb = match(fa, fb)
        if len(pa) < self.min_inliers:
            return None, "few_matches"
        X, keep = lift_points(pa, D, K, dist, self.edge_tol, er)
        if len(X) < self.min_inliers:
            return None, "no_depth_points"
        sol = solve_pnp(X, pb[keep], K, dist, self.threshold, self.confidence, self.max_iters, self.seed,
                        self.refine)
        if sol is None:
            return None, "pnp_failed"
        if len(sol[2]) < self.min_inliers:
            return None, "few_inliers"
        R_ba, t_ba, inl = sol
        return (R_ba, t_ba, X[inl]), ""

    def _past_motion(self, video, f, D, er, K, dist, match, registered):
        """``((||c_f - c_{f-m}||, ||PnP centre of f-m in f's depth units||), "")`` or ``(None, cause)``.

        PnP of the past frame ``f - m`` against frame ``f``'s lifted matches, with ``m`` the
        largest registered lag ``<= scale_lag``. The cause is ``"no_scale"`` when no past
        frame within the lag is registered, ``"degenerate"`` for a non-finite baseline, else
        that of :meth:`_pnp`. (An anchor whose whole scale window fails falls back as
        ``"no_scale"``; these per-frame causes say why a frame did not contribute.)
        """
        m = next((m for m in range(self.scale_lag, 0, -1) if f - m in registered), None)
        if m is None:
            return None, "no_scale"
        sol, why = self._pnp(f, f - m, D, er, K, dist, match)
        if sol is None:
            return None, why
        R_ba, t_ba, _ = sol
        d_depth = float(np.linalg.norm(R_ba.T @ t_ba))  # the past camera's centre seen from f
        c = video.poses.c
        d_world = float(np.linalg.norm(c[video.index_of(f)] - c[video.index_of(f - m)]))
        if not (np.isfinite(d_depth) and np.isfinite(d_world)):
            return None, "degenerate"
        return (d_world, d_depth), ""

    def _scale_at(self, video, f, D, er, K, dist, match, registered, motions):
        """Causal metric scale at frame ``f``: ``sum ||c_g - c_{g-m}|| / sum d_depth(g)``.

        The sums run over the registered frames ``g`` in ``(f - scale_window, f]`` (every
        ``scale_stride``-th, and ``f`` itself) whose past PnP succeeded; large baselines dominate them, so still phases (whose depth-unit
        baselines are mostly noise) barely matter. Estimates of earlier frames are computed
        on demand and kept for the call whether or not those frames are anchors of the
        requested horizons, so a prediction never depends on which horizons were asked
        for together.

        Returns ``(scale, "")``, or ``(None, "no_scale")`` when no frame of the window has a
        usable past motion (or the pooled baselines are zero).
        """
        motions[f] = self._past_motion(video, f, D, er, K, dist, match, registered)[0]
        num = den = 0.0
        for g in range(f - self.scale_window + 1, f + 1):
            if g not in registered or (g % self.scale_stride and g != f):
                continue
            if g not in motions:
                Dg = self._depth(video, g)
                motions[g] = self._past_motion(video, g, Dg, _edge_strength(Dg), K, dist, match, registered)[0]
            if motions[g] is not None:
                num += motions[g][0]
                den += motions[g][1]
        if not (num > 0 and den > 0):
            return None, "no_scale"
        return num / den, ""

    def _forward(self, video, a, fa, fb, D, er, K, dist, match, s):
        """``((R (3, 3), c (3,)), "")``: the pose of frame ``fb``; or ``(None, cause)`` of :meth:`_pnp`."""
        sol, why = self._pnp(fa, fb, D, er, K, dist, match)
        if sol is None:
            return None, why
        R_ba, t_ba, _ = sol
        # PnP gives camera b's world-to-camera transform with camera a as the world:
        # invert it for b's camera-to-world pose in a (egocp's relative pose), scale to metric
        rel = Poses(R_ba.T[None], (-(R_ba.T @ t_ba) * s)[None], validate=False)
        T = compose(video.poses[a], rel)
        return (T.R[0], T.c[0]), ""
