"""Table 3's recalibrated intervals: several methods on one set of resamples, and the flags."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.conformal import SplitCP
from egocp.conformal.resampled import recalibrated_coverage_interval
from egocp.conformal.resampled_methods import MethodRows, recalibrated_methods
from egocp.study.tables.adaptive_intervals import RECALIBRATED, cell_intervals, interval_caption


@pytest.mark.parametrize("units", [False, True])
def test_one_batch_equals_one_call_per_method(units):
    rng = np.random.default_rng(1)
    nc, nt = 80, 240
    cs, ts = rng.gamma(2, size=nc), rng.gamma(2, size=nt)
    cd, td = rng.random(nc), rng.random(nt)
    td[3] = np.nan
    sc, st = rng.random(nc) + 0.5, rng.random(nt) + 0.5
    groups = dict(cal_groups=np.repeat(np.arange(2), nc // 2), test_groups=np.repeat(np.arange(12), nt // 12)) \
        if units else {}
    batch = recalibrated_methods({"std": MethodRows(cs, ts), "norm": MethodRows(cs, ts, sc, st),
                                  "mon": MethodRows(cs, ts, cal_bin_difficulty=cd, test_bin_difficulty=td)},
                                 0.1, cal_difficulty=cd, test_difficulty=td, n_resamples=40, seed=2, **groups)
    block = batch["std"].block_choice.length
    common = dict(cal_difficulty=cd, test_difficulty=td, n_resamples=40, seed=2, **groups)
    single = {"std": recalibrated_coverage_interval(cs, ts, 0.1, **common),
              "norm": recalibrated_coverage_interval(cs, ts, 0.1, cal_sigma=sc, test_sigma=st, block=block, **common),
              "mon": recalibrated_coverage_interval(cs, ts, 0.1, mondrian_strata=True, block=block, **common)}
    assert batch["std"].test.scheme == ("units" if units else "blocks")
    for name, one in single.items():
        np.testing.assert_array_equal(batch[name].replicates, one.replicates)
        np.testing.assert_array_equal(batch[name].stratum_replicates, one.stratum_replicates)
        assert batch[name].overall == one.overall and batch[name].strata == one.strata


def _rows(method, role, scores, sigma=None, disp=None, covered=None, video="v0"):
    n = len(scores)
    return pd.DataFrame({"method": method, "role": role, "video": video, "anchor": np.arange(n),
                         "score_value": scores, "sigma": np.full(n, np.nan) if sigma is None else sigma,
                         "displacement": np.linspace(0, 1, n) if disp is None else disp,
                         "bridge_sigma": np.linspace(1, 2, n),
                         "covered": pd.array([pd.NA] * n if covered is None else covered, dtype="boolean")})


def _cell(extra=lambda covered: ()):
    """Standard CP on 40 calibration and 600 test rows, its covered flags split CP's, plus the
    methods ``extra(covered)`` gives: ``(name, calibration sigma, test sigma, covered flags)``."""
    rng = np.random.default_rng(0)
    cal, test = rng.gamma(2, size=40), rng.gamma(2, size=600)
    cp = SplitCP(0.1).calibrate(cal)
    parts = [_rows("std-cp", "calibration", cal), _rows("std-cp", "test", test, covered=cp.covers(test))]
    for method, sigma_cal, sigma_test, covered in extra(cp.covers(test)):
        parts += [_rows(method, "calibration", cal, sigma_cal), _rows(method, "test", test, sigma_test,
                                                                      covered=covered)]
    return pd.concat(parts, ignore_index=True), cp.covers(test)


def test_the_recalibrated_interval_is_wider_than_the_calibration_fixed_one():
    from egocp.study.tables.adaptive import region_resamples

    regions, covered = _cell()
    cols = cell_intervals(regions, 0.1, n_resamples=200)["std-cp"]
    test = regions[(regions.role == "test")]
    fixed = region_resamples(test, regions.loc[regions.role == "calibration", "displacement"]).intervals(covered)
    assert cols["interval_kind"] == RECALIBRATED == cols["vs_std_interval_kind"]
    # 40 calibration scores: the threshold itself varies, which a calibration-fixed interval leaves out
    assert cols["coverage_hi"] - cols["coverage_lo"] > 2 * (fixed["coverage_hi"] - fixed["coverage_lo"])
    assert cols["block_source"] in ("miss indicator", "score") and cols["cal_scheme"] == "blocks"
    assert cols["vs_std_coverage"] == 0 and cols["vs_std_coverage_lo"] == cols["vs_std_coverage_hi"] == 0


def test_methods_the_stored_rows_cannot_recalibrate_are_flagged_with_why():
    rng = np.random.default_rng(3)
    regions, _ = _cell(lambda covered: [
        ("conditional", rng.random(40) + 1, rng.random(600) + 1, rng.random(600) < 0.9),
        ("speed", np.r_[0.0, np.ones(39)], np.ones(600), covered),
        ("bridge", np.ones(40), np.ones(600), ~covered)])
    cols = cell_intervals(regions, 0.1, n_resamples=20)
    assert cols["conditional"]["interval_kind"].startswith("calibration fixed: per-frame thresholds")
    assert "positive scale" in cols["speed"]["interval_kind"]
    assert "not its stored" in cols["bridge"]["interval_kind"]          # its stored flags are not split CP's
    assert all("coverage_lo" not in c for m, c in cols.items() if m != "std-cp")   # the fixed interval stays
    text = interval_caption(pd.DataFrame([{"method": m, **c} for m, c in cols.items()]), shown=("Cov.",))
    assert "Cov. of std-cp: calibration and test resampled together" in text and "conditional: per-frame" in text


def test_empty_strata_from_tied_difficulties_take_the_nearest_stratum_below():
    from egocp.conformal import assign_bins, fit_bin_edges
    from egocp.conformal.resampled_methods import _merged_down, _thresholds_merged_down

    rng = np.random.default_rng(3)
    nc, nt = 120, 200
    cd = np.where(rng.random(nc) < 0.6, 0.1, rng.random(nc) + 0.2)   # 60% at a floor: equal edges
    td = np.where(rng.random(nt) < 0.6, 0.1, rng.random(nt) + 0.2)
    cs, ts = rng.gamma(2, size=nc) * (1 + cd), rng.gamma(2, size=nt) * (1 + td)
    edges = fit_bin_edges(cd, 4)
    b_cal, b_test = assign_bins(cd, edges), assign_bins(td, edges)
    present = np.unique(b_cal)
    assert len(present) < 4                                       # a stratum is empty
    filled = present[np.clip(np.searchsorted(present, b_test, side="right") - 1, 0, None)]
    cp = SplitCP(0.1).calibrate(cs, bins=b_cal)
    want = float((ts <= cp.threshold(bins=filled)).mean())        # the study's MondrianCP rule
    res = recalibrated_methods({"mon": MethodRows(cs, ts, cal_bin_difficulty=cd, test_bin_difficulty=td,
                                                  merge_empty_bins=True)},
                               0.1, cal_difficulty=cd, test_difficulty=td, n_resamples=30, seed=0)["mon"]
    assert res.overall.estimate == pytest.approx(want)
    # the merge itself: label 3 with no rows takes label 2's; label 1 with none below takes the lowest
    assert _merged_down(np.array([0, 1, 2, 3, 4]), np.array([2, 4])).tolist() == [0, 2, 2, 2, 4]
    thr = np.array([[9.0, np.inf, 1.0, np.inf, 3.0]])
    out = _thresholds_merged_down(thr, np.array([[0, 0, 5, 0, 7]]))
    assert out.tolist() == [[9.0, 1.0, 1.0, 1.0, 3.0]]
