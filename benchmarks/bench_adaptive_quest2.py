"""Adaptive regions on real head-worn tracking: coverage per speed quartile and region size.

The Quest 2 pair (a headset's inside-out tracking against OptiTrack, ../shared/data/real),
SE(3)-aligned on the calibration pairs, split in time (the first half calibrates, the second
tests: not exchangeable, the harder case). For each option, the test coverage in the
calibration-edged quartiles of the estimate's causal angular speed (over the difficulty's
default window, 0.1 s, from the estimate's own poses; edges = quartiles of all calibration
pairs' speed), with block-bootstrap
intervals, and the mean radius relative to standard CP's:

* ``standard``: one threshold from all calibration pairs;
* ``raw speed`` (the foil): normalized CP with sigma = the causal speed itself, all calibration
  pairs (a frame without a speed takes their median; sigma floored at 1e-3 of it);
* ``speed``, ``model``, ``mondrian``: ``PoseCP(difficulty=AffineSpeedSigma() /
  KinematicModelSigma() / MondrianBins())``, fitted on the first half of the calibration pairs
  in time (``fit_fraction`` 0.5), calibrated on the second.

Nothing is chosen on the test half: the window (0.1 s, the difficulty's default, chosen on
the TUM fr1/xyz and fr2/desk development pairs: ``bench_difficulty_window.py``), the model's
feature horizons (0.25 to 2 s), the floor (0.1 of the median fitting score), the bins
(quartiles) and the model's form are fixed in the library; the model's ridge penalty is chosen
by leave-one-out on the fitting pairs.

Aim (egocp issue 28): one option >= 0.85 in every quartile with mean radius within 10 % of
standard CP's. A second table runs ``egocp calibrate``'s own path (:func:`egocp.calibrate.run_calibrate`)
on the default random split (seeds 0-4, means), where the fitting part is a random subset of the
calibration pairs. Not a timed test; about 10 s.

Usage: python benchmarks/bench_adaptive_quest2.py [--data DIR] [--alpha 0.1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from egocp import PoseCP
from egocp.calibrate.steps import align_estimates, pair_poses, read_input, split_pairs
from egocp.conformal.strata import conditional_coverage
from egocp.difficulty.adaptive import AffineSpeedSigma, KinematicModelSigma, MondrianBins
from egocp.difficulty.causal import DEFAULT_WINDOW_S, CausalSpeed

_DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"


def quest2_split(data: Path):
    """The estimate trajectory and the SE(3)-aligned (calibration, test) pairs of a time split."""
    est, _ = read_input(data / "quest2_traj1_estimate.txt", "tum")
    gt, _ = read_input(data / "quest_traj1_groundtruth.txt", "tum")
    pairs = pair_poses(est, gt, "tum", 0.02)
    cal, test, _ = split_pairs(pairs, "time", 0.5)
    cal, test, _, _ = align_estimates(cal, test, "se3", None)
    return est, cal, test


def evaluate(data: Path, alpha: float = 0.1) -> list[dict]:
    """One row per option: its name, the conditional coverage, the mean radius ratio."""
    est, cal, test = quest2_split(data)
    speed = CausalSpeed("angular", DEFAULT_WINDOW_S)
    d_cal = speed.values(est.timestamps, est.poses, at=cal.timestamps)
    d_test = speed.values(est.timestamps, est.poses, at=test.timestamps)

    def row(name, pcp, covered, radius):
        cc = conditional_coverage(covered, d_test, d_cal, definition=speed.definition())
        size = pcp.region_size(**radius) if radius else pcp.region_size()
        rot = np.broadcast_to(size.rotation_deg, (len(test),))
        return {"name": name, "cc": cc, "radius": float(np.mean(np.broadcast_to(pcp.threshold(**radius), (len(test),)))),
                "rotation_deg": float(np.mean(rot)), "translation": float(np.mean(np.broadcast_to(size.translation,
                                                                                                   (len(test),))))}

    rows = []
    std = PoseCP(alpha).calibrate(cal.gt, cal.est)
    rows.append(row("standard", std, std.covers(test.gt, test.est), {}))

    fill = float(np.nanmedian(d_cal))
    raw = lambda d: np.maximum(np.where(np.isnan(d), fill, d), 1e-3 * fill)  # noqa: E731
    foil = PoseCP(alpha).calibrate(cal.gt, cal.est, sigma=raw(d_cal))
    rows.append(row("raw speed (foil)", foil, foil.covers(test.gt, test.est, sigma=raw(d_test)),
                    {"sigma": raw(d_test)}))

    for d in (AffineSpeedSigma(speed), KinematicModelSigma(), MondrianBins(speed)):
        x_cal = d.inputs(est.timestamps, est.poses, at=cal.timestamps)
        x_test = d.inputs(est.timestamps, est.poses, at=test.timestamps)
        pcp = PoseCP(alpha, difficulty=d).calibrate(cal.gt, cal.est, difficulty_inputs=x_cal, times=cal.timestamps)
        rows.append(row(d.name, pcp, pcp.covers(test.gt, test.est, difficulty_inputs=x_test),
                        {"difficulty_inputs": x_test}))
    base = rows[0]["radius"]
    for r in rows:
        r["radius_ratio"] = r["radius"] / base
    return rows


def evaluate_random(data: Path, alpha: float = 0.1, seeds=range(5)) -> list[dict]:
    """Per option, the mean over ``seeds`` of the random split's per-quartile test coverage and mean
    radius ratio, through ``egocp calibrate``'s path (standard and adaptive in one run)."""
    from egocp.calibrate import CalibrateOptions, run_calibrate

    rows = {}
    for method in ("speed", "model", "mondrian"):
        for seed in seeds:
            r = run_calibrate(CalibrateOptions(cal_est=data / "quest2_traj1_estimate.txt",
                                               cal_gt=data / "quest_traj1_groundtruth.txt", alignment="se3",
                                               alpha=alpha, seed=seed, adaptive=method))
            for name, rep in r.conditional_coverage.items():
                ratio = 1.0 if name == "standard" else r.adaptive.radius_summary()["mean_relative_to_standard"]
                if name == "standard" and method != "speed":
                    continue                      # the same standard region in every run of a seed
                acc = rows.setdefault(name, {"name": name, "cov": [], "all": [], "ratio": []})
                acc["cov"].append(rep.coverages)
                acc["all"].append(rep.coverage)
                acc["ratio"].append(ratio)
    return [{"name": a["name"], "coverages": np.mean(a["cov"], axis=0), "coverage": float(np.mean(a["all"])),
             "radius_ratio": float(np.mean(a["ratio"])), "min": np.min(a["cov"], axis=0)} for a in rows.values()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=_DEFAULT_DATA, help="the folder of the Quest 2 pair")
    ap.add_argument("--alpha", type=float, default=0.1)
    args = ap.parse_args()
    if not (args.data / "quest2_traj1_estimate.txt").is_file():
        sys.exit(f"bench_adaptive_quest2: no Quest 2 pair in {args.data} (give --data)")
    rows = evaluate(args.data, args.alpha)
    target = 1 - args.alpha - 0.05
    print(f"Quest 2 pair, --align se3 --split time, alpha {args.alpha}: test coverage per calibration-edged "
          f"quartile of the causal angular speed ({DEFAULT_WINDOW_S:g} s)")
    print(f"{'option':<18} {'Q1':>6} {'Q2':>6} {'Q3':>6} {'Q4':>6} {'all':>6} {'radius/std':>10} "
          f"{'mean deg':>9} {'mean m':>9}  aim")
    for r in rows:
        cov = r["cc"].coverages
        ok = bool(np.all(cov >= target - 1e-12) and r["radius_ratio"] <= 1.10)
        print(f"{r['name']:<18} " + " ".join(f"{c:6.3f}" for c in cov) + f" {r['cc'].coverage:6.3f} "
              f"{r['radius_ratio']:10.3f} {r['rotation_deg']:9.4f} {r['translation']:9.5f}  {'yes' if ok else 'no'}")
    print(f"aim: every quartile >= {target:.2f} and mean radius <= 1.10 x standard CP's")
    print("intervals (95 %, circular block bootstrap over the test frames):")
    for r in rows:
        print(f"  {r['name']:<18} " + "  ".join(f"[{s.interval[0]:.2f}, {s.interval[1]:.2f}]" for s in r["cc"].strata))
    print()
    print(f"Quest 2 pair, --align se3, the default random split (seeds 0-4, means; egocp calibrate --adaptive), "
          f"alpha {args.alpha}:")
    print(f"{'option':<18} {'Q1':>6} {'Q2':>6} {'Q3':>6} {'Q4':>6} {'all':>6} {'radius/std':>10}  worst seed's "
          "lowest quartile  aim")
    for r in evaluate_random(args.data, args.alpha):
        ok = bool(np.all(r["coverages"] >= target - 1e-12) and r["radius_ratio"] <= 1.10)
        print(f"{r['name']:<18} " + " ".join(f"{c:6.3f}" for c in r["coverages"]) + f" {r['coverage']:6.3f} "
              f"{r['radius_ratio']:10.3f}  {np.min(r['min']):27.3f}  {'yes' if ok else 'no'}")


if __name__ == "__main__":
    main()
