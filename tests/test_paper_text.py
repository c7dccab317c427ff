"""The write-up's run-dependent sentences are chosen from the run's results."""

import pandas as pd

from egocp.study.report.paper_text import bridge_name, depth_source, run_sentences


def test_the_bridge_and_the_depth_are_named_as_they_ran():
    assert bridge_name("dinov2-vits14") == "DINOv2-Bridge"
    assert "not DINOv2" in bridge_name("disk") and "not DINOv2" in bridge_name("image-stats")
    assert "not the MonoDepth2 network" in depth_source(["const-vel", "monodepth2-simulated-depth"])
    assert depth_source(["monodepth2"]) == "the MonoDepth2 network"
    assert "did not run" in depth_source(["const-vel"])


def test_run_sentences_follow_the_results(tmp_path):
    run = {"backbone": {"backbone": "disk"},
           "predictors": {"const-vel": {"backend": "const-vel"}, "monodepth2": {"backend": "monodepth2-simulated-depth"}}}
    pd.DataFrame({"backbone": ["disk", "image-stats"], "rho_score": [0.31, -0.1], "rho_kinematic": [0.2, 0.2]}).to_csv(
        tmp_path / "stage1_quality.csv", index=False)
    pd.DataFrame({"rot_share_median": [2.3e-6, 4.0e-6]}).to_csv(tmp_path / "geo_overlap.csv", index=False)
    pd.DataFrame({"score": ["geodesic", "balanced", "balanced"], "radius_deg": [180.0, 31.7, 99.0],
                  "overlap_with_geodesic": [1.0, 0.62, 0.7]}).to_csv(tmp_path / "geo_vs_euclidean.csv", index=False)
    rows = [{"split": "cal-P06", "k": k, "method": m, "coverage": c, "q_min": q, "radius_ratio": r, "shortfall": f,
             "meets": f == 0, "spearman_cal": rho, "recommended": "pooled"}
            for k, m, c, q, r, f, rho in [(10, "pooled", 0.9, 0.86, 0.8, 0.0, 0.5), (10, "bridge", 0.8, 0.5, 3, 3.0, 0.1),
                                          (20, "pooled", 0.81, 0.6, 0.9, 0.4, 0.5)]]
    pd.DataFrame(rows).to_csv(tmp_path / "adaptive_transfer.csv", index=False)
    out = run_sentences(tmp_path, run)
    assert out["EgoBridgeName"].startswith("DISK-Bridge")
    assert "DISK's pretrained descriptors" in out["EgoBackboneLimitation"] and r"\rho=0.31" in out["EgoBackboneLimitation"]
    assert "simulated depth" in out["EgoDepthSource"]
    assert out["EgoRotShare"] == r"$4.0\times10^{-6}$"
    assert out["EgoBalancedRotBound"] == r"31.7--99.0$^\circ$" and out["EgoOverlapBalanced"] == "0.62--0.70"
    assert "in 1 of 2 split and horizon cells" in out["EgoTransferLimitation"]
    assert "cal-P06, $k=20$" in out["EgoTransferLimitation"]
    assert "recommended causal method" in out["EgoTransferLimitation"] and "pooled in 2 of 2" in out["EgoTransferLimitation"]
    # without results, nothing is claimed
    bare = run_sentences(tmp_path / "missing", {"backbone": {"backbone": "dinov2-vits14"}, "predictors": {}})
    assert bare["EgoTransferLimitation"] == "" and bare["EgoRotShare"] == "n/a"
    assert bare["EgoBackboneLimitation"].startswith("Stage 1 used DINOv2")
