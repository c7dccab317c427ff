"""Frame embeddings for the Stage-1 visual difficulty model.

The backbones share one interface, ``embed(video, frames) -> (N, D) float32``, with a
per-frame cache (in memory, and optionally on disk); :mod:`egocp.difficulty.disk` adds DISK
and :mod:`egocp.difficulty.registry` names them all (:func:`get_backbone`):

- :class:`Dinov2Backbone`: DINOv2 (ViT-S/14 by default) through ``transformers``'
  ``Dinov2Model``, loaded from a local directory or the Hugging Face cache and never
  downloaded. The embedding is the CLS token concatenated with the mean patch token
  (``2 * hidden`` values, 768 for ViT-S/14). ``timm`` is deliberately not used: installing it
  replaces the pinned torch (docs/environment.md). No wheel ships DINOv2 weights; offline tests use a
  randomly initialised model of the real architecture (:meth:`Dinov2Backbone.from_config`).
- :class:`ImageStatsBackbone`: a dozen documented handcrafted image statistics (sharpness,
  gradient energy, keypoint density, exposure, ...), the fallback where no DINOv2 weights
  are available.

Caching
-------
In memory, an embedding is keyed by ``(video.id, video key, frame)``, the video key being
a hash of the video's frames, poses, camera and image source (so two datasets that reuse
a video id never collide). With ``cache_dir`` the embeddings are also written as
``.safetensors`` chunks (``frames`` int64, ``embeddings`` float32) under
``<cache_dir>/<backbone identity>/<video id>/<video key>/``; the identity hashes the model
configuration, its weights and the preprocessing. Chunks are written atomically every
``flush_every`` computed frames, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from egocp.data.identity import source_identity, video_content_hash
from egocp.data.model import Video

__all__ = ["Backbone", "Dinov2Backbone", "ImageStatsBackbone", "MissingWeightsError", "IMAGE_STAT_NAMES",
           "DINOV2_MODELS"]

#: Short names of the published DINOv2 models and their Hugging Face repository ids.
DINOV2_MODELS = {
    "dinov2-vits14": "facebook/dinov2-small",
    "dinov2-vitb14": "facebook/dinov2-base",
    "dinov2-vitl14": "facebook/dinov2-large",
    "dinov2-vitg14": "facebook/dinov2-giant",
}
_DINOV2_SIZES = {(384, 12): "dinov2-vits14", (768, 12): "dinov2-vitb14", (1024, 24): "dinov2-vitl14",
                 (1536, 40): "dinov2-vitg14"}

#: ImageNet normalisation used by DINOv2.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)

#: Bumped when the preprocessing or the embedding definition changes (part of the identity).
PREPROCESS_VERSION = 1


class MissingWeightsError(FileNotFoundError):
    """The DINOv2 weights are not available offline."""


#: What determines a video's images beyond its poses (kept for callers of the old name).
_source_identity = source_identity


def video_key(video: Video) -> str:
    """Hex hash of a video's frames, poses, camera and image source
    (:func:`egocp.data.identity.video_content_hash`, shared with the prediction cache)."""
    return video_content_hash(video)


class Backbone:
    """Base class: subclasses set :attr:`name`, :attr:`dim` and implement :meth:`embed_images`.

    Parameters
    ----------
    batch_size : int
        Frames per :meth:`embed_images` call.
    cache_dir : str or Path, optional
        Where embeddings are also cached on disk (see the module docstring).
    progress : bool
        Show a tqdm bar while computing.
    flush_every : int
        Computed frames per on-disk chunk.
    """

    name = "backbone"
    dim = 0

    def __init__(self, batch_size: int = 32, cache_dir=None, progress: bool = True, flush_every: int = 2048):
        if int(batch_size) != batch_size or batch_size < 1:
            raise ValueError(f"batch_size: must be a positive integer, got {batch_size!r}")
        self.batch_size = int(batch_size)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.progress = bool(progress)
        self.flush_every = max(1, int(flush_every))
        self._memory: dict = {}
        self._loaded: set = set()
        self.n_computed = 0  # frames embedded (not served from a cache) by this instance

    # identity -----------------------------------------------------------------------
    def identity(self) -> str:
        """A string that changes whenever the embeddings would (the disk-cache folder)."""
        return self.name

    # computing ----------------------------------------------------------------------
    def embed_images(self, images) -> np.ndarray:  # pragma: no cover - interface
        """Embeddings of RGB uint8 images (each (H, W, 3)), shape (B, dim) float32."""
        raise NotImplementedError

    def embed(self, video: Video, frames=None, progress: bool | None = None, image=None) -> np.ndarray:
        """Embeddings of frames of a video, shape (N, dim) float32, in the order asked.

        Parameters
        ----------
        video : Video
            Needs an image source (``video.image``).
        frames : array_like of int, shape (N,), optional
            Video frame numbers (repeats allowed); default every registered frame.
        progress : bool, optional
            Override the instance's progress setting.
        image : callable, optional
            ``image(frame) -> RGB uint8 (H, W, 3)`` for the frames not cached; default
            ``video.image`` (a shared memo lets several backbones render a frame once:
            :func:`egocp.difficulty.pipeline.embed_shared`).
        """
        image = video.image if image is None else image
        frames = video.frames if frames is None else np.asarray(frames)
        if frames.ndim != 1 or (frames.size and not np.issubdtype(frames.dtype, np.integer)):
            raise ValueError(f"frames: expected a 1-D integer array of frame numbers, got {frames.dtype} "
                             f"{frames.shape}")
        frames = frames.astype(np.int64)
        if len(frames) == 0:
            return np.zeros((0, self.dim), dtype=np.float32)
        vkey = video_key(video)
        self._load_disk(video, vkey)
        wanted = list(dict.fromkeys(int(f) for f in frames))
        missing = [f for f in wanted if (video.id, vkey, f) not in self._memory]
        if missing:
            from tqdm.auto import tqdm

            show = self.progress if progress is None else bool(progress)
            pending_f, pending_e = [], []
            with tqdm(total=len(missing), desc=f"{self.name} {video.id}", unit="frame",
                      disable=not show) as bar:
                for start in range(0, len(missing), self.batch_size):
                    chunk = missing[start:start + self.batch_size]
                    emb = np.asarray(self.embed_images([image(f) for f in chunk]), dtype=np.float32)
                    if emb.shape != (len(chunk), self.dim):
                        raise RuntimeError(f"{self.name}: embed_images returned {emb.shape}, expected "
                                           f"({len(chunk)}, {self.dim})")
                    for f, e in zip(chunk, emb):
                        self._memory[(video.id, vkey, f)] = e
                    self.n_computed += len(chunk)
                    pending_f.extend(chunk)
                    pending_e.append(emb)
                    if len(pending_f) >= self.flush_every:
                        self._save_disk(video, vkey, pending_f, pending_e)
                        pending_f, pending_e = [], []
                    bar.update(len(chunk))
            if pending_f:
                self._save_disk(video, vkey, pending_f, pending_e)
        return np.stack([self._memory[(video.id, vkey, int(f))] for f in frames]).astype(np.float32, copy=False)

    def clear_memory(self) -> None:
        """Forget the in-memory cache (the disk cache stays)."""
        self._memory.clear()
        self._loaded.clear()

    # disk cache ---------------------------------------------------------------------
    def _cache_folder(self, video: Video, vkey: str) -> Path:
        return self.cache_dir / self.identity() / video.id / vkey[:16]

    def _load_disk(self, video: Video, vkey: str) -> None:
        if self.cache_dir is None or (video.id, vkey) in self._loaded:
            return
        from safetensors.numpy import load_file

        folder = self._cache_folder(video, vkey)
        for path in sorted(folder.glob("*.safetensors")) if folder.is_dir() else []:
            try:
                d = load_file(str(path))
                fr, emb = d["frames"], d["embeddings"]
            except Exception:  # a damaged chunk is recomputed, never trusted
                continue
            if emb.ndim != 2 or emb.shape[1] != self.dim or len(fr) != len(emb):
                continue
            for f, e in zip(fr.tolist(), emb):
                self._memory[(video.id, vkey, int(f))] = e
        self._loaded.add((video.id, vkey))

    def _save_disk(self, video: Video, vkey: str, frames: list, embs: list) -> None:
        if self.cache_dir is None:
            return
        from safetensors.numpy import save_file

        folder = self._cache_folder(video, vkey)
        folder.mkdir(parents=True, exist_ok=True)
        fr = np.asarray(frames, dtype=np.int64)
        emb = np.ascontiguousarray(np.concatenate(embs), dtype=np.float32)
        name = hashlib.sha256(fr.tobytes()).hexdigest()[:16]
        fd, tmp = tempfile.mkstemp(prefix=".chunk-", suffix=".safetensors", dir=folder)
        os.close(fd)
        try:
            save_file({"frames": fr, "embeddings": emb}, tmp, metadata={"backbone": self.identity(),
                                                                         "video": video.id})
            os.replace(tmp, folder / f"{int(fr.min()):010d}-{name}.safetensors")
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dim={self.dim})"


# --------------------------------------------------------------------------------------
# DINOv2
# --------------------------------------------------------------------------------------
def _missing_weights_message(path_or_name: str, exc: Exception) -> str:
    p = Path(str(path_or_name)).expanduser()
    if p.exists():
        tried = f"the local directory {p} (it needs config.json and model.safetensors or pytorch_model.bin)"
    else:
        try:
            from huggingface_hub.constants import HF_HUB_CACHE
        except Exception:  # pragma: no cover - huggingface_hub ships with transformers
            HF_HUB_CACHE = "~/.cache/huggingface/hub"
        tried = f"the Hugging Face cache {HF_HUB_CACHE} for the repository {path_or_name!r}"
    return (f"DINOv2 weights not found offline: tried {tried}; egocp never downloads them. Put the "
            f"DINOv2 weights in the Hugging Face cache (on a machine with internet: "
            f"`huggingface-cli download facebook/dinov2-small`, then copy the cache folder, or set HF_HOME) "
            f"or pass a local directory saved with `save_pretrained` as path_or_name. Without weights, use "
            f"get_backbone('image-stats'). (transformers said: {type(exc).__name__}: {str(exc)[:300]})")


class Dinov2Backbone(Backbone):
    """DINOv2 frame embeddings: CLS token ++ mean patch token, ``2 * hidden`` float32.

    Parameters
    ----------
    path_or_name : str or Path
        A local directory written by ``save_pretrained`` or a Hugging Face repository id
        found in the local cache (``facebook/dinov2-small`` = ViT-S/14). Loaded with
        ``local_files_only=True``: nothing is ever downloaded.
    device : str or torch.device
        Where the model runs (``"cpu"``, ``"cuda"``, ...).
    batch_size : int
        Frames per forward pass.
    cache_dir : str or Path, optional
        On-disk embedding cache (module docstring).
    short_side : int
        Images are resized (bicubic, antialiased) so that the short side is about
        ``short_side`` pixels and both sides are multiples of the patch size (14), keeping
        the aspect ratio and the whole field of view (no centre crop); a 228x128 frame
        becomes 392x224. Then ImageNet mean/std normalisation, as DINOv2 was trained.
    progress : bool
        tqdm progress while embedding.
    model : transformers.Dinov2Model, optional
        Use this model instead of loading one (see :meth:`from_config`).

    Raises
    ------
    MissingWeightsError
        When the weights are not available offline; the message names what was tried.
    """

    def __init__(self, path_or_name="facebook/dinov2-small", device="cpu", batch_size: int = 32,
                 cache_dir=None, short_side: int = 224, progress: bool = True, model=None,
                 flush_every: int = 2048):
        super().__init__(batch_size=batch_size, cache_dir=cache_dir, progress=progress, flush_every=flush_every)
        import torch

        if model is None:
            from transformers import Dinov2Model

            try:
                model = Dinov2Model.from_pretrained(str(path_or_name), local_files_only=True)
            except (OSError, ValueError) as exc:
                raise MissingWeightsError(_missing_weights_message(path_or_name, exc)) from exc
            self.source = str(path_or_name)
        else:
            self.source = "in-memory model"
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        cfg = self.model.config
        self.patch_size = int(cfg.patch_size)
        if int(short_side) < self.patch_size:
            raise ValueError(f"short_side: must be at least the patch size {self.patch_size}, got {short_side}")
        self.short_side = int(short_side)
        self.hidden = int(cfg.hidden_size)
        self.dim = 2 * self.hidden
        self.name = _DINOV2_SIZES.get((self.hidden, int(cfg.num_hidden_layers)) if self.patch_size == 14 else None,
                                      f"dinov2-custom-h{self.hidden}-l{cfg.num_hidden_layers}-p{self.patch_size}")
        self._mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32, device=self.device).view(1, 3, 1, 1)
        self._std = torch.tensor(IMAGENET_STD, dtype=torch.float32, device=self.device).view(1, 3, 1, 1)
        self._identity = None

    @classmethod
    def from_config(cls, config=None, seed: int = 0, **kwargs) -> "Dinov2Backbone":
        """A randomly initialised DINOv2 of the given architecture (offline tests).

        Parameters
        ----------
        config : transformers.Dinov2Config or dict, optional
            Default: ViT-S/14 (hidden 384, 12 layers, 6 heads, patch 14).
        seed : int
            The initialisation is deterministic given the seed (the global torch RNG is
            left as it was).
        **kwargs
            Passed to the constructor (``device``, ``batch_size``, ``cache_dir``, ...).
        """
        import torch
        from transformers import Dinov2Config, Dinov2Model

        if config is None:
            config = Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, patch_size=14)
        elif isinstance(config, dict):
            config = Dinov2Config(**config)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed))
            model = Dinov2Model(config)
        return cls(model=model, **kwargs)

    def identity(self) -> str:
        """``<name>-s<short_side>-<hash of config, weights and preprocessing>``."""
        if self._identity is None:
            h = hashlib.sha256()
            h.update(json.dumps({"v": PREPROCESS_VERSION, "short_side": self.short_side,
                                 "config": self.model.config.to_diff_dict()}, sort_keys=True, default=str).encode())
            for k, t in sorted(self.model.state_dict().items()):
                h.update(k.encode())
                h.update(t.detach().cpu().contiguous().numpy().tobytes())
            self._identity = f"{self.name}-s{self.short_side}-{h.hexdigest()[:12]}"
        return self._identity

    def target_size(self, height: int, width: int) -> tuple[int, int]:
        """``(H, W)`` after resizing: short side ~ ``short_side``, both multiples of the patch."""
        p = self.patch_size
        s = self.short_side / min(height, width)
        return max(p, int(round(height * s / p)) * p), max(p, int(round(width * s / p)) * p)

    def preprocess(self, images):
        """RGB uint8 images of one size -> normalised tensor (B, 3, H', W') on the device."""
        import torch
        import torch.nn.functional as F

        arr = np.stack([np.asarray(im) for im in images])
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise ValueError(f"images: expected RGB arrays (H, W, 3), got {arr.shape[1:]}")
        x = torch.from_numpy(np.ascontiguousarray(arr)).to(self.device).permute(0, 3, 1, 2).float() / 255.0
        th, tw = self.target_size(arr.shape[1], arr.shape[2])
        if (th, tw) != tuple(arr.shape[1:3]):
            x = F.interpolate(x, size=(th, tw), mode="bicubic", align_corners=False, antialias=True)
            x = x.clamp_(0.0, 1.0)
        return (x - self._mean) / self._std

    def embed_images(self, images) -> np.ndarray:
        """Embeddings (B, 2 * hidden) of RGB uint8 images (any sizes; grouped by size)."""
        import torch

        images = list(images)
        out = np.empty((len(images), self.dim), dtype=np.float32)
        groups: dict = {}
        for i, im in enumerate(images):
            groups.setdefault(np.shape(im), []).append(i)
        with torch.inference_mode():
            for idx in groups.values():
                for start in range(0, len(idx), self.batch_size):
                    sel = idx[start:start + self.batch_size]
                    x = self.preprocess([images[i] for i in sel])
                    h = self.model(pixel_values=x).last_hidden_state
                    emb = torch.cat([h[:, 0], h[:, 1:].mean(dim=1)], dim=1)
                    out[sel] = emb.float().cpu().numpy()
        return out


# --------------------------------------------------------------------------------------
# Handcrafted image statistics
# --------------------------------------------------------------------------------------
#: Names of :class:`ImageStatsBackbone`'s columns, in order.
IMAGE_STAT_NAMES = [
    "sharpness", "gradient_energy", "keypoint_density", "exposure", "contrast", "clipped_fraction",
    "colourfulness", "edge_density", "entropy", "textured_fraction", "gradient_coherence",
    "dark_fraction",
]


class ImageStatsBackbone(Backbone):
    """Handcrafted image statistics: the offline fallback for DINOv2.

    Computed on the image at its own resolution, or first resized to ``size`` (area
    interpolation) so that descriptors of different cameras are comparable. ``gray`` is
    OpenCV's BT.601 luminance in grey levels 0..255.

    ======================  ==============  ====================================================
    name                    unit            definition
    ======================  ==============  ====================================================
    ``sharpness``           grey level²     variance of the 3x3 Laplacian of ``gray``
    ``gradient_energy``     grey level/px   mean Sobel (3x3) gradient magnitude
    ``keypoint_density``    1/(1000 px)     FAST corners (threshold 20, non-maximum suppression)
                                            per 1000 pixels
    ``exposure``            [0, 1]          mean of ``gray`` / 255
    ``contrast``            [0, 1]          standard deviation of ``gray`` / 255
    ``clipped_fraction``    [0, 1]          pixels with ``gray`` <= 2 or >= 253 (saturated;
                                            a 2-level margin for JPEG noise)
    ``colourfulness``       grey level      Hasler & Süsstrunk (2003): ``sqrt(sd_rg² + sd_yb²) +
                                            0.3 sqrt(mu_rg² + mu_yb²)``, ``rg = R - G``,
                                            ``yb = (R + G) / 2 - B``
    ``edge_density``        [0, 1]          fraction of Canny (50, 150) edge pixels
    ``entropy``             bit             Shannon entropy of the 256-bin ``gray`` histogram
    ``textured_fraction``   [0, 1]          fraction of 16x16 blocks whose ``gray`` std > 8
    ``gradient_coherence``  [0, 1]          anisotropy of the image's summed structure tensor,
                                            ``sqrt((Jxx - Jyy)² + 4 Jxy²) / (Jxx + Jyy)``: 1 when
                                            all gradients share one direction (aperture problem),
                                            0 when isotropic or flat
    ``dark_fraction``       [0, 1]          pixels with ``gray`` < 26 (under-exposed)
    ======================  ==============  ====================================================

    ``sharpness`` spans orders of magnitude (blank wall vs clutter): a model should use
    its logarithm (``log1p``) or standardise robustly.

    Parameters
    ----------
    size : (int, int), optional
        ``(width, height)`` to resize to first; default the image's own size.
    batch_size, cache_dir, progress
        As :class:`Backbone`.
    """

    FEATURE_NAMES = IMAGE_STAT_NAMES
    name = "image-stats"
    dim = len(IMAGE_STAT_NAMES)
    VERSION = 1

    def __init__(self, size=None, batch_size: int = 64, cache_dir=None, progress: bool = True,
                 flush_every: int = 2048):
        super().__init__(batch_size=batch_size, cache_dir=cache_dir, progress=progress, flush_every=flush_every)
        if size is not None:
            size = (int(size[0]), int(size[1]))
            if min(size) < 16:
                raise ValueError(f"size: need at least 16x16 pixels, got {size}")
        self.size = size
        import cv2

        self._fast = cv2.FastFeatureDetector_create(threshold=20, nonmaxSuppression=True)

    def identity(self) -> str:
        size = "native" if self.size is None else f"{self.size[0]}x{self.size[1]}"
        return f"{self.name}-v{self.VERSION}-{size}"

    def stats(self, rgb: np.ndarray) -> np.ndarray:
        """The statistics of one RGB uint8 image, shape (12,) float64."""
        import cv2

        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"image: expected an RGB array (H, W, 3), got {rgb.shape}")
        if rgb.dtype != np.uint8:
            raise ValueError(f"image: expected uint8, got {rgb.dtype}")
        if self.size is not None and (rgb.shape[1], rgb.shape[0]) != self.size:
            rgb = cv2.resize(rgb, self.size, interpolation=cv2.INTER_AREA)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        g = gray.astype(np.float64)
        h, w = gray.shape
        npx = float(h * w)
        sharp = cv2.Laplacian(gray, cv2.CV_64F, ksize=1).var()
        gx = cv2.Sobel(gray, cv2.CV_64F, 1, 0, ksize=3)
        gy = cv2.Sobel(gray, cv2.CV_64F, 0, 1, ksize=3)
        grad = np.sqrt(gx * gx + gy * gy).mean()
        kp = len(self._fast.detect(gray, None)) / (npx / 1000.0)
        exposure, contrast = g.mean() / 255.0, g.std() / 255.0
        clipped = float(np.mean((gray <= 2) | (gray >= 253)))
        r, gg, b = (rgb[..., i].astype(np.float64) for i in range(3))
        rg, yb = r - gg, 0.5 * (r + gg) - b
        colour = np.hypot(rg.std(), yb.std()) + 0.3 * np.hypot(rg.mean(), yb.mean())
        edges = float(np.mean(cv2.Canny(gray, 50, 150) > 0))
        hist = np.bincount(gray.ravel(), minlength=256) / npx
        nz = hist[hist > 0]
        entropy = float(-(nz * np.log2(nz)).sum())
        bh, bw = h // 16, w // 16
        if bh and bw:
            blocks = g[: bh * 16, : bw * 16].reshape(bh, 16, bw, 16).std(axis=(1, 3))
            textured = float(np.mean(blocks > 8.0))
        else:
            textured = float(g.std() > 8.0)
        jxx, jyy, jxy = (gx * gx).sum(), (gy * gy).sum(), (gx * gy).sum()
        tr = jxx + jyy
        coherence = float(np.sqrt((jxx - jyy) ** 2 + 4 * jxy * jxy) / tr) if tr > 0 else 0.0
        dark = float(np.mean(gray < 26))
        return np.array([sharp, grad, kp, exposure, contrast, clipped, colour, edges, entropy, textured,
                         coherence, dark], dtype=np.float64)

    def embed_images(self, images) -> np.ndarray:
        """Statistics (B, 12) float32 of RGB uint8 images."""
        images = list(images)
        if not images:
            return np.zeros((0, self.dim), dtype=np.float32)
        return np.stack([self.stats(im) for im in images]).astype(np.float32)
