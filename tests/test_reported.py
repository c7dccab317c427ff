"""egocp.study.reported: the paper's reported numbers beside this run's (Table 3; Table 1 is tested
with page 01's figures in test_plots_gap.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.study.reported import reported_comparison

SPLITS = {"cal-P06": ("P06", ("P07", "P08")), "cal-P10": ("P10", ("P06", "P07"))}
HORIZONS = [10, 20]


def adaptive_rows(coverage=0.9) -> pd.DataFrame:
    """A stand-in for adaptive_table: two methods on every split and horizon, const-vel."""
    return pd.DataFrame([{"split": s, "predictor": "const-vel", "k": k, "method": m, "coverage": coverage,
                          "q4_own": 0.6, "q4_sigma": 0.7}
                         for s in SPLITS for k in HORIZONS for m in ("std-cp", "bridge")])


def test_reported_comparison_applies_the_identity_to_standard_cp_only():
    paper = pd.DataFrame([
        {"table": 3, "setting": "cal=P06 test=P07", "predictor": "const-vel", "k": 10, "method": m, "metric": metric,
         "value": v} for m in ("std-cp", "bridge")
        for metric, v in (("overall_coverage", 0.938), ("q4_coverage_by_own_score", 0.751))]
        + [{"table": 3, "setting": "cal=P06 test=P07", "predictor": "const-vel", "k": 99, "method": "std-cp",
            "metric": "overall_coverage", "value": 0.9},
           {"table": 2, "setting": "x", "predictor": "const-vel", "k": 10, "method": "std-cp",
            "metric": "overall_coverage", "value": 0.5}])
    out = reported_comparison(paper, adaptive_rows(), SPLITS, HORIZONS)
    assert len(out) == 2 and set(out.method) == {"std-cp", "bridge"}
    std = out[out.method == "std-cp"].iloc[0]
    assert std.paper_q4_identity == pytest.approx(0.752) and std.here_coverage == 0.9
    assert np.isnan(out[out.method == "bridge"].paper_q4_identity.iloc[0])
