"""Speed of the pose predictors on this machine, against baselines in the same run.

* const-vel: predictions/s of the compiled kernel against the numpy screw route
  (``compose(T_i, se3_power(relative_pose(T_{i-1}, T_i), k))``); target >= 5 M/s.
* sift, lightglue, monodepth2: predictions/s on a rendered synthetic video at 228x128 and
  456x256, with feature reuse (``predict_many`` over k = 10, 20, 30: each frame's
  features once) and without (one ``predict`` per k); the ratio is the reuse speed-up.
  Targets on 2 cores: sift >= 15 frames/s at 456x256 with reuse. A predictor whose weights
  are missing is reported as skipped with the reason.
* lightglue-configs: LightGlue configurations (DISK/ALIKED, keypoints, ALIKED top-k, network
  depth, adaptive depth/width, torch threads, feature batching) on one rendered low-motion
  synthetic video (``P02`` style, 228x128), each ``LightGluePredictor(**cfg).predict_many(video,
  (10, 20, 30))`` in the same process on the same frames, one configuration after the other
  (``--lg-rounds`` repeats the round and keeps each configuration's fastest). An *anchor* is
  one frame ``i`` with its three predictions (predictions / 3); anchors/s are given per
  CPU-second of this process (``time.process_time``: robust to other processes on the
  machine; with 2 threads it counts both) and per wall-second, with the ratio to DISK-1024
  (the default until 2026-12, run as it was:
  ``LightGluePredictor(**LightGluePredictor.DISK_1024, batch_size=8, channels_last=False)``).
  Accuracy at k = 10 against the ground truth: median rotation error (deg) and camera-centre
  error (mm) of the non-fallback anchors and of all anchors, and the fallback fraction over
  all predictions. Target: the default >= 3x DISK-1024's anchors/s
  at no worse median rotation error (non-fallback, k = 10) and no higher fallback fraction.

Usage: python benchmarks/bench_predictors.py [--frames 240] [--device cpu]
       python benchmarks/bench_predictors.py --only lightglue-configs [--lg-set full] [--lg-frames 120]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from egocp.data import Video, load_epic_fields, make_synthetic
from egocp.data.synthetic import STYLES, SyntheticFrames, default_kitchen, simulate_video
from egocp.geometry import Poses, compose, relative_pose, rotation_angle, se3_power
from egocp.predictors import get_predictor
from egocp.predictors.const_vel import extrapolate_constant_velocity
from egocp.predictors.matching import LightGluePredictor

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


#: The configuration every LightGlue configuration is compared with: DISK with 1024 keypoints,
#: the default until 2026-12, run as it was then (features of 8 frames per forward pass, default
#: memory layout).
LG_OLD = {**LightGluePredictor.DISK_1024, "batch_size": 8, "channels_last": False}
LG_BASELINE = ("disk-1024 (old default)", LG_OLD)
_ALIKED = {"features": "aliked", "n_layers": None, "depth_confidence": 0.95, "detection_threshold": 0.0}
#: The LightGlue configurations of ``--lg-set quick``: label and LightGluePredictor arguments
#: (``_threads``: the torch thread count to run it with, default 1). "default" is
#: ``LightGluePredictor()``.
LG_QUICK = [
    LG_BASELINE,
    ("aliked-256 thr0.2 L9", {**_ALIKED, "max_keypoints": 256, "detection_threshold": 0.2}),
    ("aliked-256 top-k L9", {**_ALIKED, "max_keypoints": 256}),
    ("default (new)", {}),
]
#: ``--lg-set full``: LG_QUICK and the other candidates.
LG_FULL = [
    LG_BASELINE,
    ("disk-512", {**LG_OLD, "max_keypoints": 512}),
    ("disk-256", {**LG_OLD, "max_keypoints": 256}),
    ("disk-1024 no adapt (-1/-1)", {**LG_OLD, "depth_confidence": -1, "width_confidence": -1}),
    ("disk-1024 batch 1 chan-last", {**LG_OLD, "batch_size": 1, "channels_last": True}),
    ("disk-1024 L4 no-adapt", {**LG_OLD, "n_layers": 4, "depth_confidence": -1}),
    ("aliked-512 thr0.2 L9", {**_ALIKED, "max_keypoints": 512, "detection_threshold": 0.2}),
    LG_QUICK[1],
    ("aliked-512 top-k L9", {**_ALIKED, "max_keypoints": 512}),
    LG_QUICK[2],
    ("aliked-256 top-k L9 no adapt", {**_ALIKED, "max_keypoints": 256, "depth_confidence": -1,
                                      "width_confidence": -1}),
    ("aliked-192 top-k L9", {**_ALIKED, "max_keypoints": 192}),
    ("aliked-128 top-k L9", {**_ALIKED, "max_keypoints": 128}),
    ("aliked-256 top-k L4 no-adapt", {"max_keypoints": 256}),
    ("aliked-192 top-k L5 no-adapt", {"n_layers": 5}),
    ("aliked-192 top-k L4 adapt .95", {"depth_confidence": 0.95}),
    ("aliked-192 top-k L3 no-adapt", {"n_layers": 3}),
    ("aliked-128 top-k L4 no-adapt", {"max_keypoints": 128}),
    LG_QUICK[3],
    ("default, 2 threads", {"_threads": 2}),
    ("default, batch 8", {"batch_size": 8}),
    ("default, std memory layout", {"channels_last": False}),
]


def _lg_video(frames: int, participant: str = "P02", size=(228, 128)) -> Video:
    """One synthetic video of ``participant``'s motion style, its first ``frames`` frames rendered up front."""
    tmp = tempfile.mkdtemp(prefix="egocp-bench-lg-")
    make_synthetic(tmp, participants=[participant], frames=max(frames * 4, 400), image_size=size, render=False,
                   progress=False)
    video = max(load_epic_fields(tmp)[participant].videos, key=len)
    images = InMemoryFrames(video, video.frames[:frames])
    return Video(video.id, video.frames[:frames], video.poses[:frames], video.camera, images)


def _lg_accuracy(out: dict) -> dict:
    p = out[10]
    rot = rotation_angle(p.true.R, p.pred.R)
    cerr = np.linalg.norm(p.true.c - p.pred.c, axis=1)
    ok = ~np.asarray(p.fallback, bool)
    n_pred = sum(len(q) for q in out.values())

    def med(x):
        return float(np.median(x)) if len(x) else float("nan")

    causes: dict = {}
    for q in out.values():
        for c in np.asarray(getattr(q, "fallback_cause", np.where(q.fallback, "fallback", "")))[q.fallback]:
            causes[str(c)] = causes.get(str(c), 0) + 1
    return {"n_pred": n_pred, "fallback": sum(int(np.sum(q.fallback)) for q in out.values()) / max(n_pred, 1),
            "causes": " ".join(f"{c}:{n}" for c, n in sorted(causes.items())) or "-",
            "fallback10": float(np.mean(p.fallback)) if len(p) else float("nan"),
            "rot10_ok": med(rot[ok]), "rot10_all": med(rot), "c10_ok": med(cerr[ok]), "c10_all": med(cerr),
            "matches10": med(p.n_matches) if p.n_matches is not None else float("nan")}


def bench_lightglue_configs(frames: int = 120, configs=None, rounds: int = 1, participant: str = "P02",
                            device: str = "cpu") -> list:
    """Anchors/s and accuracy of LightGlue configurations on the same frames (see the module docstring).

    Returns the rows of the table (dicts) and prints it.
    """
    import torch

    configs = list(LG_QUICK if configs is None else configs)
    if configs[0][0] != LG_BASELINE[0]:
        configs.insert(0, LG_BASELINE)
    video = _lg_video(frames, participant)
    n0 = torch.get_num_threads()
    print(f"lightglue-configs: video {video.id} ({participant} style), {len(video)} frames at "
          f"{video.camera.width}x{video.camera.height}, k = {KS}, torch threads default 1 (process had {n0}), "
          f"{rounds} round(s)", flush=True)
    rows = {label: None for label, _ in configs}
    for r in range(rounds):
        for label, cfg in configs:
            cfg = dict(cfg)
            threads = int(cfg.pop("_threads", 1))
            try:
                predictor = LightGluePredictor(progress=False, device=device, **cfg)
            except (FileNotFoundError, ValueError, ImportError) as exc:
                print(f"  {label}: skipped ({exc})", flush=True)
                rows.pop(label, None)
                continue
            torch.set_num_threads(threads)
            try:
                m = predictor.matcher  # warm-up outside the timing: first-call allocations, oneDNN set-up
                f = m.features(video.image(int(video.frames[0])))
                m.match(f, m.features(video.image(int(video.frames[10]))))
                w0, c0 = time.perf_counter(), time.process_time()
                out = predictor.predict_many(video, KS)
                wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            finally:
                torch.set_num_threads(n0)
            row = rows.get(label)
            if row is None:
                row = rows[label] = {"label": label, "threads": threads, **_lg_accuracy(out),
                                     "wall": wall, "cpu": cpu}
            else:
                row["wall"], row["cpu"] = min(row["wall"], wall), min(row["cpu"], cpu)
            print(f"  [{r + 1}/{rounds}] {label}: {row['n_pred'] / 3 / cpu:5.2f} anchors per CPU-s, "
                  f"{row['n_pred'] / 3 / wall:5.2f} per wall-s", flush=True)
    rows = [row for row in rows.values() if row is not None]
    base = next((row for row in rows if row["label"] == LG_BASELINE[0]), None)
    head = (f"{'configuration':30s} {'thr':>3s} {'frames/s':>8s} {'anch/CPU-s':>10s} {'ratio':>6s} "
            f"{'anch/wall-s':>11s} {'ratio':>6s} {'CPU-s/anch':>10s} {'fallback':>8s} {'fb k10':>6s} "
            f"{'rot10 ok':>8s} {'rot10 all':>9s} {'c10 ok':>7s} {'c10 all':>7s} {'match10':>7s}  fallback causes")
    print(head)
    print("-" * len(head))
    for row in rows:
        anchors = row["n_pred"] / 3
        row["anchors_per_cpu_s"], row["anchors_per_wall_s"] = anchors / row["cpu"], anchors / row["wall"]
        row["frames_per_wall_s"] = len(video) / row["wall"]
        row["ratio_cpu"] = row["ratio_wall"] = float("nan")
        if base is not None:
            row["ratio_cpu"] = row["anchors_per_cpu_s"] / (base["n_pred"] / 3 / base["cpu"])
            row["ratio_wall"] = row["anchors_per_wall_s"] / (base["n_pred"] / 3 / base["wall"])
        print(f"{row['label']:30s} {row['threads']:3d} {row['frames_per_wall_s']:8.2f} "
              f"{row['anchors_per_cpu_s']:10.2f} {row['ratio_cpu']:5.2f}x {row['anchors_per_wall_s']:11.2f} "
              f"{row['ratio_wall']:5.2f}x {row['cpu'] / anchors:10.3f} {row['fallback']:8.3f} "
              f"{row['fallback10']:6.3f} {row['rot10_ok']:8.4f} {row['rot10_all']:9.4f} {row['c10_ok']:7.2f} "
              f"{row['c10_all']:7.2f} {row['matches10']:7.0f}  {row['causes']}")
    print("(frames/s and anchors/wall-s: wall clock; anch/CPU-s: per CPU-second of this process; ratios against "
          f"{LG_BASELINE[0]}; rot10 in degrees and c10 in mm at k = 10, 'ok' = non-fallback anchors; match10: "
          "median LightGlue matches at k = 10)")
    new = next((row for row in rows if row["label"] == "default (new)"), None)
    if base is not None and new is not None:
        good = (new["ratio_cpu"] >= 3 and new["rot10_ok"] <= base["rot10_ok"] and new["fallback"] <= base["fallback"])
        print(f"target (default >= 3x {LG_BASELINE[0]} anchors/s, rot10 ok <= {base['rot10_ok']:.4f} deg, "
              f"fallback <= {base['fallback']:.3f}): {new['ratio_cpu']:.2f}x per CPU-s ({new['ratio_wall']:.2f}x "
              f"wall), rot10 ok {new['rot10_ok']:.4f}, fallback {new['fallback']:.3f}: "
              f"{'met' if good else 'NOT met'}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--skip-visual", action="store_true")
    ap.add_argument("--only", choices=["const-vel", "visual", "lightglue-configs"],
                    help="run one part only (lightglue-configs: the LightGlue configuration comparison)")
    ap.add_argument("--lightglue-configs", action="store_true",
                    help="also run the LightGlue configuration comparison (--only lightglue-configs runs it alone)")
    ap.add_argument("--lg-set", choices=["quick", "full"], default="quick",
                    help="LightGlue configurations: quick (4, about 5 minutes at 120 frames on 2 cores) or full "
                         "(22, about 30 minutes)")
    ap.add_argument("--lg-frames", type=int, default=120, help="frames of the LightGlue comparison video")
    ap.add_argument("--lg-rounds", type=int, default=1, help="rounds over the configurations (fastest kept)")
    ap.add_argument("--lg-participant", default="P02", help="motion style of the LightGlue comparison video")
    args = ap.parse_args()

    def lightglue_configs():
        bench_lightglue_configs(args.lg_frames, LG_FULL if args.lg_set == "full" else LG_QUICK,
                                max(1, args.lg_rounds), args.lg_participant, args.device)

    if args.only == "lightglue-configs":
        lightglue_configs()
        return
    if args.only in (None, "const-vel"):
        bench_const_vel()
    if args.only == "const-vel" or (args.skip_visual and args.only is None):
        if args.lightglue_configs:
            lightglue_configs()
        return
    for size in ((228, 128), (456, 256)):
        bench_visual("sift", size, args.frames, {})
        bench_visual("lightglue", size, args.frames // 2, {"device": args.device})
        bench_visual("monodepth2", size, args.frames, {"depth": "simulated"})
    if args.lightglue_configs:
        lightglue_configs()


if __name__ == "__main__":
    main()
