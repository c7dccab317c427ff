"""Verdicts are chosen by intervals, never by point estimates."""

import numpy as np
import pandas as pd
import pytest

from egocp.study.findings import (adaptive_verdicts, count_sentence, finding_summary, gap_verdicts, verdict)


@pytest.mark.parametrize("lo, hi, below, want", [
    (0.70, 0.85, True, "holds"), (0.92, 0.97, True, "inverts"), (0.85, 0.95, True, "no difference"),
    (0.01, 0.05, False, "holds"), (-0.05, -0.01, False, "inverts"), (np.nan, 0.2, False, "no difference"),
])
def test_a_verdict_is_the_side_of_the_line_the_whole_interval_is_on(lo, hi, below, want):
    line = 0.9 if below else 0.0
    assert verdict(lo, hi, line, holds_below=below) == want


def test_gap_verdicts_judge_the_calibration_edged_quartile_not_the_point_estimate():
    gap = pd.DataFrame({"participant": ["P01", "P02", "P03", "P04"], "predictor": "const-vel", "k": 10,
                        "q4c_displacement": [0.80, 0.88, 0.95, np.nan],
                        "q4c_displacement_lo": [0.75, 0.80, 0.91, np.nan],
                        "q4c_displacement_hi": [0.85, 0.93, 0.99, np.nan]})
    got = gap_verdicts(gap, alpha=0.1)
    assert list(got.verdict) == ["holds", "no difference", "inverts"]      # P02's 0.88 < 0.9, but not surely
    assert count_sentence(got, "one threshold misses hard frames") == \
        "one threshold misses hard frames: holds in 1 of 3 cells, no difference in 1, inverts in 1"
    assert finding_summary(got) == "mixed"


def test_adaptive_verdicts_read_the_paired_difference_from_standard_cp():
    table = pd.DataFrame({"split": ["cal-P06", "cal-P10", "cal-P06"], "predictor": "const-vel", "k": 10,
                          "method": ["bridge", "bridge", "std-cp"], "score": "geodesic",
                          "vs_std_q4_own": [0.10, 0.02, 0.0], "vs_std_q4_own_lo": [0.05, -0.03, 0.0],
                          "vs_std_q4_own_hi": [0.15, 0.07, 0.0]})
    got = adaptive_verdicts(table, "bridge")
    assert list(got.split) == ["cal-P06", "cal-P10"] and list(got.verdict) == ["holds", "no difference"]
    assert finding_summary(got) == "no difference"                     # one of two cells is not a majority
    assert finding_summary(got.iloc[:1]) == "holds"


def test_the_papers_sentences_count_the_score_verdicts_and_explain_the_shift_from_the_stored_tables(tmp_path):
    from egocp.study.report.paper_text import finding_sentences

    pd.DataFrame({"predictor": "const-vel", "k": [10, 10, 20], "score": ["geodesic", "vector", "vector"],
                  "geodesic_displacement_ratio": [1.0, 1.5, 1.02],
                  "geodesic_displacement_ratio_lo": [1.0, 1.3, 0.95],
                  "geodesic_displacement_ratio_hi": [1.0, 1.7, 1.1]}).to_csv(tmp_path / "geo_vs_euclidean.csv")
    pd.DataFrame({"split": "cal-P10", "predictor": "const-vel", "k": 10, "score": "geodesic",
                  "role": ["calibration", "test", "test"], "participant": ["P10", "P06", "P12"], "n": 100,
                  "threshold": [150.0, 270.0, 140.0], "displacement_median": [8.8, 15.0, 8.4],
                  "std_coverage": [np.nan, 0.56, 0.92], "std_coverage_lo": [np.nan, 0.51, 0.88],
                  "std_coverage_hi": [np.nan, 0.61, 0.95], "oracle_coverage": [np.nan, 0.95, 0.90],
                  "oracle_coverage_lo": [np.nan, 0.91, 0.84], "oracle_coverage_hi": [np.nan, 0.98, 0.95],
                  "block_frames": 100}).to_csv(tmp_path / "adaptive_shift.csv")
    said = finding_sentences(tmp_path)
    assert "in 1 of 2 cross-participant cells, cannot be told apart in 1 and moves slower in 0" in said["EgoGeoVerdict"]
    shift = said["EgoShiftSentence"]
    assert shift.startswith("At $k=10$ (const-vel): Calibrated on P10")
    assert "above the own threshold of 1 of the 2 test participants" in shift
    assert "over-covers 0 of them and under-covers 1" in shift
    assert said["EgoGapVerdict"] == said["EgoAdaptiveVerdict"] == "n/a"     # their tables are absent
