"""Study protocols: within-participant gap table and geodesic vs Euclidean scores."""

import numpy as np
import pytest

from egocp.data import load_epic_fields, make_synthetic
from egocp.study.anchors import anchor_table
from egocp.study.protocol import motion_groups
from egocp.study.tables.gap import gap_table
from egocp.study.tables.scores import geo_vs_euclidean_table
from egocp.predictors import predict_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    make_synthetic(root, participants=["P02", "P06", "P07", "P08"], frames=1200, render=False, progress=False)
    parts = load_epic_fields(root)
    preds = {"const-vel": predict_dataset(parts, "const-vel", ks=[10, 20, 30], cache_dir=None, workers=1,
                                          progress=False)}
    return parts, preds


def test_gap_table_one_row_per_participant_predictor_horizon(data):
    parts, preds = data
    g = gap_table(parts, preds, progress=False)
    assert len(g) == 4 * 1 * 3
    assert set(g.participant) == set(parts) and set(g.k) == {10, 20, 30}
    # the paper's Q4 of standard CP is forced by its coverage
    np.testing.assert_allclose(g.q4_own, g.q4_identity, atol=0.01)
    # halves of equal size; the test half starts k frames after the last calibration anchor
    assert ((g.n_cal - g.n_test - g.n_guard).abs() <= 1).all()
    # the spread over repeated block resplits brackets its own mean, and the resplits are many
    assert (g.n_resplits == 200).all()
    for stat in ("coverage_resplit", "q4c_displacement_resplit"):
        assert ((g[f"{stat}_lo"] <= g[f"{stat}_mean"]) & (g[f"{stat}_mean"] <= g[f"{stat}_hi"])).all()
    assert (g.coverage_resplit_hi > g.coverage_resplit_lo).all()
    assert ((g.n_guard > 0) & (g.n_guard <= g.k)).all()
    # thresholds grow with the horizon for every participant
    for _, rows in g.groupby("participant"):
        assert rows.sort_values("k").threshold.is_monotonic_increasing


def test_geodesic_vs_euclidean_summary_and_quartiles(data):
    parts, preds = data
    summary, quartiles = geo_vs_euclidean_table(parts, preds, ks=[10], progress=False)
    assert set(summary.score) == {"geodesic", "balanced", "chordal", "vector"}
    geo = summary[summary.score == "geodesic"].iloc[0]
    assert geo.overlap_with_geodesic == 1.0
    assert summary.overlap_with_geodesic.between(0, 1).all()
    q = quartiles[(quartiles.score == "geodesic")].sort_values("quartile")
    assert len(q) == 4 and q.n.sum() == geo.n_test
    # harder frames by the geodesic score move more
    assert q.mean_displacement.iloc[-1] > q.mean_displacement.iloc[0]


def test_table2_gives_each_region_a_rotation_and_a_translation_bound(data):
    """With the paper's weights the rotation bound is empty (180 deg); the balanced weight,
    fitted on the calibration participant alone, gives a finite one."""
    from egocp.geometry import balanced_rotation_weight
    from egocp.study.anchors import anchor_errors

    parts, preds = data
    anchors = anchor_table(parts, preds, ks=[10, 30])
    summary, _ = geo_vs_euclidean_table(parts, preds, ks=[10, 30], progress=False, anchors=anchors)
    by = summary.set_index(["score", "k"])
    for k in (10, 30):
        geo, bal = by.loc[("geodesic", k)], by.loc[("balanced", k)]
        assert geo.radius_deg == 180.0 and geo.radius_trans == pytest.approx(geo.threshold)
        assert 0 < bal.radius_deg < 170 and np.isfinite(bal.radius_trans) and bal.radius_trans == bal.threshold
        cal = anchors[(anchors.participant == "P06") & (anchors.k == k)]
        assert bal.w_rot == pytest.approx(balanced_rotation_weight(*anchor_errors(cal))) and geo.w_rot == 1.0
        # the balanced score ranks frames differently: rotation now counts
        assert bal.overlap_with_geodesic < 0.95
        vec = by.loc[("vector", k)]
        assert np.isnan(vec.radius_deg) and "no rotation bound" in vec.note
    # the weight does not see the test participants: changing their errors leaves it alone
    moved = anchors.copy()
    test = moved.participant.isin(["P07", "P08"])
    moved.loc[test, "rot_err_deg"] *= 10
    again, _ = geo_vs_euclidean_table(parts, preds, ks=[10], progress=False, anchors=moved, scores=("geodesic", "balanced"))
    assert again.set_index("score").loc["balanced", "w_rot"] == by.loc[("balanced", 10), "w_rot"]


def test_motion_groups_rule(data):
    parts, _ = data
    g = motion_groups(parts).set_index("participant")
    assert g.loc["P02", "group"] == "Low" and g.loc["P07", "group"] == "High"


def _without_anchors(preds, videos, k=None):
    """The predictions with every anchor of ``videos`` removed (at horizon ``k``, or all)."""
    out = {}
    for name, table in preds.items():
        out[name] = {key: (p.subset(slice(0)) if key[0] in videos and (k is None or key[1] == k) else p)
                     for key, p in table.items()}
    return out


def test_a_participant_without_anchors_is_a_row_of_nan_with_a_note(data):
    parts, preds = data
    empty = _without_anchors(preds, {v.id for v in parts["P02"].videos}, k=20)
    g = gap_table(parts, empty, progress=False).set_index(["participant", "k"])
    assert len(g) == 12                                       # the cell is kept, not dropped
    row = g.loc[("P02", 20)]
    assert row.n_cal == 0 and row.n_test == 0 and row.note == "no calibration anchors"
    assert np.isnan(row.coverage) and np.isnan(row.threshold) and np.isnan(row.q4_own)
    others = g.drop(index=("P02", 20))
    assert (others.note == "").all() and others.coverage.notna().all()


def test_a_split_without_test_anchors_keeps_its_rows(data):
    parts, preds = data
    empty = _without_anchors(preds, {v.id for p in ("P07", "P08") for v in parts[p].videos}, k=10)
    summary, quartiles = geo_vs_euclidean_table(parts, empty, ks=[10, 20], progress=False)
    at10 = summary[summary.k == 10]
    assert len(at10) == 4 and (at10.note == "no test anchors").all() and at10.coverage.isna().all()
    assert (at10.n_test == 0).all() and (at10.n_cal > 0).all()
    assert summary[summary.k == 20].coverage.notna().all() and set(quartiles.k) == {20}


def test_too_few_test_anchors_for_a_quartile_are_computed_and_noted(data):
    import warnings

    parts, preds = data
    first = parts["P02"].videos[0].id
    few = {name: {key: (p.subset(slice(5)) if key[0].startswith("P02") else p)
                  for key, p in table.items()} for name, table in preds.items()}
    few = {name: {key: (p.subset(slice(0)) if key[0].startswith("P02") and key[0] != first
                        else p) for key, p in table.items()} for name, table in few.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # too few to calibrate: infinite threshold
        # five consecutive anchors: without the guard two calibrate and three test
        plain = anchor_table(parts, few, ks=[10], guard=False)
        g = gap_table(parts, few, ks=[10], progress=False, anchors=plain).set_index("participant")
        guarded = gap_table(parts, few, ks=[10], progress=False).set_index("participant")
    row = g.loc["P02"]
    assert row.n_cal == 2 and row.n_test == 3 and "top quartile is empty" in row.note
    # with the guard all three lie within k frames of the calibration targets: no test anchors, said so
    assert guarded.loc["P02", "n_guard"] == 3 and guarded.loc["P02", "note"] == "no test anchors"
    assert row.coverage == 1.0 and np.isinf(row.threshold) and np.isnan(row.q4_own)
    assert (g.drop(index="P02").note == "").all()


def test_table2_has_block_bootstrap_intervals_and_the_geodesic_ratio_and_prints_them(data, tmp_path):
    from egocp.study.report.paper_tables import table2_latex

    parts, preds = data
    summary, _ = geo_vs_euclidean_table(parts, preds, ks=[10], progress=False)
    for m in ("coverage", "q4_own", "q4_displacement", "q4c_displacement", "overlap_with_geodesic",
              "q4_mean_displacement", "geodesic_displacement_ratio"):
        lo, hi = summary[f"{m}_lo"], summary[f"{m}_hi"]
        assert ((lo <= summary[m] + 1e-9) & (summary[m] <= hi + 1e-9)).all(), m
    geo = summary.set_index("score").loc["geodesic"]
    assert geo.geodesic_displacement_ratio == geo.geodesic_displacement_ratio_lo == 1.0   # against itself
    vec = summary.set_index("score").loc["vector"]
    assert vec.geodesic_displacement_ratio == pytest.approx(geo.q4_mean_displacement / vec.q4_mean_displacement)
    assert vec.coverage_hi > vec.coverage_lo          # an interval, not a point
    text = table2_latex(summary, tmp_path / "t2.tex").read_text()
    assert f"${vec.coverage:.3f}_{{{vec.coverage_lo:.2f}}}^{{{vec.coverage_hi:.2f}}}$" in text
    assert "95\\% interval of a block bootstrap" in text
