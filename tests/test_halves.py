"""The oracle calibration (each test participant's own first half) and the group-bys that
compare every method with it: the second-half table and the shift table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.study.findings import geo_verdicts, shift_sentence
from egocp.study.halves import HALVES_COLUMNS, SHIFT_COLUMNS, second_half_table, shift_table
from egocp.study.methods import SplitRows, first_halves, get_method


def anchor_rows(scales: dict, n: int = 600, stride: int = 2, seed: int = 0) -> tuple[pd.DataFrame, np.ndarray]:
    """Rows of participants whose scores have the given scale, two videos each, in time order."""
    rng = np.random.default_rng(seed)
    parts, scores = [], []
    for pid, scale in scales.items():
        for v in range(2):
            m = n // 2
            parts.append(pd.DataFrame({"participant": pid, "video": f"{pid}_v{v}",
                                       "anchor": np.arange(m) * stride + 1}))
            scores.append(scale * rng.exponential(size=m))
    return pd.concat(parts, ignore_index=True), np.concatenate(scores)


def test_first_halves_split_each_participant_in_time_and_guard_the_horizon():
    rows = pd.DataFrame({"participant": ["A"] * 10 + ["B"] * 6, "video": ["a"] * 10 + ["b1"] * 3 + ["b2"] * 3,
                         "anchor": list(range(0, 20, 2)) + [0, 2, 4, 0, 2, 4]})
    first, second = first_halves(rows, k=4)
    # A: rows 0-4 first (anchors 0..8, last target 12); rows 5, 6 (anchors 10, 12) left out
    # B: rows 10-12 first (video b1); its second half starts a new video, so nothing is guarded
    np.testing.assert_array_equal(first, [0, 1, 2, 3, 4, 10, 11, 12])
    np.testing.assert_array_equal(second, [7, 8, 9, 13, 14, 15])
    assert not set(first) & set(second)


def test_the_oracle_calibration_covers_each_participant_from_its_own_first_half():
    # participant Q's scores are four times P's: one threshold from P would under-cover Q
    rows, score = anchor_rows({"P": 1.0, "Q": 4.0}, n=4000)
    region = get_method("oracle-calibration", alpha=0.1).fit(None, k=10).calibrate(SplitRows(np.zeros(0))).predict(
        SplitRows(score, rows=rows))
    first, second = first_halves(rows, 10)
    np.testing.assert_array_equal(region.positions, second)
    pid = rows["participant"].to_numpy()[second]
    covered = score[second] <= region.radius
    for p in ("P", "Q"):
        assert 0.87 <= covered[pid == p].mean() <= 0.93, (p, covered[pid == p].mean())
    # one threshold per participant, Q's about four times P's
    assert len(np.unique(region.radius[pid == "P"])) == 1
    ratio = region.radius[pid == "Q"][0] / region.radius[pid == "P"][0]
    assert 3 < ratio < 5.5
    assert region.n_cal == len(first) and region.sigma is None


def stored_regions(seed: int = 0) -> pd.DataFrame:
    """Stored regions of one cell: P calibrates, Q (twice P's scale) and R (P's scale) are
    tested; std-cp has one threshold from P, oracle-calibration one per test participant."""
    rng = np.random.default_rng(seed)
    cal_rows, cal_score = anchor_rows({"P": 1.0}, n=3000, seed=seed + 1)
    test_rows, test_score = anchor_rows({"Q": 2.0, "R": 1.0}, n=3000, seed=seed + 2)
    cell = {"split": "cal-P", "predictor": "const-vel", "k": 10, "score": "geodesic"}
    q = np.quantile(cal_score, 0.9)

    def frame(rows, score, method, role, radius):
        out = rows.assign(**cell, method=method, role=role, score_value=score,
                          displacement=score * rng.uniform(0.5, 1.5, len(score)), radius=radius)
        out["covered"] = pd.array(np.where(role == "test", score <= radius, False), dtype="boolean")
        return out

    oracle = get_method("oracle-calibration").fit(None, k=10).calibrate(SplitRows(np.zeros(0))).predict(
        SplitRows(test_score, rows=test_rows))
    sub = test_rows.iloc[oracle.positions].reset_index(drop=True)
    return pd.concat([frame(cal_rows, cal_score, "std-cp", "calibration", np.nan),
                      frame(test_rows, test_score, "std-cp", "test", np.full(len(test_score), q)),
                      frame(sub, test_score[oracle.positions], "oracle-calibration", "test", oracle.radius)],
                     ignore_index=True)


def test_every_method_is_compared_with_the_oracle_calibration_on_the_same_second_halves():
    regions = stored_regions()
    halves = second_half_table(regions)
    assert list(halves.columns) == list(HALVES_COLUMNS)
    by = halves.set_index("method")
    n_second = int((regions["method"] == "oracle-calibration").sum())
    assert by.loc["std-cp", "n_test"] == by.loc["oracle-calibration", "n_test"] == n_second
    # std-cp from P under-covers Q (twice P's scale): its paired difference is below 0
    assert by.loc["std-cp", "vs_reference_coverage_hi"] < 0
    assert by.loc["oracle-calibration", "vs_reference_coverage"] == 0
    assert 0.86 <= by.loc["oracle-calibration", "coverage"] <= 0.94
    for stat in ("coverage", "vs_reference_coverage"):
        assert (halves[f"{stat}_lo"] <= halves[stat] + 1e-12).all() and (halves[stat] <= halves[f"{stat}_hi"] + 1e-12).all()


def test_the_shift_table_puts_each_participants_own_threshold_beside_the_calibration_one():
    shift = shift_table(stored_regions())
    assert list(shift.columns) == list(SHIFT_COLUMNS)
    by = shift.set_index("participant")
    assert by.loc["P", "role"] == "calibration" and np.isnan(by.loc["P", "std_coverage"])
    assert by.loc["Q", "threshold"] > 1.6 * by.loc["P", "threshold"]
    assert by.loc["Q", "std_coverage_hi"] < 0.9            # under-covered: its scores are larger
    assert by.loc["R", "std_coverage_lo"] < 0.9 < by.loc["R", "std_coverage_hi"] + 0.02
    assert 0.85 <= by.loc["Q", "oracle_coverage"] <= 0.95
    sentence = shift_sentence(shift, "cal-P", k=10)
    assert "Calibrated on P" in sentence and "under-covers 1" in sentence
    assert shift_sentence(shift, "cal-X", k=10) == ""


@pytest.mark.parametrize("ratio, se, expected", [(1.4, 0.1, "holds"), (1.005, 0.01, "equivalent"),
                                                  (0.8, 0.05, "cannot tell"), (1.04, 0.05, "cannot tell")])
def test_the_geodesic_verdict_is_tested_on_the_ratios_standard_error(ratio, se, expected):
    geo = pd.DataFrame({"predictor": ["const-vel", "const-vel"], "k": [10, 10], "score": ["geodesic", "vector"],
                        "geodesic_displacement_ratio": [1.0, ratio], "geodesic_displacement_ratio_se": [0.0, se],
                        "geodesic_displacement_ratio_lo": [1.0, ratio - 2 * se],
                        "geodesic_displacement_ratio_hi": [1.0, ratio + 2 * se]})
    v = geo_verdicts(geo, against=("vector",))
    assert list(v["score"]) == ["vector"] and v["verdict"].iloc[0] == expected
