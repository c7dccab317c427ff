"""A pretrained image backbone that works offline: DISK's dense descriptors, pooled.

DISK (Tyszkiewicz et al., NeurIPS 2020) is a U-Net trained for keypoint matching; for every
pixel it outputs a 128-d descriptor and a detection score. Its weights are the ``depth-save``
checkpoint that ``egocp weights install lightglue`` installs (LightGlue matches DISK
features), so Stage 1 has a learned image model on a machine where no DINOv2 weights can be
downloaded. What a two-view pose estimator struggles with (texture, blur, clutter,
repetitive structure) is what these descriptors were trained to be robust to, and their
detection scores say how many distinct points a frame offers.

The embedding of one frame (``dim = 128 + 128 + 8 = 264`` float32):

=====================  ====================================================================
columns                definition
=====================  ====================================================================
0-127 ``mean``         mean over pixels of the L2-normalised descriptors (appearance)
128-255 ``spread``     per-channel standard deviation of the same (how varied the frame is)
256 ``log_keypoints``  ``log1p`` of the detections: local maxima (5x5 window) of the score
                       map above 0, DISK's own keypoint rule, per 1000 pixels
257 ``score_mean``     mean detection score (logit) over pixels
258 ``score_std``      its standard deviation
259 ``top_score``      mean of the 64 highest detection scores
260 ``grid_cover``     fraction of the cells of a 4x4 grid holding at least one detection
                       (points spread over the image constrain a relative pose; a cluster
                       does not)
261 ``grid_entropy``   entropy (bits) of the detections' distribution over that grid / 4
262 ``desc_coherence`` norm of the mean normalised descriptor (1: every pixel alike)
263 ``peak_ratio``     ``top_score - score_mean`` over ``score_std`` (peaky score maps)
=====================  ====================================================================

Frames are resized (area interpolation) to ``size`` first, both sides multiples of 16 as
the U-Net needs; the default 112x64 keeps the cost at about 0.1 s per frame on one CPU core.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from egocp.difficulty.backbones import Backbone, MissingWeightsError

__all__ = ["DiskBackbone", "DISK_STAT_NAMES"]

#: Names of the eight detection statistics after the 256 pooled descriptor values.
DISK_STAT_NAMES = ("log_keypoints", "score_mean", "score_std", "top_score", "grid_cover", "grid_entropy",
                   "desc_coherence", "peak_ratio")

_DESC_DIM = 128
_NMS_WINDOW = 5
_TOP = 64
_GRID = 4


class DiskBackbone(Backbone):
    """Frame embeddings from DISK's dense descriptors and detection scores (module docstring).

    Parameters
    ----------
    weights : str or Path, optional
        The DISK checkpoint (``depth-save.pth``); default the one ``egocp weights install
        lightglue`` installed (:func:`egocp.predictors.weights.lightglue_weight_paths`).
        Loaded with ``torch.load(..., weights_only=True)``.
    size : (int, int)
        ``(width, height)`` the frames are resized to; both multiples of 16.
    device : str
        Where the network runs.
    batch_size, cache_dir, progress, flush_every
        As :class:`~egocp.difficulty.backbones.Backbone`.
    model : kornia.feature.DISK, optional
        Use this network instead of loading one (tests with random weights).

    Raises
    ------
    MissingWeightsError
        Where the checkpoint is not on this machine; the message says how to install it.
    """

    name = "disk"
    dim = 2 * _DESC_DIM + len(DISK_STAT_NAMES)
    VERSION = 1

    def __init__(self, weights=None, size=(112, 64), device: str = "cpu", batch_size: int = 16, cache_dir=None,
                 progress: bool = True, flush_every: int = 2048, model=None):
        super().__init__(batch_size=batch_size, cache_dir=cache_dir, progress=progress, flush_every=flush_every)
        import torch

        w, h = (int(size[0]), int(size[1]))
        if w < 32 or h < 32 or w % 16 or h % 16:
            raise ValueError(f"size: both sides must be multiples of 16 and at least 32, got {tuple(size)}")
        self.size = (w, h)
        self.device = torch.device(device)
        if model is None:
            path = Path(weights) if weights is not None else _installed_checkpoint()
            if not path.is_file():
                raise MissingWeightsError(f"DISK weights: no checkpoint at {path}; install them with "
                                          f"`egocp weights install lightglue`")
            import kornia.feature as KF

            model = KF.DISK()
            state = torch.load(str(path), map_location="cpu", weights_only=True)
            model.load_state_dict(state.get("extractor", state))
            self.source = str(path)
        else:
            self.source = "in-memory model"
        self.model = model.to(self.device).eval()
        self._identity = None

    def identity(self) -> str:
        """``disk-v<version>-<w>x<h>-<hash of the weights>``."""
        if self._identity is None:
            h = hashlib.sha256()
            for k, t in sorted(self.model.state_dict().items()):
                h.update(k.encode())
                h.update(t.detach().cpu().contiguous().numpy().tobytes())
            self._identity = f"{self.name}-v{self.VERSION}-{self.size[0]}x{self.size[1]}-{h.hexdigest()[:12]}"
        return self._identity

    def preprocess(self, images):
        """RGB uint8 images -> float tensor (B, 3, h, w) in [0, 1] at :attr:`size`."""
        import cv2
        import torch

        w, h = self.size
        arr = []
        for im in images:
            im = np.asarray(im)
            if im.ndim != 3 or im.shape[2] != 3 or im.dtype != np.uint8:
                raise ValueError(f"image: expected an RGB uint8 array (H, W, 3), got {im.dtype} {im.shape}")
            arr.append(im if im.shape[:2] == (h, w) else cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA))
        x = torch.from_numpy(np.ascontiguousarray(np.stack(arr))).permute(0, 3, 1, 2).float() / 255.0
        return x.to(self.device)

    def embed_images(self, images) -> np.ndarray:
        """Embeddings (B, 264) float32 of RGB uint8 images."""
        import torch

        images = list(images)
        out = np.empty((len(images), self.dim), dtype=np.float32)
        with torch.inference_mode():
            for start in range(0, len(images), self.batch_size):
                x = self.preprocess(images[start:start + self.batch_size])
                heat, desc = self.model.heatmap_and_dense_descriptors(x)
                out[start:start + len(x)] = pool_disk(heat, desc).cpu().numpy()
        return out


def _installed_checkpoint() -> Path:
    from egocp.predictors.weights import lightglue_weight_paths

    return Path(lightglue_weight_paths("disk")["detector"])


def pool_disk(heat, desc):
    """The embedding of :class:`DiskBackbone` from DISK's raw outputs.

    Parameters
    ----------
    heat : torch.Tensor, shape (B, 1, H, W)
        Detection scores (logits).
    desc : torch.Tensor, shape (B, 128, H, W)
        Dense descriptors (not normalised).

    Returns
    -------
    torch.Tensor, shape (B, 264), float32
    """
    import torch
    import torch.nn.functional as F

    B, _, H, W = heat.shape
    d = F.normalize(desc.float(), dim=1).flatten(2)                  # (B, 128, HW)
    mean, spread = d.mean(dim=2), d.std(dim=2)
    s = heat.float()
    peaks = (s == F.max_pool2d(s, _NMS_WINDOW, stride=1, padding=_NMS_WINDOW // 2)) & (s > 0)
    n_peaks = peaks.flatten(1).sum(dim=1).float()
    flat = s.flatten(1)
    score_mean, score_std = flat.mean(dim=1), flat.std(dim=1)
    top = flat.topk(min(_TOP, flat.shape[1]), dim=1).values.mean(dim=1)
    cells = F.adaptive_max_pool2d(peaks.float(), _GRID).flatten(1)             # (B, 16): any detection
    counts = F.adaptive_avg_pool2d(peaks.float(), _GRID).flatten(1)            # detection density per cell
    p = counts / counts.sum(dim=1, keepdim=True).clamp_min(1e-12)
    entropy = -(p * torch.log2(p.clamp_min(1e-12))).sum(dim=1) / np.log2(_GRID * _GRID)
    stats = torch.stack([torch.log1p(n_peaks / (H * W / 1000.0)), score_mean, score_std, top, cells.mean(dim=1),
                         entropy, mean.norm(dim=1), (top - score_mean) / score_std.clamp_min(1e-6)], dim=1)
    return torch.cat([mean, spread, stats], dim=1).float()
