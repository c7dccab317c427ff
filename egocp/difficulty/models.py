"""Difficulty models: the Stage-1 visual MLP and the Stage-2 Bridge MLP.

Both are small regressors onto the log of a pose score, trained on the source
participant only (P01 in the paper) and evaluated elsewhere:

* Stage 1 maps a frame's image embedding (DINOv2 ViT-S/14 CLS + mean patch, or the
  handcrafted ``image-stats``) to ``log`` of the const-vel geodesic score at k = 10.
* Stage 2, the *Bridge*, maps the 20 causal kinematic features of the same frame to Stage
  1's output, so that at test time difficulty is predicted from poses alone (no images).

A difficulty scale is ``sigma = clip(exp(model(x)), floor, ceiling)`` with ``floor`` a fixed
fraction (:data:`SIGMA_FLOOR_FRACTION`) of the median training score and ``ceiling`` the
largest training target: a frame with an absurdly small prediction gets a small but positive
radius instead of being dropped, and a frame whose features lie far outside the source
participant's (another participant's motion) cannot get a sigma thousands of times any seen
in training (on the default synthetic world, before the ceiling, the kinematic model's mean
region on cal-P06 was 1100x standard CP's, from a few such frames).

Training: inputs standardised with training statistics only; a chronological validation
tail (the last ``val_fraction`` of the training frames, never shuffled into training) for
early stopping; AdamW; seeded and deterministic on the CPU. Models save as safetensors
weights plus a JSON config and load with no pickle.
"""

from __future__ import annotations

from egocp._extras import needs

needs("torch", "safetensors", extra="vision", what="egocp.difficulty.models")   # one line naming the extra, not a bare error

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from egocp.geometry.validation import as_real_array
import torch
from safetensors.torch import load_file, save_file

from egocp._io import atomic_write, atomic_write_text

__all__ = ["TrainConfig", "DifficultyRegressor", "train_regressor", "Stage1Model", "BridgeModel",
           "SIGMA_FLOOR_FRACTION"]

#: ``sigma`` is floored at this fraction of the median training score.
SIGMA_FLOOR_FRACTION = 0.05


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of a difficulty regressor (fixed before seeing any test data)."""

    hidden: tuple = (128, 64)
    dropout: float = 0.1
    lr: float = 1e-3
    weight_decay: float = 1e-4
    batch_size: int = 1024
    max_epochs: int = 60
    patience: int = 8
    val_fraction: float = 0.2
    seed: int = 0
    #: ``"mse"`` (the mean log score) or ``"pinball"`` (its ``quantile``-th conditional
    #: quantile: quantile regression, Koenker & Bassett 1978).
    loss: str = "mse"
    quantile: float = 0.9


def _mlp(in_dim: int, hidden, dropout: float) -> torch.nn.Sequential:
    layers, d = [], in_dim
    for h in hidden:
        layers += [torch.nn.Linear(d, h), torch.nn.ReLU(), torch.nn.Dropout(dropout)]
        d = h
    layers.append(torch.nn.Linear(d, 1))
    return torch.nn.Sequential(*layers)


@dataclass
class DifficultyRegressor:
    """A trained regressor ``x -> log score`` with its input standardisation.

    Attributes
    ----------
    net : torch.nn.Sequential
    mean, std : numpy.ndarray, shape (D,)
        Training-set standardisation (source participant only).
    sigma_floor : float
        Smallest ``sigma`` returned (score units).
    sigma_ceiling : float
        Largest ``sigma`` returned: the largest training target, ``exp(max y)``.
    config : TrainConfig
    history : dict
        ``train_loss``, ``val_loss`` per epoch and ``best_epoch``.
    kind : str
        ``"stage1"``, ``"bridge"`` or ``"kinematic"`` (labels only).
    """

    net: torch.nn.Sequential
    mean: np.ndarray
    std: np.ndarray
    sigma_floor: float
    config: TrainConfig
    history: dict = field(default_factory=dict)
    kind: str = "regressor"
    feature_names: list | None = None
    sigma_ceiling: float = float("inf")

    @property
    def in_dim(self) -> int:
        return int(self.mean.shape[0])

    def predict_log(self, X, batch_size: int = 262144) -> np.ndarray:
        """Predicted log scores (N,) of inputs ``X`` (N, D)."""
        X = np.asarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.in_dim:
            raise ValueError(f"X: expected shape (N, {self.in_dim}), got {X.shape}")
        bad = ~np.isfinite(X)
        if bad.any():
            i = int(np.flatnonzero(bad.any(axis=1))[0])
            raise ValueError(f"X: non-finite feature at row {i}")
        mean = torch.from_numpy(self.mean.astype(np.float32))
        std = torch.from_numpy(self.std.astype(np.float32))
        self.net.eval()
        out = np.empty(len(X), dtype=np.float64)
        with torch.inference_mode():
            for s in range(0, len(X), batch_size):
                z = (torch.from_numpy(X[s: s + batch_size]) - mean) / std
                out[s: s + batch_size] = self.net(z).numpy()[:, 0]
        return out

    def sigma(self, X) -> np.ndarray:
        """Difficulty scales (N,) > 0: ``clip(exp(predict_log(X)), sigma_floor, sigma_ceiling)``."""
        with np.errstate(over="ignore"):   # a log beyond float range is capped by the ceiling anyway
            scale = np.exp(self.predict_log(X))
        return np.clip(scale, self.sigma_floor, max(self.sigma_ceiling, self.sigma_floor))

    # persistence ----------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write ``<path>.safetensors`` (weights, standardisation) and ``<path>.json``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tensors = {f"net.{k}": v.detach().cpu().contiguous() for k, v in self.net.state_dict().items()}
        tensors["mean"] = torch.from_numpy(np.asarray(self.mean, np.float64))
        tensors["std"] = torch.from_numpy(np.asarray(self.std, np.float64))
        weights = path.with_suffix(".safetensors")
        atomic_write(weights, lambda tmp: save_file(tensors, str(tmp)), suffix=".safetensors")
        meta = {"kind": self.kind, "in_dim": self.in_dim, "sigma_floor": self.sigma_floor,
                "sigma_ceiling": None if not np.isfinite(self.sigma_ceiling) else self.sigma_ceiling,
                "config": {**asdict(self.config), "hidden": list(self.config.hidden)},
                "history": self.history, "feature_names": self.feature_names}
        atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=1))
        return weights

    @classmethod
    def load(cls, path) -> "DifficultyRegressor":
        """Read a model written by :meth:`save` (safetensors: no pickle involved)."""
        path = Path(path)
        try:
            meta = json.loads(path.with_suffix(".json").read_text())
            tensors = load_file(str(path.with_suffix(".safetensors")))
        except Exception as exc:  # safetensors raises its own error type for foreign files
            raise ValueError(f"{path}: cannot load the difficulty model ({type(exc).__name__}: {exc})") from None
        cfg = TrainConfig(**{**meta["config"], "hidden": tuple(meta["config"]["hidden"])})
        net = _mlp(int(meta["in_dim"]), cfg.hidden, cfg.dropout)
        state = {k[4:]: v for k, v in tensors.items() if k.startswith("net.")}
        missing, unexpected = net.load_state_dict(state, strict=False)
        if missing or unexpected:
            raise ValueError(f"{path}: weights do not match the config (missing {missing}, unexpected {unexpected})")
        return cls(net, tensors["mean"].numpy(), tensors["std"].numpy(), float(meta["sigma_floor"]), cfg,
                   meta.get("history", {}), meta.get("kind", "regressor"), meta.get("feature_names"),
                   float("inf") if meta.get("sigma_ceiling") is None else float(meta["sigma_ceiling"]))


def _loss_fn(config: TrainConfig):
    """The training loss of ``config``: mean squared error, or the pinball (check) loss
    ``mean(max(tau * r, (tau - 1) * r))`` of the residual ``r = y - f(x)`` at ``tau = quantile``,
    whose minimiser is the conditional ``tau``-quantile."""
    if config.loss == "mse":
        return torch.nn.functional.mse_loss
    if config.loss != "pinball":
        raise ValueError(f"config.loss: expected 'mse' or 'pinball', got {config.loss!r}")
    tau = float(config.quantile)
    if not 0.0 < tau < 1.0:
        raise ValueError(f"config.quantile: must be in (0, 1), got {config.quantile!r}")

    def pinball(pred, target):
        r = target - pred
        return torch.maximum(tau * r, (tau - 1.0) * r).mean()

    return pinball


def train_regressor(X, y, config: TrainConfig = TrainConfig(), kind: str = "regressor",
                    sigma_floor: float | None = None, feature_names=None,
                    progress: bool = False) -> DifficultyRegressor:
    """Fit an MLP ``X -> y`` with a chronological validation tail and early stopping.

    Parameters
    ----------
    X : array_like, shape (N, D)
        Inputs in time order (the last ``val_fraction`` of rows validate).
    y : array_like, shape (N,)
        Targets (log scores).
    config : TrainConfig
    kind : str
        Label stored with the model.
    sigma_floor : float, optional
        Floor of :meth:`DifficultyRegressor.sigma`; default
        ``SIGMA_FLOOR_FRACTION * median(exp(y))``.

    Returns
    -------
    DifficultyRegressor
        The weights of the epoch with the lowest validation loss (``config.loss``: the mean
        squared error, or the pinball loss of ``config.quantile``).

    Notes
    -----
    The batch size is ``min(config.batch_size, max(64, n_train // 64))``, so that small
    source sets still get enough gradient steps per epoch (recorded in ``history``).
    """
    from tqdm.auto import tqdm

    loss_fn = _loss_fn(config)
    X = np.asarray(X, dtype=np.float64)
    y = as_real_array(y, "y")
    if X.ndim != 2 or y.shape != (len(X),):
        raise ValueError(f"X, y: expected (N, D) and (N,), got {X.shape} and {y.shape}")
    for name, arr in (("X", X), ("y", y)):
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad.reshape(len(arr), -1).any(axis=1))[0])
            raise ValueError(f"{name}: non-finite value at row {i}")
    n_val = max(1, int(round(config.val_fraction * len(X))))
    if len(X) - n_val < 2:
        raise ValueError(f"X: need more training rows than {len(X)}")
    tr, va = slice(0, len(X) - n_val), slice(len(X) - n_val, len(X))
    mean = X[tr].mean(axis=0)
    std = X[tr].std(axis=0)
    std = np.where(std > 1e-12, std, 1.0)
    Z = torch.from_numpy(((X - mean) / std).astype(np.float32))
    T = torch.from_numpy(y.astype(np.float32))[:, None]
    gen = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    net = _mlp(X.shape[1], config.hidden, config.dropout)
    if config.loss == "pinball":
        # the pinball loss's gradient has a fixed size per row, so from a zero output the net
        # would spend its epochs walking towards the targets' level: start at their quantile
        with torch.no_grad():
            net[-1].bias.fill_(float(np.quantile(y[tr], config.quantile)))
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    Ztr, Ttr, Zva, Tva = Z[tr], T[tr], Z[va], T[va]
    # small training sets get smaller batches: at least ~64 gradient steps per epoch
    batch = int(min(config.batch_size, max(64, len(Ztr) // 64)))
    best, best_state, best_epoch, bad_epochs = np.inf, None, -1, 0
    history = {"train_loss": [], "val_loss": [], "batch_size": batch}
    for epoch in tqdm(range(config.max_epochs), desc=f"training {kind}", disable=not progress):
        net.train()
        perm = torch.randperm(len(Ztr), generator=gen)
        total = 0.0
        for s in range(0, len(perm), batch):
            idx = perm[s: s + batch]
            opt.zero_grad()
            loss = loss_fn(net(Ztr[idx]), Ttr[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        net.eval()
        with torch.inference_mode():
            val = float(loss_fn(net(Zva), Tva))
        history["train_loss"].append(total / len(perm))
        history["val_loss"].append(val)
        if val < best - 1e-6:
            best, best_epoch, bad_epochs = val, epoch, 0
            best_state = {k: v.clone() for k, v in net.state_dict().items()}
        else:
            bad_epochs += 1
            if bad_epochs >= config.patience:
                break
    net.load_state_dict(best_state)
    history["best_epoch"] = best_epoch
    floor = float(SIGMA_FLOOR_FRACTION * np.median(np.exp(y))) if sigma_floor is None else float(sigma_floor)
    return DifficultyRegressor(net, mean, std, floor, config, history, kind,
                               None if feature_names is None else list(feature_names), float(np.exp(y.max())))


class Stage1Model:
    """Stage 1: image embedding -> log const-vel score (a :class:`DifficultyRegressor`)."""

    @staticmethod
    def fit(embeddings, log_scores, config: TrainConfig = TrainConfig(), **kw) -> DifficultyRegressor:
        return train_regressor(embeddings, log_scores, config, kind="stage1", **kw)


class BridgeModel:
    """Stage 2 (Bridge): causal kinematic features -> Stage 1's output."""

    @staticmethod
    def fit(features, stage1_log, config: TrainConfig = TrainConfig(hidden=(64, 32)), **kw) -> DifficultyRegressor:
        return train_regressor(features, stage1_log, config, kind="bridge", **kw)
