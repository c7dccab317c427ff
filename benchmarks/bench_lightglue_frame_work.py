"""LightGlue with each frame's own work reused across its pairs, against kornia's forward per pair.

A frame with anchors every ``anchor_stride`` frames and horizons k = 10, 20, 30 is in up to six
pairs. Kornia's LightGlue forward computes, on every pair, the positional encoding, the input
projection and layer 0's self-attention of both frames, which depend on one frame alone;
:class:`egocp.predictors.matching.LightGlueMatcher` computes them once per frame
(``reuse_frame_work``, :meth:`~egocp.predictors.matching.LightGlueMatcher._frame_work`).

On one rendered synthetic participant (``--participant``, ``--frames``; the configuration of
the default profile, :data:`egocp.study.run.profiles.FAST_LIGHTGLUE`, every ``--stride``-th anchor),
``predict_many(video, (10, 20, 30))`` runs on every video with the reference path and with the
reused work, alternating, ``--rounds`` times each, in this process on one torch thread. Printed:
CPU seconds of each path (``time.process_time``, robust to other jobs on the machine) for the
whole prediction and for the matching alone, the ratios, and whether every prediction is the
same to the bit (matches, inliers, fallbacks, poses), with the number of anchors that differ.

Usage: python benchmarks/bench_lightglue_frame_work.py [--participant P06] [--frames 600] [--rounds 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participant", default="P06")
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--stride", type=int, default=10, help="anchor_stride (the profiles': 10)")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()

    import cv2
    import torch

    from egocp.data import load_epic_fields, make_synthetic
    from egocp.predictors import get_predictor
    from egocp.study.run.profiles import FAST_LIGHTGLUE

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as root:
        make_synthetic(root, participants=[args.participant], frames=args.frames, seed=0, render=True,
                       progress=False)
        videos = load_epic_fields(root, progress=False)[args.participant].videos
        p = get_predictor("lightglue", **FAST_LIGHTGLUE, anchor_stride=args.stride, progress=False)
        m = p.matcher
        match = m.match
        spent = {"match": 0.0}

        def timed_match(fa, fb):
            t = time.process_time()
            try:
                return match(fa, fb)
            finally:
                spent["match"] += time.process_time() - t

        m.match = timed_match
        total = {False: 0.0, True: 0.0}
        matching = {False: 0.0, True: 0.0}
        out = {False: {}, True: {}}
        for _ in range(args.rounds):
            for reuse in (False, True):
                m.reuse_frame_work = reuse
                for v in videos:
                    spent["match"] = 0.0
                    t = time.process_time()
                    out[reuse][v.id] = p.predict_many(v, (10, 20, 30))
                    total[reuse] += time.process_time() - t
                    matching[reuse] += spent["match"]
    anchors = differ = pairs = 0
    for vid, preds in out[False].items():
        for k, a in preds.items():
            b = out[True][vid][k]
            same = ((a.n_matches == b.n_matches) & (a.n_inliers == b.n_inliers) & (a.fallback == b.fallback)
                    & (a.pred.R == b.pred.R).all(axis=(1, 2)) & (a.pred.c == b.pred.c).all(axis=1))
            anchors += len(a)
            differ += int((~same).sum())
            pairs += int((a.n_matches > 0).sum())
    r = args.rounds
    print(f"LightGlue ({FAST_LIGHTGLUE['features']}, {FAST_LIGHTGLUE['max_keypoints']} keypoints, "
          f"{FAST_LIGHTGLUE['n_layers']} layers), {args.participant} {args.frames} frames, anchor_stride "
          f"{args.stride}, k = 10, 20, 30: {anchors} predictions, {pairs} matched pairs; CPU s per round")
    print(f"  predict_many  reference {total[False] / r:7.2f}  reused {total[True] / r:7.2f}  "
          f"ratio {total[False] / total[True]:.2f}x")
    print(f"  matching      reference {matching[False] / r:7.2f}  reused {matching[True] / r:7.2f}  "
          f"ratio {matching[False] / matching[True]:.2f}x")
    print(f"  predictions equal to the bit: {'yes' if differ == 0 else 'no'} ({differ} of {anchors} anchors differ)")
    if differ:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
