"""Verdicts are Holm-corrected tests on bootstrap standard errors with three outcomes, never
comparisons of point estimates."""

import numpy as np
import pandas as pd
import pytest

from egocp.study.findings import (HALF_GAP_Q4, adaptive_verdicts, count_sentence, gap_verdicts, geo_verdicts,
                                  verdict)


@pytest.mark.parametrize("lo, hi, below, want", [
    (0.70, 0.85, True, "holds"), (0.92, 0.97, True, "inverts"), (0.85, 0.95, True, "cannot tell"),
    (0.01, 0.05, False, "holds"), (-0.05, -0.01, False, "inverts"), (np.nan, 0.2, False, "cannot tell"),
])
def test_one_intervals_word_is_the_side_of_the_line_it_is_on(lo, hi, below, want):
    line = 0.9 if below else 0.0
    assert verdict(lo, hi, line, holds_below=below) == want


def _gap(q4, se):
    n = len(q4)
    q4, se = np.asarray(q4, float), np.asarray(se, float)
    return pd.DataFrame({"participant": [f"P{i:02d}" for i in range(n)], "predictor": "const-vel", "k": 10,
                         "q4c_displacement": q4, "q4c_displacement_se": se,
                         "q4c_displacement_lo": q4 - 2 * se, "q4c_displacement_hi": q4 + 2 * se})


def test_table1_holds_below_the_target_minus_the_margin_and_equivalence_needs_a_narrow_interval():
    gap = _gap([0.60, 0.84, 0.895, 0.90, np.nan], [0.02, 0.005, 0.01, 0.04, 0.01])
    got = gap_verdicts(gap, alpha=0.1)
    # 0.84 is below 0.9 surely, but not below 0.85; 0.895 +- 0.01 lies within 0.9 +- 0.05; 0.90 +- 0.04 does not surely
    assert list(got.verdict) == ["holds", "cannot tell", "equivalent", "cannot tell"]
    assert got.p_holm[0] < 0.05 and (got.p_holm >= got.p - 1e-15).all()
    assert count_sentence(got, "one threshold misses hard frames") == (
        "one threshold misses hard frames: holds in 1 of 4 cells (Holm, level 0.05); equivalent within ±0.05 in 1; "
        "cannot tell in the rest (2)")
    half = gap_verdicts(gap, alpha=0.1, line=HALF_GAP_Q4)
    assert list(half.verdict[:2]) == ["holds", "cannot tell"]              # 0.84 is no half gap


def test_holm_takes_back_a_cell_that_one_test_alone_would_count():
    # one cell at z = -2 (p = 0.023) holds alone; among ten such cells Holm needs p <= 0.005
    alone = gap_verdicts(_gap([0.85 - 2 * 0.01], [0.01]), alpha=0.1)
    family = gap_verdicts(_gap([0.85 - 2 * 0.01] * 10, [0.01] * 10), alpha=0.1)
    assert list(alone.verdict) == ["holds"] and set(family.verdict) == {"cannot tell"}


def test_gap_verdicts_need_the_standard_error():
    with pytest.raises(ValueError, match="q4c_displacement_se"):
        gap_verdicts(_gap([0.6], [0.01]).drop(columns="q4c_displacement_se"))


def test_table3_verdict_reads_the_paired_difference_in_the_top_displacement_quartile_with_coverage_beside_it():
    rows = []
    for split, diff, se in (("cal-P06", 0.10, 0.02), ("cal-P10", 0.0, 0.005)):
        for stratum, d in (("all", -0.03), ("Q4", diff)):
            rows.append({"split": split, "predictor": "const-vel", "k": 10, "method": "bridge", "stratum": stratum,
                         "coverage": 0.87, "reference_coverage": 0.90, "difference": d, "difference_se": se,
                         "difference_lo": d - 2 * se, "difference_hi": d + 2 * se})
    got = adaptive_verdicts(pd.DataFrame(rows), "bridge", "Q4")
    assert list(got.split) == ["cal-P06", "cal-P10"] and list(got.verdict) == ["holds", "equivalent"]
    assert list(got.coverage) == [0.87, 0.87] and list(got.reference_coverage) == [0.90, 0.90]


def test_table2_has_one_family_per_compared_score():
    geo = pd.DataFrame({"predictor": "const-vel", "k": [10, 20, 10, 20],
                        "score": ["vector", "vector", "chordal", "chordal"],
                        "geodesic_displacement_ratio": [1.5, 1.02, 1.0, 1.0],
                        "geodesic_displacement_ratio_se": [0.05, 0.05, 0.0, 0.0],
                        "geodesic_displacement_ratio_lo": [1.4, 0.92, 1.0, 1.0],
                        "geodesic_displacement_ratio_hi": [1.6, 1.12, 1.0, 1.0]})
    got = geo_verdicts(geo)
    assert list(got.score) == ["vector", "vector", "chordal", "chordal"]
    assert list(got.verdict) == ["holds", "cannot tell", "equivalent", "equivalent"]   # chordal ranks like geodesic


def test_the_papers_sentences_count_the_score_verdicts_and_explain_the_shift_from_the_stored_tables(tmp_path):
    from egocp.study.report.paper_text import finding_sentences

    pd.DataFrame({"predictor": "const-vel", "k": [10, 10, 20], "score": ["geodesic", "vector", "vector"],
                  "geodesic_displacement_ratio": [1.0, 1.5, 1.02],
                  "geodesic_displacement_ratio_se": [0.0, 0.05, 0.05],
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
    assert ("against the raw-vector score it holds in 1 of 2 cross-participant cells (Holm, level 0.05); equivalent "
            "within $\\pm$0.05 in 0; cannot tell in the rest (1)") in said["EgoGeoVerdict"]
    assert "chordal" not in said["EgoGeoVerdict"]                          # the table has no chordal rows
    shift = said["EgoShiftSentence"]
    assert shift.startswith("At $k=10$ (const-vel): Calibrated on P10")
    assert "above the own threshold of 1 of the 2 test participants" in shift
    assert "over-covers 0 of them and under-covers 1" in shift
    assert said["EgoGapVerdict"] == said["EgoAdaptiveVerdict"] == "n/a"     # their tables are absent
