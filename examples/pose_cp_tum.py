"""Pose-level conformal regions on a real trajectory: RGBD-SLAM on TUM RGB-D fr1/xyz.

Pairs the RGBD-SLAM estimate with the motion-capture ground truth by timestamp (nearest,
at most 20 ms apart), splits the pairs at random into calibration and test halves,
calibrates :class:`egocp.PoseCP` (geodesic score, balanced rotation weight fitted on the
calibration half) and prints the region (degrees, metres) and the test coverage.

Usage::

    python examples/pose_cp_tum.py [FOLDER] [--alpha 0.1] [--seed 0] [--w-rot balanced]

FOLDER holds ``tum_fr1_xyz_rgbdslam_estimate.txt`` and ``tum_fr1_xyz_groundtruth.txt``
(default: ``../shared/data/real`` beside the repository).

The split is random, not first half / second half: split CP's guarantee needs calibration
and test pairs to be exchangeable, and a SLAM estimate's error drifts along the sequence.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from egocp import PoseCP
from egocp.data import associate, read_tum

ESTIMATE = "tum_fr1_xyz_rgbdslam_estimate.txt"
GROUND_TRUTH = "tum_fr1_xyz_groundtruth.txt"
DEFAULT_FOLDER = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=DEFAULT_FOLDER,
                    help=f"folder of the two TUM files (default: {DEFAULT_FOLDER})")
    ap.add_argument("--alpha", type=float, default=0.1, help="miscoverage level (default 0.1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random split (default 0)")
    ap.add_argument("--w-rot", default="balanced",
                    help="rotation weight: a number or 'balanced' (default)")
    args = ap.parse_args(argv)

    missing = [name for name in (ESTIMATE, GROUND_TRUTH) if not (args.folder / name).is_file()]
    if missing:
        sys.exit(f"pose_cp_tum: {', '.join(missing)} not found in {args.folder}; pass the folder "
                 "that holds the TUM fr1/xyz files as the first argument")
    try:
        try:
            w_rot = args.w_rot if args.w_rot == "balanced" else float(args.w_rot)
        except ValueError:
            raise ValueError(f"--w-rot: expected a number or 'balanced', got {args.w_rot!r}") from None
        pcp = PoseCP(alpha=args.alpha, score="geodesic", w_rot=w_rot)
    except ValueError as exc:
        ap.error(str(exc))

    est, gt = read_tum(args.folder / ESTIMATE), read_tum(args.folder / GROUND_TRUTH)
    ia, ib = associate(est.timestamps, gt.timestamps, 0.02)
    true, pred = gt.poses[ib], est.poses[ia]
    order = np.random.default_rng(args.seed).permutation(len(true))
    cal, test = order[: len(order) // 2], order[len(order) // 2:]

    pcp.calibrate(true[cal], pred[cal])
    region = pcp.region_size()
    covered = pcp.covers(true[test], pred[test])
    print(f"fr1_xyz: {len(true)} estimate/ground-truth pairs; random split (seed {args.seed}): "
          f"{len(cal)} calibration, {len(test)} test")
    print(pcp)
    print(f"region: rotation {float(region.rotation_deg):.3f} deg (exact centre), "
          f"translation {float(region.translation):.4f} m (exact rotation)")
    print(f"test coverage: {covered.mean():.3f} (1 - alpha = {1 - args.alpha:.2f}, guaranteed on "
          "average over random splits)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
