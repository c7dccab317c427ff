"""The study's calibration-and-test intervals: Table 3's effect table and Table 1's block sensitivity."""

import numpy as np
import pandas as pd

from egocp.conformal import SplitCP
from egocp.study.tables.effects import EFFECT_COLUMNS, method_effect_table
from egocp.study.tables.gap import SENSITIVITY_COLUMNS, block_sensitivity_table
from egocp.study.uncertainty import block_rows, cell_interval_columns, recalibrated_cell


def _difficulty(rng, n):
    log_d = np.zeros(n)
    for i in range(1, n):                                   # slowly varying difficulty (autocorrelated frames)
        log_d[i] = 0.97 * log_d[i - 1] + 0.25 * rng.normal()
    return np.exp(log_d)


def _regions(n_cal=400, n_test=800, seed=0):
    """One cross-participant cell: standard CP and a normalized method whose sigma is the true
    difficulty, calibration on 2 videos, test on 10 (whole videos resampled there)."""
    rng = np.random.default_rng(seed)
    n = n_cal + n_test
    d = _difficulty(rng, n)
    score = d * rng.exponential(size=n)
    video = np.r_[np.repeat(["c1", "c2"], n_cal // 2), np.repeat([f"t{i}" for i in range(10)], n_test // 10)]
    anchor = np.r_[np.tile(np.arange(n_cal // 2), 2), np.tile(np.arange(n_test // 10), 10)]
    cal, test = slice(0, n_cal), slice(n_cal, n)
    parts = []
    for method, sig in (("std-cp", None), ("bridge", d)):
        cp = SplitCP(0.1).calibrate(score[cal], sigma=None if sig is None else sig[cal])
        radius = cp.threshold(sigma=sig[test]) if sig is not None else np.full(n_test, cp.q_hat_)
        for role, part in (("calibration", cal), ("test", test)):
            m = part.stop - part.start
            parts.append(pd.DataFrame({
                "split": "cal-A", "predictor": "const-vel", "k": 10, "score": "geodesic", "method": method,
                "role": role, "video": video[part], "anchor": anchor[part], "score_value": score[part],
                "displacement": d[part], "sigma": np.full(m, np.nan) if sig is None else sig[part],
                "covered": (score[part] <= radius) if role == "test" else pd.array([pd.NA] * m, dtype="boolean")}))
    return pd.concat(parts, ignore_index=True)


def test_the_effect_table_recalibrates_both_methods_on_the_same_resamples():
    got = method_effect_table(_regions(), "bridge", "std-cp", n_resamples=60)
    assert list(got.columns) == EFFECT_COLUMNS and list(got.stratum) == ["all", "Q1", "Q2", "Q3", "Q4"]
    np.testing.assert_allclose(got.coverage, got.stored_coverage)                # the stored regions are split CP's
    np.testing.assert_allclose(got.difference, got.coverage - got.reference_coverage)
    assert (got.cal_scheme == "blocks").all() and (got.test_scheme == "units").all()
    q4 = got.set_index("stratum").loc["Q4"]
    # one threshold under-covers the fastest quartile; a sigma that is the difficulty does not
    assert q4.reference_coverage < 0.85 and q4.difference > 0 and q4.difference_se > 0
    assert (got.difference_lo <= got.difference).all() and (got.difference <= got.difference_hi).all()


def test_a_cell_whose_methods_used_other_rows_is_left_out():
    regions = _regions()
    drop = regions.index[(regions.method == "bridge") & (regions.role == "test")][:5]
    assert method_effect_table(regions.drop(drop), n_resamples=20).empty


def test_the_cells_columns_name_the_quartile_and_the_block():
    rng = np.random.default_rng(1)
    d = _difficulty(rng, 900)
    s = d * rng.exponential(size=900)
    res = recalibrated_cell(s[:400], s[400:], 0.1, cal_difficulty=d[:400], test_difficulty=d[400:], n_resamples=40)
    cols = cell_interval_columns(res, {4: "q4c_displacement"})
    q = SplitCP(0.1).calibrate(s[:400]).q_hat_
    above = d[400:] > np.quantile(d[:400], 0.75)
    assert np.isclose(cols["q4c_displacement"], (s[400:][above] <= q).mean())
    assert cols["block_source"] in ("miss indicator", "score") and isinstance(cols["capped"], bool)
    assert cols["block"] == res.block_choice.length and cols["cal_scheme"] == "blocks"


def test_block_sensitivity_keeps_the_estimate_and_converts_frames_to_rows():
    rng = np.random.default_rng(2)
    n = 600
    d = _difficulty(rng, n)
    anchors = pd.DataFrame({"participant": "P01", "predictor": "strided", "k": 10, "video": "v",
                            "anchor": np.arange(n) * 2, "order": np.arange(n),
                            "role": np.where(np.arange(n) < n // 2, "calibration", "test"),
                            "score_geodesic": d * rng.exponential(size=n), "displacement": d})
    got = block_sensitivity_table(anchors, 0.1, block_frames=(100, 300), n_resamples=30)
    assert list(got.columns) == SENSITIVITY_COLUMNS and len(got) == 4
    assert list(got.block) == [50, 50, 150, 150] == [block_rows(anchors.anchor, None, f) for f in (100, 100, 300, 300)]
    for stratum, g in got.groupby("stratum"):
        assert g.estimate.nunique() == 1 and (g.se >= 0).all()
