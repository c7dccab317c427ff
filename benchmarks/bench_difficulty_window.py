"""How well the causal difficulty ranks the errors, by window: the table behind its default.

For each window, the Spearman rank correlation of the estimate's causal angular speed
(:class:`egocp.difficulty.causal.CausalSpeed`, the speed ``egocp calibrate`` stratifies by)
with the rotation error, over all pairs of a run with ``split="none"`` (every pair calibrates,
so nothing is held back and the correlation is over the whole trajectory):

* TUM fr1/xyz, RGBD-SLAM (already in the ground truth's frame: no alignment) and
* TUM fr2/desk, ORB-SLAM (monocular: Sim(3)-aligned), the development trajectories on which
  the default window was chosen (the shortest window that holds several poses of a 30 Hz
  tracker, 0.1 s: about 3 frames, where both rank the errors best), and
* the Quest 2 pair (a headset's inside-out tracking against OptiTrack, SE(3)-aligned), held
  out: it was not looked at to choose the window; its column confirms the choice.

The files are read from ``../shared/data/real`` relative to the repository (``--data``); a
pair whose files are absent is skipped with a message. Not a timed test; a few seconds.

Usage: python benchmarks/bench_difficulty_window.py [--data DIR] [--windows 0.05 0.1 0.2 0.5 1.0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from scipy.stats import spearmanr

from egocp.calibrate import CalibrateOptions, run_calibrate
from egocp.difficulty.causal import DEFAULT_WINDOW_S

_DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"

#: (column label, estimate file, ground-truth file, alignment), development pairs first.
PAIRS = (
    ("fr1/xyz RGBD-SLAM (none)", "tum_fr1_xyz_rgbdslam_estimate.txt", "tum_fr1_xyz_groundtruth.txt", "none"),
    ("fr2/desk ORB-SLAM (sim3)", "tum_fr2_desk_orbslam_estimate.txt", "tum_fr2_desk_groundtruth.txt", "sim3"),
    ("Quest 2 (se3, held out)", "quest2_traj1_estimate.txt", "quest_traj1_groundtruth.txt", "se3"),
)


def rank_correlation(est: Path, gt: Path, alignment: str, window: float) -> float:
    """Spearman correlation of the causal angular speed over ``window`` s with the rotation error.

    Over every pair with a defined speed of a ``split="none"`` run of ``(est, gt)``.
    """
    r = run_calibrate(CalibrateOptions(cal_est=est, cal_gt=gt, split="none", alignment=alignment,
                                       difficulty="angular", difficulty_window=window))
    d, err = r.frames["difficulty"], r.frames["rotation_error_deg"]
    ok = d == d                                                       # frames with a speed (not NaN)
    return float(spearmanr(d[ok], err[ok]).statistic)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=_DEFAULT_DATA, help="the folder of the real pairs")
    ap.add_argument("--windows", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.5, 1.0], metavar="S",
                    help="the windows, seconds")
    args = ap.parse_args()
    pairs = []
    for label, est, gt, align in PAIRS:
        if (args.data / est).is_file() and (args.data / gt).is_file():
            pairs.append((label, args.data / est, args.data / gt, align))
        else:
            print(f"bench_difficulty_window: skipping {label}: {est} or {gt} is not in {args.data}")
    if not pairs:
        return
    print("Spearman correlation of the causal angular speed with the rotation error, all pairs (split none); "
          f"default window {DEFAULT_WINDOW_S:g} s")
    print(f"{'window s':>8}  " + "  ".join(f"{p[0]:>26}" for p in pairs))
    for w in args.windows:
        cells = [f"{rank_correlation(est, gt, align, w):26.2f}" for _, est, gt, align in pairs]
        print(f"{w:8g}  " + "  ".join(cells))


if __name__ == "__main__":
    main()
