"""Speed of the synthetic kitchen: rendering frames/s and pose-only generation time.

Baselines in the same run: decoding the same frame from a JPEG (what reading a rendered
dataset from disk costs) and the target rates of the data issue (>= 100 frames/s at
228x128 with motion blur on one core; 12 participants x 20,000 pose-only frames < 10 s).

Usage: python benchmarks/bench_render.py [--frames 300]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

from egocp.data.synthetic import (  # noqa: E402
    KitchenRenderer,
    RenderSettings,
    STYLES,
    default_kitchen,
    make_synthetic,
    simulate_video,
)
from egocp.data.synthetic.generate import _camera  # noqa: E402


def bench_render(size, n: int, blur: bool) -> float:
    kitchen = default_kitchen()
    cam = _camera(size)
    sim = simulate_video(STYLES["P07"], kitchen, n + 1, np.random.default_rng(0))
    r = KitchenRenderer(kitchen, cam.width, cam.height, cam.K, RenderSettings(blur=blur))
    r.render(sim["R"][1], sim["c"][1], 0, 1, sim["R"][0], sim["c"][0])  # warm-up
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        rgb, _ = r.render(sim["R"][i], sim["c"][i], 0, i, sim["R"][i - 1], sim["c"][i - 1])
    fps = n / (time.perf_counter() - t0)
    ok, buf = cv2.imencode(".jpg", rgb)
    t0 = time.perf_counter()
    for _ in range(n):
        cv2.imdecode(buf, cv2.IMREAD_COLOR)
    jpeg_fps = n / (time.perf_counter() - t0)
    print(f"render {cam.width}x{cam.height} blur={blur}: {fps:7.1f} frames/s | JPEG decode "
          f"{jpeg_fps:7.1f} frames/s (render/decode {fps / jpeg_fps:.2f}x)"
          + (f" | target 100 frames/s: {fps / 100:.2f}x" if tuple(size) == (228, 128) and blur else ""))
    return fps


def bench_box_blocks(n: int) -> float:
    """The ray cast with each box cast on the pixel block that can see it, against the same
    cast with every box on the whole image (the renderer before the blocks), same poses."""
    kitchen = default_kitchen()
    cam = _camera((228, 128))
    sim = simulate_video(STYLES["P07"], kitchen, n, np.random.default_rng(0))
    r = KitchenRenderer(kitchen, cam.width, cam.height, cam.K, RenderSettings())
    whole = object.__new__(KitchenRenderer)
    whole.__dict__.update(r.__dict__)
    whole._box_windows = lambda R, c: np.tile([0, r.height, 0, r.width], (len(r._lo), 1))
    seconds = {}
    for name, caster in (("whole image", whole), ("blocks", r)):
        t0 = time.perf_counter()
        for i in range(n):
            caster._cast(sim["R"][i], sim["c"][i])
        seconds[name] = (time.perf_counter() - t0) / n
    same = all(np.array_equal(a, b) for i in range(0, n, 10)
               for a, b in zip(r._cast(sim["R"][i], sim["c"][i])[:3], whole._cast(sim["R"][i], sim["c"][i])[:3]))
    ratio = seconds["whole image"] / seconds["blocks"]
    print(f"ray cast 228x128, {len(kitchen.boxes)} boxes: blocks {seconds['blocks'] * 1e3:.2f} ms/frame, whole image "
          f"{seconds['whole image'] * 1e3:.2f} ms/frame ({ratio:.2f}x), identical: {same}")
    return ratio


def bench_poses() -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        make_synthetic(tmp, frames=20000, render=False, progress=False)
        dt = time.perf_counter() - t0
    print(f"pose-only dataset, 12 participants x 20,000 frames (written as EPIC-Fields JSON): "
          f"{dt:.2f} s | target 10 s: {10 / dt:.2f}x faster than needed")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    bench_render((228, 128), args.frames, blur=True)
    bench_render((228, 128), args.frames, blur=False)
    bench_render((456, 256), args.frames // 3, blur=True)
    bench_box_blocks(args.frames)
    bench_poses()


if __name__ == "__main__":
    main()
