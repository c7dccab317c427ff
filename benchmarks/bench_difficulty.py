"""Speed of the difficulty models: training on 56k frames and sigma inference.

* Stage 1 (768-dim cached embeddings, the size of DINOv2 ViT-S/14 CLS + mean patch) and
  Stage 2 (20 kinematic features) trained on 56,000 frames, as P01 of the paper;
  target: both together < 60 s on this CPU.
* Bridge sigma inference in frames/s against a plain numpy forward pass of the same MLP
  (the baseline in the same run); target >= 1 M frames/s.
* kinematic_features anchors/s on a 200k-frame video.

Usage: python benchmarks/bench_difficulty.py [--frames 56000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from egocp.data import Video
from egocp.data.synthetic import STYLES, default_kitchen, simulate_video
from egocp.difficulty import BridgeModel, Stage1Model, TrainConfig, kinematic_features
from egocp.geometry import Poses


def numpy_forward(model, X):
    """The same MLP (Linear + ReLU layers) as a plain numpy forward pass."""
    Z = ((X - model.mean) / model.std).astype(np.float32)
    layers = [m for m in model.net if hasattr(m, "weight")]
    for i, lin in enumerate(layers):
        Z = Z @ lin.weight.detach().numpy().T + lin.bias.detach().numpy()
        if i < len(layers) - 1:
            Z = np.maximum(Z, 0)
    return Z[:, 0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=56000)
    args = ap.parse_args()
    n = args.frames
    rng = np.random.default_rng(0)
    emb = rng.normal(size=(n, 768)).astype(np.float32)
    feats = rng.normal(size=(n, 20))
    y = emb[:, :8].sum(axis=1) * 0.1 + feats[:, 0] * 0.5 + 0.1 * rng.normal(size=n)
    t0 = time.perf_counter()
    stage1 = Stage1Model.fit(emb, y, TrainConfig())
    t1 = time.perf_counter() - t0
    target = stage1.predict_log(emb)
    t0 = time.perf_counter()
    bridge = BridgeModel.fit(feats, target, TrainConfig(hidden=(64, 32)))
    t2 = time.perf_counter() - t0
    print(f"training on {n} frames: Stage 1 {t1:.1f} s ({len(stage1.history['val_loss'])} epochs), "
          f"Bridge {t2:.1f} s ({len(bridge.history['val_loss'])} epochs); total {t1 + t2:.1f} s "
          f"| target 60 s: {60 / (t1 + t2):.2f}x")

    X = rng.normal(size=(2_000_000, 20))
    bridge.sigma(X[:1000])
    t0 = time.perf_counter()
    bridge.sigma(X)
    t_torch = time.perf_counter() - t0
    t0 = time.perf_counter()
    numpy_forward(bridge, X)
    t_np = time.perf_counter() - t0
    print(f"sigma inference: {len(X) / t_torch / 1e6:.2f} M frames/s | numpy forward "
          f"{len(X) / t_np / 1e6:.2f} M frames/s | ratio {t_np / t_torch:.2f}x | target 1 M/s: "
          f"{len(X) / t_torch / 1e6:.2f}x")

    sim = simulate_video(STYLES["P07"], default_kitchen(), 200_000, rng)
    video = Video("P07_01", np.arange(1, 200_001), Poses(sim["R"], sim["c"], validate=False))
    kinematic_features(video, video.frames[:100])
    t0 = time.perf_counter()
    kinematic_features(video)
    dt = time.perf_counter() - t0
    print(f"kinematic_features: {200_000 / dt / 1e3:.0f} k anchors/s on a 200k-frame video")


if __name__ == "__main__":
    main()
