"""A small convolutional network trained from scratch on the source participant's frames.

The baseline beside the pretrained backbones (DISK, DINOv2) and the handcrafted image
statistics: does a network that learns its own filters on P01's rendered frames, for the
Stage-1 target itself, find in the images what the others do not? Two backbones:

- :class:`ThumbnailBackbone` (``"thumbnail"``): the frame, area-downsampled to
  ``56 x 32`` pixels, as ``3 * 32 * 56 = 5376`` values in [0, 1] (channel-first: R plane, G
  plane, B plane, each row-major). The raw-pixel baseline of a linear probe, and the cached
  input of the network (so that a frame is rendered once a run, not once per use).
- :class:`SmallCnnBackbone` (``"small-cnn"``): a four-layer network (three 3x3 conv + ReLU
  + 2x2 max-pool blocks of :attr:`CnnConfig.channels` channels, global average pooling, one
  fully connected ReLU layer of :attr:`CnnConfig.feature_dim` units, a linear head) trained on
  the thumbnails of the source participant's Stage-1 rows to regress Stage 1's target, ``log``
  of the const-vel geodesic score at ``k`` (:func:`egocp.difficulty.pipeline.stage1_targets`).
  Its embedding is the penultimate layer (:attr:`CnnConfig.feature_dim` values, after the
  ReLU), on which Stage 1 is then trained like on any other backbone's.

Training: inputs standardised per channel with the training thumbnails' mean and standard
deviation (stored in the network); a chronological validation tail (the last
``val_fraction`` of the rows, never shuffled in) chooses the epoch; AdamW; mean squared error.
It is seeded and deterministic on the CPU (the global torch RNG is left as it was), so the
same rows give the same weights and the same :meth:`SmallCnnBackbone.identity`. Weights save
as safetensors with a JSON config and load with no pickle.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from egocp._io import atomic_write, atomic_write_text
from egocp.difficulty.backbones import Backbone

__all__ = ["ThumbnailBackbone", "SmallCnnBackbone", "SmallCnn", "CnnConfig", "train_small_cnn", "THUMB_SIZE"]

#: ``(width, height)`` of the thumbnails: the 228 x 128 frames at about a quarter, both sides
#: divisible by the 8 of three 2x2 poolings.
THUMB_SIZE = (56, 32)


class ThumbnailBackbone(Backbone):
    """The frame, downsampled (area interpolation) to ``size``: ``3 * h * w`` float32 in [0, 1].

    Parameters
    ----------
    size : (int, int)
        ``(width, height)``; both at least 8.
    batch_size, cache_dir, progress, flush_every
        As :class:`~egocp.difficulty.backbones.Backbone`.
    """

    name = "thumbnail"
    VERSION = 1

    def __init__(self, size=THUMB_SIZE, batch_size: int = 64, cache_dir=None, progress: bool = True,
                 flush_every: int = 2048):
        super().__init__(batch_size=batch_size, cache_dir=cache_dir, progress=progress, flush_every=flush_every)
        w, h = int(size[0]), int(size[1])
        if w < 8 or h < 8:
            raise ValueError(f"size: need at least 8x8 pixels, got {tuple(size)}")
        self.size = (w, h)
        self.dim = 3 * w * h

    def identity(self) -> str:
        return f"{self.name}-v{self.VERSION}-{self.size[0]}x{self.size[1]}"

    def thumbnails(self, images) -> np.ndarray:
        """RGB uint8 images (each (H, W, 3)) -> float32 array (B, 3, h, w) in [0, 1]."""
        import cv2

        out = np.empty((len(images), 3, self.size[1], self.size[0]), dtype=np.float32)
        for i, im in enumerate(images):
            im = np.asarray(im)
            if im.ndim != 3 or im.shape[2] != 3 or im.dtype != np.uint8:
                raise ValueError(f"images[{i}]: expected an RGB uint8 array (H, W, 3), got {im.dtype} {im.shape}")
            small = im if im.shape[:2] == self.size[::-1] else cv2.resize(im, self.size, interpolation=cv2.INTER_AREA)
            out[i] = small.transpose(2, 0, 1) / np.float32(255.0)
        return out

    def embed_images(self, images) -> np.ndarray:
        """Flattened thumbnails (B, 3 * h * w) float32."""
        images = list(images)
        return self.thumbnails(images).reshape(len(images), self.dim)


@dataclass(frozen=True)
class CnnConfig:
    """Hyper-parameters of the small CNN (fixed before seeing any evaluation data).

    Attributes
    ----------
    channels : tuple of int
        Output channels of the three conv blocks.
    feature_dim : int
        Units of the penultimate layer (the embedding).
    lr, weight_decay : float
        AdamW.
    batch_size : int
    max_epochs, patience : int
        Early stopping on the chronological validation tail.
    val_fraction : float
    seed : int
    threads : int or None
        Torch CPU threads while training (restored afterwards); None leaves the setting alone.
        A network this small trains fastest on one thread: on two cores shared with other
        work, a step of 32 thumbnails took 0.03 s on one thread and 0.29 s on two.
    """

    channels: tuple = (16, 32, 48)
    feature_dim: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-3
    batch_size: int = 32
    max_epochs: int = 40
    patience: int = 6
    val_fraction: float = 0.2
    seed: int = 0
    threads: int | None = 1

    def __post_init__(self):
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ValueError(f"channels: expected three positive channel counts, got {self.channels!r}")
        if int(self.feature_dim) < 1:
            raise ValueError(f"feature_dim: must be positive, got {self.feature_dim!r}")
        if not 0.0 < float(self.val_fraction) < 1.0:
            raise ValueError(f"val_fraction: must be in (0, 1), got {self.val_fraction!r}")


@functools.lru_cache(maxsize=None)
def _module_class():
    import torch

    class _SmallCnn(torch.nn.Module):
        """Three conv blocks, global average pooling, a ReLU feature layer and a linear head.

        ``forward(x)`` maps thumbnails (B, 3, h, w) in [0, 1] to the predicted log score (B,);
        :meth:`features` to the penultimate layer (B, feature_dim). The per-channel input
        standardisation is part of the network (buffers ``mean``, ``std``, shape (1, 3, 1, 1)).
        """

        def __init__(self, config: CnnConfig):
            super().__init__()
            nn = torch.nn
            c1, c2, c3 = config.channels
            self.register_buffer("mean", torch.zeros(1, 3, 1, 1))
            self.register_buffer("std", torch.ones(1, 3, 1, 1))
            self.conv = nn.Sequential(
                nn.Conv2d(3, c1, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(c1, c2, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
                nn.Conv2d(c2, c3, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2))
            self.fc = nn.Linear(c3, int(config.feature_dim))
            self.head = nn.Linear(int(config.feature_dim), 1)

        def features(self, x):
            z = self.conv((x - self.mean) / self.std)
            return torch.relu(self.fc(z.mean(dim=(2, 3))))

        def forward(self, x):
            return self.head(self.features(x))[:, 0]

    return _SmallCnn


def SmallCnn(config: CnnConfig = CnnConfig()):
    """A fresh (randomly initialised by the current torch RNG) network of ``config``."""
    return _module_class()(config)


def train_small_cnn(thumbs, log_scores, config: CnnConfig = CnnConfig()):
    """Train :func:`SmallCnn` on thumbnails to regress log scores.

    Parameters
    ----------
    thumbs : array_like of float32, shape (N, 3, h, w)
        Thumbnails in [0, 1] (:meth:`ThumbnailBackbone.thumbnails`), in time order (the last
        ``config.val_fraction`` of the rows validate).
    log_scores : array_like, shape (N,)
        Targets (log score units).
    config : CnnConfig

    Returns
    -------
    net : torch.nn.Module
        In eval mode, with the weights of the epoch with the lowest validation loss.
    history : dict
        ``train_loss``, ``val_loss`` per epoch, ``best_epoch``, ``n_train``, ``n_val``.
    """
    import torch

    X = np.asarray(thumbs, dtype=np.float32)
    y = np.asarray(log_scores, dtype=np.float32)
    if X.ndim != 4 or X.shape[1] != 3:
        raise ValueError(f"thumbs: expected shape (N, 3, h, w), got {X.shape}")
    if y.shape != (len(X),):
        raise ValueError(f"log_scores: expected shape ({len(X)},), got {y.shape}")
    if not (np.isfinite(X).all() and np.isfinite(y).all()):
        raise ValueError("thumbs, log_scores: non-finite values")
    n_val = max(1, int(round(config.val_fraction * len(X))))
    n_tr = len(X) - n_val
    if n_tr < 2:
        raise ValueError(f"thumbs: need more training rows than {len(X)}")
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    history = {"train_loss": [], "val_loss": [], "n_train": n_tr, "n_val": n_val}
    with _torch_threads(config.threads):
        net = _train(Xt, yt, n_tr, config, history)
    return net.eval(), history


@contextlib.contextmanager
def _torch_threads(n: int | None):
    """Run the block on ``n`` torch CPU threads (None: as set), restoring the count after."""
    import torch

    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _train(Xt, yt, n_tr: int, config: CnnConfig, history: dict):
    """The training loop of :func:`train_small_cnn` (tensors (N, 3, h, w) and (N,))."""
    import torch

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(config.seed))
        net = SmallCnn(config)
        with torch.no_grad():
            net.mean.copy_(Xt[:n_tr].mean(dim=(0, 2, 3)).view(1, 3, 1, 1))
            net.std.copy_(Xt[:n_tr].std(dim=(0, 2, 3)).clamp_min(1e-3).view(1, 3, 1, 1))
            net.head.bias.fill_(float(yt[:n_tr].mean()))
        gen = torch.Generator().manual_seed(int(config.seed))
        opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        best, best_state, bad = np.inf, None, 0
        for epoch in range(int(config.max_epochs)):
            net.train()
            perm = torch.randperm(n_tr, generator=gen)
            total = 0.0
            for s in range(0, n_tr, int(config.batch_size)):
                idx = perm[s: s + int(config.batch_size)]
                opt.zero_grad()
                loss = torch.nn.functional.mse_loss(net(Xt[idx]), yt[idx])
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            net.eval()
            with torch.inference_mode():
                val = float(torch.nn.functional.mse_loss(net(Xt[n_tr:]), yt[n_tr:]))
            history["train_loss"].append(total / n_tr)
            history["val_loss"].append(val)
            if val < best - 1e-6:
                best, bad = val, 0
                best_state = {k: v.clone() for k, v in net.state_dict().items()}
                history["best_epoch"] = epoch
            else:
                bad += 1
                if bad >= int(config.patience):
                    break
    net.load_state_dict(best_state)
    return net


class SmallCnnBackbone(Backbone):
    """The penultimate layer of a trained :func:`SmallCnn` as a frame embedding.

    Frames go through a :class:`ThumbnailBackbone` (whose thumbnails are cached, in memory and
    under ``cache_dir``), then the network; the network's own outputs are cheap and not cached.
    Build one with :meth:`fit` (train on a participant) or :meth:`load` (saved weights).

    Parameters
    ----------
    net : torch.nn.Module
        A network of ``config`` (:func:`SmallCnn`).
    config : CnnConfig
    size : (int, int)
        The thumbnails' ``(width, height)``.
    batch_size, cache_dir, progress
        As :class:`~egocp.difficulty.backbones.Backbone` (``cache_dir`` holds the thumbnails).
    history : dict, optional
        The training history (:func:`train_small_cnn`), with ``source``, ``k`` and ``n_rows``
        where :meth:`fit` trained it.
    """

    name = "small-cnn"
    VERSION = 1

    def __init__(self, net, config: CnnConfig = CnnConfig(), size=THUMB_SIZE, batch_size: int = 256, cache_dir=None,
                 progress: bool = True, history: dict | None = None):
        super().__init__(batch_size=batch_size, cache_dir=None, progress=progress)
        self.net = net.eval()
        self.config = config
        self.dim = int(config.feature_dim)
        self.thumbnail = ThumbnailBackbone(size, cache_dir=cache_dir, progress=progress)
        self.history = dict(history or {})
        self._identity = None

    @classmethod
    def fit(cls, source, k: int = 10, stage1_stride: int = 1, config: CnnConfig = CnnConfig(), size=THUMB_SIZE,
            cache_dir=None, progress: bool = False, predictions: dict | None = None, **kwargs) -> "SmallCnnBackbone":
        """Train on the source participant's Stage-1 rows and target.

        Parameters
        ----------
        source : Participant
            The source participant (P01), with an image source.
        k, stage1_stride, predictions
            As :func:`egocp.difficulty.fit_difficulty_models`: the rows (every
            ``stage1_stride``-th anchor) and the target (``log`` of the score at ``k``) that
            Stage 1 trains on (:func:`egocp.difficulty.pipeline.stage1_targets`).
        config : CnnConfig
        size, cache_dir, progress, **kwargs
            As the constructor.
        """
        from egocp.difficulty.pipeline import _embed, stage1_targets

        refs, log_s, _ = stage1_targets(source, k, stage1_stride, predictions)
        thumb = ThumbnailBackbone(size, cache_dir=cache_dir, progress=progress)
        X = _embed(thumb, refs).reshape(len(refs), 3, thumb.size[1], thumb.size[0])
        net, history = train_small_cnn(X, log_s, config)
        history.update(source=source.id, k=int(k), n_rows=len(refs))
        out = cls(net, config, size, cache_dir=cache_dir, progress=progress, history=history, **kwargs)
        out.thumbnail = thumb   # its in-memory thumbnails serve the embeddings of the same frames
        return out

    def identity(self) -> str:
        """``small-cnn-v<version>-<w>x<h>-<hash of config and weights>``."""
        if self._identity is None:
            h = hashlib.sha256(json.dumps(asdict(self.config), sort_keys=True).encode())
            for key, t in sorted(self.net.state_dict().items()):
                h.update(key.encode())
                h.update(t.detach().cpu().contiguous().numpy().tobytes())
            w, hh = self.thumbnail.size
            self._identity = f"{self.name}-v{self.VERSION}-{w}x{hh}-{h.hexdigest()[:12]}"
        return self._identity

    def _features(self, thumbs: np.ndarray) -> np.ndarray:
        import torch

        w, h = self.thumbnail.size
        x = torch.from_numpy(np.ascontiguousarray(thumbs, dtype=np.float32).reshape(-1, 3, h, w))
        out = np.empty((len(x), self.dim), dtype=np.float32)
        with torch.inference_mode(), _torch_threads(self.config.threads):
            for s in range(0, len(x), self.batch_size):
                out[s: s + self.batch_size] = self.net.features(x[s: s + self.batch_size]).numpy()
        return out

    def embed_images(self, images) -> np.ndarray:
        """Penultimate-layer features (B, feature_dim) float32 of RGB uint8 images."""
        return self._features(self.thumbnail.thumbnails(list(images)))

    def embed(self, video, frames=None, progress: bool | None = None, image=None) -> np.ndarray:
        """Features (N, feature_dim) float32 of frames of a video, from cached thumbnails
        (``image`` as :meth:`~egocp.difficulty.backbones.Backbone.embed`)."""
        thumbs = self.thumbnail.embed(video, frames, progress=progress, image=image)
        return self._features(thumbs) if len(thumbs) else np.zeros((0, self.dim), dtype=np.float32)

    def predict_log(self, thumbs) -> np.ndarray:
        """The network's own prediction (N,) of the log score from thumbnails (N, 3 * h * w)."""
        import torch

        w, h = self.thumbnail.size
        x = torch.from_numpy(np.ascontiguousarray(thumbs, dtype=np.float32).reshape(-1, 3, h, w))
        with torch.inference_mode(), _torch_threads(self.config.threads):
            return self.net(x).numpy().astype(np.float64)

    # persistence ------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write ``<path>.safetensors`` (the state dict) and ``<path>.json`` (config, size)."""
        from safetensors.torch import save_file

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tensors = {k: v.detach().cpu().contiguous() for k, v in self.net.state_dict().items()}
        weights = path.with_suffix(".safetensors")
        atomic_write(weights, lambda tmp: save_file(tensors, str(tmp)), suffix=".safetensors")
        meta = {"version": self.VERSION, "config": asdict(self.config), "size": list(self.thumbnail.size),
                "history": self.history}
        atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=1, default=str))
        return weights

    @classmethod
    def load(cls, path, **kwargs) -> "SmallCnnBackbone":
        """Read what :meth:`save` wrote (safetensors: no pickle involved)."""
        from safetensors.torch import load_file

        path = Path(path)
        try:
            meta = json.loads(path.with_suffix(".json").read_text())
            state = load_file(str(path.with_suffix(".safetensors")))
        except Exception as exc:  # safetensors raises its own error type for foreign files
            raise ValueError(f"{path}: cannot load the small-cnn weights ({type(exc).__name__}: {exc})") from None
        config = CnnConfig(**{**meta["config"], "channels": tuple(meta["config"]["channels"])})
        net = SmallCnn(config)
        missing, unexpected = net.load_state_dict(state, strict=False)
        if missing or unexpected:
            raise ValueError(f"{path}: weights do not match the config (missing {missing}, unexpected {unexpected})")
        return cls(net, config, tuple(meta["size"]), history=meta.get("history"), **kwargs)
