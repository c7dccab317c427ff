"""Speed of the pose predictors on this machine, against baselines in the same run.

* const-vel: predictions/s of the compiled kernel against the numpy screw route
  (``compose(T_i, se3_power(relative_pose(T_{i-1}, T_i), k))``); target >= 5 M/s.
* sift, lightglue, monodepth2: predictions/s on a rendered synthetic video at 228x128 and
  456x256, with feature reuse (``predict_many`` over k = 10, 20, 30: each frame's
  features once) and without (one ``predict`` per k); the ratio is the reuse speed-up.
  Targets on 2 cores: sift >= 15 frames/s at 456x256 with reuse. A predictor whose weights
  are missing is reported as skipped with the reason.

Usage: python benchmarks/bench_predictors.py [--frames 240] [--device cpu]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from egocp.data import Video, load_epic_fields, make_synthetic
from egocp.data.synthetic import STYLES, SyntheticFrames, default_kitchen, simulate_video
from egocp.geometry import Poses, compose, relative_pose, se3_power
from egocp.predictors import get_predictor
from egocp.predictors.const_vel import extrapolate_constant_velocity

KS = (10, 20, 30)


def bench_const_vel(n: int = 2_000_000) -> None:
    sim = simulate_video(STYLES["P07"], default_kitchen(), n + 1, np.random.default_rng(0))
    P = Poses(sim["R"], sim["c"], validate=False)
    a, b = P[:-1], P[1:]
    extrapolate_constant_velocity(a[:10], b[:10], 10)  # compile / load the kernel
    t0 = time.perf_counter()
    extrapolate_constant_velocity(a, b, 10)
    t_kernel = time.perf_counter() - t0
    m = n // 10
    t0 = time.perf_counter()
    compose(b[:m], se3_power(relative_pose(a[:m], b[:m]), 10))
    t_numpy = (time.perf_counter() - t0) * n / m
    print(f"const-vel: {n / t_kernel / 1e6:6.2f} M predictions/s | numpy route {n / t_numpy / 1e6:5.2f} M/s "
          f"| ratio {t_numpy / t_kernel:5.1f}x | target 5 M/s: {n / t_kernel / 5e6:.2f}x")


class InMemoryFrames(SyntheticFrames):
    """Synthetic frames rendered once up front and then served from memory (RGB and depth)."""

    def __init__(self, video, frames):
        super().__init__(video.images.meta, video)
        self.rgb = {int(f): video.images.render(int(f)) for f in frames}

    def read(self, video_id, frame):
        return self.rgb[int(frame)][0]

    def depth(self, video_id, frame):
        return self.rgb[int(frame)][1]

    def render(self, frame):
        return self.rgb[int(frame)]


def bench_visual(name: str, size, frames: int, config: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        make_synthetic(tmp, participants=["P02"], frames=max(frames * 4, 400), image_size=size,
                       render=False, progress=False)
        video = max(load_epic_fields(tmp)["P02"].videos, key=len)
        # render every frame once up front: the timings are the predictor's, not the renderer's
        images = InMemoryFrames(video, video.frames[:frames])
        video = Video(video.id, video.frames[:frames], video.poses[:frames], video.camera, images)
        try:
            predictor = get_predictor(name, **config)
            t0 = time.perf_counter()
            out = predictor.predict_many(video, KS)
        except (FileNotFoundError, ValueError, ImportError) as exc:
            print(f"{name} {size[0]}x{size[1]}: skipped ({exc})")
            return
        t_reuse = time.perf_counter() - t0
        n_pred = sum(len(p) for p in out.values())
        fallbacks = sum(p.n_fallback for p in out.values())
        t0 = time.perf_counter()
        for k in KS:
            get_predictor(name, **config).predict(video, k)
        t_plain = time.perf_counter() - t0
        backend = next(iter(out.values())).backend
        target = " | target 15 frames/s" if name == "sift" and tuple(size) == (456, 256) else ""
        print(f"{name} [{backend}] {size[0]}x{size[1]}: {len(video) / t_reuse:6.1f} frames/s "
              f"({n_pred / t_reuse:6.1f} predictions/s over k={KS}) with reuse | {len(video) / t_plain:6.1f} "
              f"frames/s without | reuse speed-up {t_plain / t_reuse:4.2f}x | fallbacks {fallbacks}/{n_pred}"
              + (f"{target}: {len(video) / t_reuse / 15:.2f}x" if target else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--skip-visual", action="store_true")
    args = ap.parse_args()
    bench_const_vel()
    if args.skip_visual:
        return
    for size in ((228, 128), (456, 256)):
        bench_visual("sift", size, args.frames, {})
        bench_visual("lightglue", size, args.frames // 2, {"device": args.device})
        bench_visual("monodepth2", size, args.frames, {"depth": "simulated"})


if __name__ == "__main__":
    main()
