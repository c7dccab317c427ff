"""The per-anchor table and the study tables computed from it.

The tables must give the numbers the loops before the anchor table gave: the reference CSVs in
``tests/data/reference_tables`` were written by ``tests/reference_tables.py`` from that code.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import reference_tables as ref
from egocp.study.anchors import ANCHOR_COLUMNS, anchor_cells, anchor_features, anchor_table
from egocp.study.protocol import ADAPTIVE_SPLITS
from egocp.study.tables.adaptive import adaptive_study, adaptive_table
from egocp.study.tables.gap import gap_table
from egocp.study.tables.scores import geo_vs_euclidean_table
from egocp.geometry import geodesic_score

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return ref.study_inputs(tmp_path_factory.mktemp("reference"))
    finally:
        torch.set_num_threads(n)


@pytest.fixture(scope="module")
def adaptive_all(inputs):
    """Table 3 and its per-frame regions for every method, split, predictor and horizon of the
    reference set: ``adaptive_study`` once, read by the tests of its rows (each row but its
    intervals, and each region, depends only on its own cell and method)."""
    import torch

    data, predictions, backbone, models = inputs
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return adaptive_study(data, predictions, models, backbone, ks=ref.KS, stage1_stride=4, progress=False)
    finally:
        torch.set_num_threads(n)


def assert_same_table(new: pd.DataFrame, name: str):
    old = pd.read_csv(ref.REFERENCE / f"{name}.csv", keep_default_na=False, na_values=[""])
    # the tables may only have gained columns (fallback rates, region bounds and the like); the old
    # ones keep their order
    assert [c for c in new.columns if c in set(old.columns)] == list(old.columns)
    extra = set(new.columns) - set(old.columns)
    intervals = ({c for c in extra if c.endswith(("_lo", "_hi", "_se"))
                  or c.startswith(("q1c_", "q2c_", "q3c_", "q4c_", "vs_std_")) or "_resplit_" in c}
                 | {"block_frames", "n_resplits", "block", "capped", "block_source", "cal_scheme", "test_scheme",
                    "interval_kind"})
    assert extra - intervals <= {"fallback_rate", "coverage_no_fallback", "unbounded_fraction", "n_guard", "score", "threshold",
                                 "radius_deg", "radius_trans", "w_rot", "sigma_from", "geodesic_displacement_ratio"}, extra
    if "method" in old:   # methods added since (baselines) have rows of their own; the old ones keep theirs
        new = new[new["method"].isin(set(old["method"]))].reset_index(drop=True)
    assert len(new) == len(old)
    for col in old.columns:
        a, b = new[col].reset_index(drop=True), old[col]
        numeric = [pd.api.types.is_numeric_dtype(x) and not pd.api.types.is_bool_dtype(x) for x in (a, b)]
        if all(numeric):
            # 1e-6: the sigma models train in float32, whose last bits may differ between machines
            np.testing.assert_allclose(a.to_numpy(float), b.to_numpy(float), rtol=1e-6, atol=1e-9,
                                       equal_nan=True, err_msg=f"{name}.csv column {col}")
        else:
            def text(x):
                return ["" if pd.isna(v) else str(v) for v in x]

            if col == "note":
                # notes may only have gained the infinite-threshold or the vector-bound remark
                assert all(o in n and (n == o or "infinite threshold" in n or "no rotation bound" in n)
                           for n, o in zip(text(a), text(b))), name
            else:
                assert text(a) == text(b), f"{name}.csv column {col}"


def test_one_row_per_anchor_with_every_column(inputs):
    data, predictions, _, _ = inputs
    table = anchor_table(data, predictions)
    assert tuple(table.columns) == ANCHOR_COLUMNS
    n = sum(len(p) for preds in predictions.values() for p in preds.values())
    assert len(table) == n
    assert not table.duplicated(["video", "predictor", "k", "anchor"]).any()
    # scores agree with the geometry module, row by row
    pred = predictions["strided"][(data["P07"].videos[0].id, 10)]
    rows = table[(table.video == pred.video_id) & (table.predictor == "strided") & (table.k == 10)]
    np.testing.assert_array_equal(rows.anchor.to_numpy(), pred.anchors)
    np.testing.assert_allclose(rows.score_geodesic.to_numpy(), geodesic_score(pred.true, pred.pred))
    np.testing.assert_array_equal(rows.fallback.to_numpy(), pred.fallback)
    assert (rows.fallback_cause.to_numpy() == pred.fallback_cause).all()
    assert (rows.fallback_cause[rows.fallback] != "").all() and (rows.fallback_cause[~rows.fallback] == "").all()


def test_roles_split_each_participant_in_time_order(inputs):
    data, predictions, _, _ = inputs
    table = anchor_table(data, predictions, guard=False)
    for (pid, name, k), cell in anchor_cells(table).items():
        n = len(cell)
        assert (cell.order.to_numpy() == np.arange(n)).all()
        assert (cell.role.to_numpy()[: n // 2] == "calibration").all()
        assert (cell.role.to_numpy()[n // 2:] == "test").all()
        # chronological: videos in id order, anchors increasing within a video
        vids = cell.video.to_numpy()
        assert list(dict.fromkeys(vids)) == sorted(set(vids))
        for v in set(vids):
            assert np.all(np.diff(cell.anchor.to_numpy()[vids == v]) > 0)


def test_rotation_and_centre_errors_in_degrees_and_scene_units(inputs):
    data, predictions, _, _ = inputs
    table = anchor_table(data, predictions, ks=[10])
    assert set(table.k) == {10}
    assert (table.rot_err_deg >= 0).all() and (table.rot_err_deg <= 180).all()
    # with unit weights the squared geodesic score is at least the squared centre error
    assert (table.score_geodesic ** 2 >= table.centre_err ** 2 - 1e-6).all()


def test_activity_labels_join_from_the_synthetic_metadata(inputs, tmp_path):
    from egocp.data import load_epic_fields, make_synthetic
    from egocp.data.synthetic import read_metadata
    from egocp.predictors import predict_dataset

    make_synthetic(tmp_path, participants=["P02"], frames=300, seed=0, render=False, progress=False)
    data = load_epic_fields(tmp_path)
    preds = {"const-vel": predict_dataset(data, "const-vel", ks=[10], cache_dir=None, workers=1, progress=False)}
    plain = anchor_table(data, preds)
    labelled = anchor_table(data, preds, meta=read_metadata(tmp_path))
    assert (plain.activity == "").all()
    assert (labelled.activity != "").all()
    assert labelled.drop(columns="activity").equals(plain.drop(columns="activity"))


def test_a_missing_prediction_names_the_video(inputs):
    data, predictions, _, _ = inputs
    broken = {"const-vel": {key: p for key, p in predictions["const-vel"].items() if key != ("P06_01", 10)}}
    with pytest.raises(KeyError, match="P06_01"):
        anchor_table(data, broken)


def test_features_join_on_video_and_anchor(inputs):
    from egocp.difficulty import FEATURE_NAMES, kinematic_features

    data, predictions, _, _ = inputs
    table = anchor_table(data, predictions, ks=[20])
    rows = table[(table.participant == "P08") & (table.predictor == "const-vel")]
    feats = anchor_features(data, rows)
    video = data["P08"].videos[1]
    m = (rows.video == video.id).to_numpy()
    np.testing.assert_allclose(feats[m], kinematic_features(video, rows.anchor.to_numpy()[m]))
    leaky = anchor_features(data, rows, leaky=True)
    assert leaky.shape == (len(rows), 18)
    # the leakage ablation's inputs: the causal features (less the residuals) of the target frame
    from egocp.difficulty import LEAKY_FEATURE_NAMES, leaky_features

    np.testing.assert_array_equal(leaky[m], leaky_features(video, rows.anchor.to_numpy()[m], 20))
    frames = video.frames
    j = frames[np.searchsorted(frames, rows.anchor.to_numpy()[m] + 20, side="right") - 1]   # <= i + k, gaps too
    target = kinematic_features(video, j)
    names = [n.removeprefix("target_") for n in LEAKY_FEATURE_NAMES]
    np.testing.assert_allclose(leaky[m], target[:, [FEATURE_NAMES.index(n) for n in names]])


def test_gap_table_keeps_its_numbers(inputs):
    data, predictions, _, _ = inputs
    plain = anchor_table(data, predictions, guard=False)        # the split the reference was written with
    assert_same_table(gap_table(data, predictions, ks=ref.KS, progress=False, anchors=plain), "gap")


def test_geo_vs_euclidean_tables_keep_their_numbers(inputs):
    data, predictions, _, _ = inputs
    geo, quartiles = geo_vs_euclidean_table(data, predictions, ks=ref.KS, progress=False,
                                            scores=("geodesic", "chordal", "vector"))   # the reference's scores
    assert_same_table(geo, "geo")
    assert_same_table(quartiles, "geo_quartiles")


def test_adaptive_table_keeps_its_numbers(adaptive_all):
    # the methods the reference holds (those added since are tested on their own; assert_same_table
    # leaves their rows out)
    assert_same_table(adaptive_all[0], "adaptive")


def test_a_cell_of_the_adaptive_table_does_not_depend_on_the_other_methods(inputs, adaptive_all):
    """What lets the tests read one study of every method: a cell computed with some methods
    only has those methods' rows of the whole table, exactly, in every column but the
    intervals (whose resamples a cell's methods share)."""
    data, predictions, backbone, models = inputs
    splits = {"cal-P06": ADAPTIVE_SPLITS["cal-P06"]}
    few = adaptive_table(data, predictions, models, backbone, ks=[10], splits=splits, stage1_stride=4,
                         methods=("std-cp", "bridge"), progress=False)
    whole = adaptive_all[0]
    whole = whole[(whole.split == "cal-P06") & (whole.k == 10) & whole.method.isin(["std-cp", "bridge"])]
    shared = [c for c in few.columns if not c.endswith(("_lo", "_hi", "_se"))]
    # (a column holding NaN for another method in the whole table is float there)
    pd.testing.assert_frame_equal(few[shared].reset_index(drop=True), whole[shared].reset_index(drop=True),
                                  check_dtype=False, check_exact=True)


def test_tables_accept_a_precomputed_anchor_table(inputs):
    data, predictions, _, _ = inputs
    anchors = anchor_table(data, predictions)
    pd.testing.assert_frame_equal(gap_table(data, predictions, ks=ref.KS, progress=False, anchors=anchors),
                                  gap_table(data, predictions, ks=ref.KS, progress=False))


def test_within_participant_regions_give_the_gap_tables_coverage(inputs):
    from egocp.study.quartiles import quartile_coverage
    from egocp.study.tables.gap import within_participant_regions

    data, predictions, _, _ = inputs
    regions = within_participant_regions(anchor_table(data, predictions), alpha=0.1)
    gap = gap_table(data, predictions, ks=ref.KS, progress=False).set_index(["participant", "predictor", "k"])
    test = regions[regions.role == "test"]
    by_cell = test.groupby(["participant", "predictor", "k"]).agg(coverage=("covered", "mean"),
                                                                  threshold=("threshold", "first"))
    np.testing.assert_allclose(by_cell.coverage, gap.loc[by_cell.index, "coverage"])
    np.testing.assert_allclose(by_cell.threshold, gap.loc[by_cell.index, "threshold"])
    strata = quartile_coverage(test, {"own score": "score_geodesic", "displacement": "displacement"})
    top = strata[(strata.quartile == 4) & (strata.stratifier == "displacement")].set_index(
        ["participant", "predictor", "k"])
    np.testing.assert_allclose(top.coverage, gap.loc[top.index, "q4_displacement"])
    own = strata[(strata.quartile == 4) & (strata.stratifier == "own score")].set_index(
        ["participant", "predictor", "k"])
    np.testing.assert_allclose(own.coverage, gap.loc[own.index, "q4_own"])
    assert (strata.groupby(["participant", "predictor", "k", "stratifier"]).n.sum()
            == test.groupby(["participant", "predictor", "k"]).size().reindex(
                strata.groupby(["participant", "predictor", "k", "stratifier"]).n.sum().index.droplevel(3))
            .to_numpy()).all()


def test_an_infinite_threshold_is_a_note_not_a_warning(inputs):
    import warnings

    data, predictions, _, _ = inputs
    few = {"few": {key: p.subset(slice(0, 3)) for key, p in predictions["const-vel"].items()}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")                     # no warning reaches the caller
        gap = gap_table(data, few, ks=[10], progress=False)
    row = gap.set_index("participant").loc["P01"]
    assert np.isinf(row.threshold) and row.coverage == 1.0
    assert "infinite threshold" in row.note and "vacuous" in row.note


def test_adaptive_regions_are_the_rows_the_table_summarises(inputs, adaptive_all):
    from egocp.study.tables.adaptive import adaptive_regions

    data, predictions, backbone, models = inputs
    regions = adaptive_regions(data, predictions, models, ADAPTIVE_SPLITS["cal-P06"], "strided", 20,
                               backbone=backbone, stage1_stride=4)
    table = adaptive_all[0]
    table = table[(table.split == "cal-P06") & (table.predictor == "strided") & (table.k == 20)
                  & (table.score == "geodesic")].set_index("method")
    for method, rows in regions.groupby("method"):
        assert len(rows) == table.loc[method, "n_test"]
        assert rows.covered.mean() == pytest.approx(table.loc[method, "coverage"])
        assert rows.radius.median() == pytest.approx(table.loc[method, "radius_median"])
        assert (rows.covered == (rows.score_geodesic <= rows.radius)).all()
    assert regions[regions.method == "std-cp"].sigma.isna().all()
    assert (regions[regions.method == "bridge"].sigma == regions[regions.method == "bridge"].bridge_sigma).all()
    assert set(regions.participant) == {"P07", "P08", "P10", "P12"}


def test_score_anatomy_splits_each_score_into_its_parts(inputs):
    from egocp.study.tables.scores import score_anatomy
    from egocp.geometry import euclidean_score

    data, predictions, _, _ = inputs
    anatomy = score_anatomy(anchor_table(data, predictions)).set_index(["participant", "predictor", "k"])
    row = anatomy.loc[("P07", "const-vel", 10)]
    preds = [predictions["const-vel"][(v.id, 10)] for v in data["P07"].videos]
    theta = np.concatenate([np.degrees(np.arccos(np.clip((np.einsum("nij,nij->n", p.true.R, p.pred.R) - 1) / 2,
                                                         -1, 1))) for p in preds])
    assert row.n == len(theta) and row.theta_deg_median == pytest.approx(np.median(theta), rel=1e-6)
    # with unit weights and scores in scene units, rotation is a sliver of the score
    assert 0 <= row.rot_share_median < 0.05 and row.overlap_rotation_only == pytest.approx(1.0, abs=0.01)
    assert -1 <= row.spearman_vector <= 1 and 0 <= row.overlap_vector <= 1
    chord = np.concatenate([euclidean_score(p.true, p.pred, "chordal", w_trans=0.0) for p in preds])
    np.testing.assert_allclose(chord, 2 * np.sqrt(2) * np.sin(np.radians(theta) / 2), atol=1e-9)


def test_every_table_carries_the_fallback_rate_and_the_coverage_without_fallbacks(inputs):
    data, predictions, backbone, models = inputs
    gap = gap_table(data, predictions, ks=[10], progress=False).set_index(["participant", "predictor"])
    strided, const = gap.xs("strided", level="predictor"), gap.xs("const-vel", level="predictor")
    assert (const.fallback_rate == 0).all() and np.allclose(const.coverage_no_fallback, const.coverage)
    assert np.allclose(strided.fallback_rate, strided.n_fallback / (strided.n_cal + strided.n_test + strided.n_guard))
    assert strided.fallback_rate.between(0.15, 0.25).all()        # every 5th kept anchor falls back
    from egocp.study.tables.gap import within_participant_regions

    regions = within_participant_regions(anchor_table(data, predictions, ks=[10]))
    test = regions[(regions.role == "test") & (regions.predictor == "strided") & (regions.participant == "P07")]
    assert strided.loc["P07", "coverage_no_fallback"] == pytest.approx(test.covered[~test.fallback].mean())
    geo, _ = geo_vs_euclidean_table(data, predictions, ks=[10], progress=False)
    assert {"fallback_rate", "coverage_no_fallback"} <= set(geo.columns)
    table = adaptive_table(data, predictions, models, backbone, ks=[10], methods=("std-cp", "bridge"), progress=False)
    assert table[table.predictor == "const-vel"].fallback_rate.eq(0).all()
    assert table[table.predictor == "strided"].fallback_rate.between(0.15, 0.25).all()


def test_the_guard_keeps_calibration_targets_out_of_the_test_half(inputs):
    data, predictions, _, _ = inputs
    table = anchor_table(data, predictions)
    plain = anchor_table(data, predictions, guard=False)
    assert (table.drop(columns="role") == plain.drop(columns="role")).all().all()    # only roles differ
    for (pid, name, k), cell in anchor_cells(table).items():
        cal, test = cell[cell.role == "calibration"], cell[cell.role == "test"]
        guard = cell[cell.role == "guard"]
        last = cal.iloc[-1]
        same = test[test.video == last.video]
        assert (same.anchor > last.anchor + k).all()           # no calibration target frame is a test anchor
        assert ((guard.video == last.video) & (guard.anchor <= last.anchor + k)).all()
        step = 2 if name == "strided" else 1
        assert len(guard) <= k // step + 1
        assert (plain[(plain.participant == pid) & (plain.predictor == name) & (plain.k == k)].role == "test").sum() \
            == len(test) + len(guard)
    gap = gap_table(data, predictions, ks=[10], progress=False, anchors=table)
    assert (gap.n_guard > 0).any() and (gap.n_test == gap.n_test).all()


def test_the_leakage_ablation_sees_future_motion_not_the_target(inputs):
    """No input of the leaky methods ranks the held-out scores much better than a causal feature
    does: the inputs hold the target frame's motion, not the const-vel miss (which, as an input,
    ranked these scores at 0.99 on its own)."""
    from scipy.stats import spearmanr

    from egocp.study.protocol import ADAPTIVE_SPLITS

    data, predictions, _, _ = inputs
    for k in (10, 20):
        table = anchor_table(data, predictions, ks=[k])
        rows = table[table.participant.isin(ADAPTIVE_SPLITS["cal-P06"][1]) & (table.predictor == "const-vel")]
        score = rows.score_geodesic.to_numpy()

        def best(features):
            return max(abs(spearmanr(features[:, c], score).statistic) for c in range(features.shape[1]))

        leaky, causal = best(anchor_features(data, rows, leaky=True)), best(anchor_features(data, rows))
        assert leaky < 0.85 and leaky < causal + 0.1, (k, leaky, causal)


def test_a_stored_table_is_read_only_where_it_describes_the_same_predictions(inputs, tmp_path):
    import dataclasses

    import pyarrow.parquet as pq

    from egocp.study.anchors import read_anchor_table, write_anchor_table

    data, predictions, _, _ = inputs
    path = write_anchor_table(anchor_table(data, predictions), tmp_path / "anchors.parquet", predictions)
    assert not list(tmp_path.glob(".*tmp"))                          # no temp file left behind
    # a subset (one participant page, one predictor, one horizon) equals a fresh computation
    some = {p: data[p] for p in list(data)[1:3]}
    one = {"const-vel": predictions["const-vel"]}
    pd.testing.assert_frame_equal(read_anchor_table(path, some, one, ks=[10]), anchor_table(some, one, ks=[10]))
    pd.testing.assert_frame_equal(read_anchor_table(path, data, predictions), anchor_table(data, predictions))
    # one prediction changed: the stored rows no longer describe it, so they are not used
    key = next(iter(predictions["const-vel"]))
    pred = predictions["const-vel"][key]
    moved = dataclasses.replace(pred, pred=dataclasses.replace(pred.pred, c=pred.pred.c + 1.0))
    changed = {**predictions, "const-vel": {**predictions["const-vel"], key: moved}}
    assert read_anchor_table(path, data, changed) is None
    assert not np.allclose(anchor_table(data, changed).pred_cx, anchor_table(data, predictions).pred_cx)
    # the guard is part of what the table was computed with; a file without provenance is not read
    assert read_anchor_table(path, data, predictions, guard=False) is None
    pq.write_table(pq.read_table(path).replace_schema_metadata({}), tmp_path / "bare.parquet")
    assert read_anchor_table(tmp_path / "bare.parquet", data, predictions) is None
    assert read_anchor_table(tmp_path / "missing.parquet", data, predictions) is None


def test_the_adaptive_table_bounds_rotation_with_the_balanced_score(inputs):
    from egocp.study.protocol import ADAPTIVE_SPLITS
    from egocp.study.tables.adaptive import adaptive_regions

    data, predictions, backbone, models = inputs
    table = adaptive_table(data, predictions, models, backbone, ks=[10], methods=("std-cp", "kinematic"),
                           splits={"cal-P06": ADAPTIVE_SPLITS["cal-P06"]}, progress=False,
                           scores=("geodesic", "balanced"))
    assert list(table.columns[:6]) == ["split", "predictor", "backend", "k", "method", "score"]
    cv = table[table.predictor == "const-vel"].set_index(["method", "score"])
    for method in ("std-cp", "kinematic"):
        assert cv.loc[(method, "geodesic"), "radius_deg_median"] == 180.0       # the paper's weights: no bound
        assert cv.loc[(method, "geodesic"), "w_rot"] == 1.0
        assert 0 < cv.loc[(method, "balanced"), "radius_deg_median"] < 180.0
        assert cv.loc[(method, "balanced"), "w_rot"] > 1.0
    # the per-frame rows: a region covers where the score it bounds is within the radius
    regions = adaptive_regions(data, predictions, models, ADAPTIVE_SPLITS["cal-P06"], "const-vel", 10,
                               methods=("kinematic",), score="balanced")
    assert (regions.covered == (regions.score_value <= regions.radius)).all()
    assert (regions.score_value >= regions.score_geodesic - 1e-9).all()      # w_rot > 1 only adds
    assert regions.covered.mean() == pytest.approx(
        cv.loc[("kinematic", "balanced"), "coverage"])


def test_stage1_quality_ranks_sigma_against_the_realised_score_and_the_activity(inputs):
    from types import SimpleNamespace

    from egocp.study.backbone_quality import QUALITY_COLUMNS, stage1_quality

    data, predictions, backbone, models = inputs
    anchors = anchor_table(data, predictions, ks=[10])
    cv = anchors[anchors.predictor == "const-vel"]
    # activity labels by displacement band: a label whose median score orders the frames
    anchors["activity"] = pd.cut(anchors.displacement.rank(pct=True), [0, 0.5, 0.9, 1.0],
                                 labels=["still", "move", "rush"]).astype(str)
    truth = {(v, int(a)): s for v, a, s in zip(cv.video, cv.anchor, cv.score_geodesic)}

    class Oracle:
        """A 'backbone' whose one embedding value is the realised score of the frame."""
        name, dim = "oracle", 1

        def __init__(self, sign):
            self.sign = sign

        def embed(self, video, frames, progress=None):
            return np.array([[self.sign * truth[(video.id, int(f))]] for f in frames], dtype=np.float32)

    def fake(sign):
        return SimpleNamespace(stage1=SimpleNamespace(sigma=lambda e: np.exp(e[:, 0] / 1000.0)),
                               bridge=models.bridge, kinematic=models.kinematic), Oracle(sign)

    tests = ["P06", "P07", "P08"]
    q = stage1_quality(data, anchors, {"oracle": fake(1), "reversed": fake(-1), "image-stats": (models, backbone)},
                       tests, stride=2).set_index("backbone")
    assert tuple(q.reset_index().columns) == QUALITY_COLUMNS
    assert q.loc["oracle", "rho_score"] == pytest.approx(1.0) and q.loc["reversed", "rho_score"] == pytest.approx(-1.0)
    assert q.loc["oracle", "rho_activity"] > 0.3 and q.loc["oracle", "n_activities"] == 3
    assert -1 <= q.loc["image-stats", "rho_score"] <= 1
    # the anchors on the frame grid that the stage1 method embeds at test time (even frames here)
    n = int((cv[cv.participant.isin(tests)].anchor % 2 == 0).sum())
    assert (q.n == n).all() and n > 0
    # the Bridge and kinematic columns are the same models on the same rows
    assert q.loc["oracle", "rho_kinematic"] == q.loc["image-stats", "rho_kinematic"]
    with pytest.raises(ValueError, match="no anchors"):
        stage1_quality(data, anchors, {"oracle": fake(1)}, ["P99"])


def test_each_predictor_can_have_difficulty_models_trained_on_its_own_scores(inputs):
    from egocp.difficulty import fit_difficulty_models
    from egocp.study.protocol import ADAPTIVE_SPLITS

    data, predictions, backbone, models = inputs
    source = {key: p for key, p in predictions["strided"].items() if key[0].startswith("P01_")}
    own = fit_difficulty_models(data["P01"], backbone, stage1_stride=1, leaky_ks=(10,), predictions=source,
                                predictor="strided")
    assert own.predictor == "strided" and models.predictor == "const-vel"
    assert own.n_source == sum(len(p) for (v, k), p in source.items() if k == 10)
    splits = {"cal-P06": ADAPTIVE_SPLITS["cal-P06"]}
    table = adaptive_table(data, predictions, {"const-vel": models, "strided": own}, backbone, ks=[10],
                           splits=splits, methods=("std-cp", "kinematic", "bridge"), progress=False)
    assert (table.sigma_from == table.predictor).all()
    shared = adaptive_table(data, predictions, models, backbone, ks=[10], splits=splits,
                            methods=("std-cp", "kinematic", "bridge"), progress=False)
    assert (shared.sigma_from == "const-vel").all()
    a, b = (t[(t.predictor == "strided") & (t.method == "kinematic")].iloc[0] for t in (table, shared))
    assert a.radius_median != b.radius_median                      # other sigma, other regions
    std = [t[(t.predictor == "strided") & (t.method == "std-cp")].iloc[0].coverage for t in (table, shared)]
    assert std[0] == std[1]                                        # standard CP has no sigma
    with pytest.raises(KeyError, match="none trained for predictor 'strided'"):
        adaptive_table(data, predictions, {"const-vel": models}, backbone, ks=[10], splits=splits,
                       methods=("std-cp",), progress=False)
    with pytest.raises(ValueError, match="give both"):
        fit_difficulty_models(data["P01"], backbone, predictions=source)


def test_the_stored_regions_are_the_rows_of_the_table_and_of_adaptive_regions(inputs, adaptive_all):
    from egocp.study.tables.adaptive import adaptive_regions, cell_regions, summarise_regions

    data, predictions, backbone, models = inputs
    table, regions = adaptive_all
    table, regions = table[table.k == 10].reset_index(drop=True), regions[regions.k == 10]
    assert len(regions.groupby(["split", "predictor", "k", "score", "method"])) == len(table)
    for _, row in table.iterrows():
        cell = regions[(regions.split == row.split) & (regions.predictor == row.predictor) & (regions.k == row.k)
                       & (regions.method == row.method)]
        again = summarise_regions(cell)
        # the intervals too: the same resamples from the same rows (and the calibration rows' edge);
        # summarise_regions gives the calibration-fixed ones, kept in the table as *_fixed_*
        fixed = {"coverage_lo": "coverage_fixed_lo", "coverage_hi": "coverage_fixed_hi",
                 "q4c_displacement_lo": "q4c_displacement_fixed_lo"}
        for metric in ("n_cal", "n_test", "coverage", "q4_own", "q4_sigma", "radius_median", "coverage_lo",
                       "coverage_hi", "q4_own_lo", "q4_displacement_hi", "q4c_displacement", "q4c_displacement_lo",
                       "radius_median_hi"):
            assert again[metric] == pytest.approx(row[fixed.get(metric, metric)], nan_ok=True), \
                (row.split, row.method, metric)
        assert row.coverage_lo <= row.coverage <= row.coverage_hi and row.block_frames == 100
    # the recalibrated intervals: every method of a cell on one set of resamples of the stored rows
    from egocp.study.tables.adaptive_intervals import RECALIBRATED, cell_intervals

    for (split, pred, k), cell in regions[regions.score == "geodesic"].groupby(["split", "predictor", "k"]):
        for method, cols in cell_intervals(cell, 0.1).items():
            row = table[(table.split == split) & (table.predictor == pred) & (table.k == k)
                        & (table.method == method)].iloc[0]
            assert row.interval_kind == cols["interval_kind"]
            if cols["interval_kind"] == RECALIBRATED:
                assert (row.coverage_lo, row.coverage_hi) == (cols["coverage_lo"], cols["coverage_hi"])
    assert set(table.loc[table.interval_kind != RECALIBRATED, "method"]) == {"conditional", "weighted",
                                                                             "oracle-calibration"}
    # each method against standard CP on the same frames: the difference of the table's own numbers
    std = table[table.method == "std-cp"].set_index(["split", "predictor", "k", "score"])
    # (Stage 1 and the oracle calibration have regions for a subset of the frames only)
    for _, row in table[~table.method.isin(["stage1", "oracle-calibration"])].iterrows():
        ref = std.loc[(row.split, row.predictor, row.k, row.score)]
        for stat in ("coverage", "q4_own", "q4_displacement", "q4c_displacement"):
            assert row[f"vs_std_{stat}"] == pytest.approx(row[stat] - ref[stat], abs=1e-12), (row.method, stat)
            assert row[f"vs_std_{stat}_lo"] <= row[f"vs_std_{stat}"] <= row[f"vs_std_{stat}_hi"], (row.method, stat)
    assert (std.vs_std_coverage_lo == 0).all() and (std.vs_std_q4_own_hi == 0).all()
    stage1 = table[table.method == "stage1"]
    assert stage1.vs_std_coverage.notna().all()          # on its strided frames, standard CP's regions there
    one = adaptive_regions(data, predictions, models, ADAPTIVE_SPLITS["cal-P06"], "const-vel", 10, backbone=backbone,
                           stage1_stride=4)
    stored = cell_regions(regions, "cal-P06", "const-vel", 10)
    pd.testing.assert_frame_equal(stored[list(one.columns)], one)
    assert (stored.block == stored.anchor // 100).all() and set(stored.role) == {"test"}
    with pytest.raises(ValueError, match="no rows for split cal-P06, const-vel, k=30"):
        cell_regions(regions, "cal-P06", "const-vel", 30)


def test_the_learning_curve_fits_on_the_first_source_anchors_and_ranks_the_test_ones(inputs):
    from scipy.stats import spearmanr

    from egocp.difficulty.simple import LogLinearDifficulty
    from egocp.study.anchors import anchor_cell, anchor_cells, anchor_features
    from egocp.study.protocol import ADAPTIVE_SPLITS
    from egocp.study.learning_curve import LEARNING_COLUMNS, learning_curve

    data, predictions, _, _ = inputs
    anchors = anchor_table(data, {"const-vel": predictions["const-vel"]})
    splits = {"cal-P06": ADAPTIVE_SPLITS["cal-P06"]}
    curve = learning_curve(data, anchors, "P01", splits, "const-vel", 10, sizes=(5, 50, 100, None))
    assert list(curve.columns) == LEARNING_COLUMNS
    ll = curve[curve.model == "loglinear"]
    n_source = int(((anchors.participant == "P01") & (anchors.predictor == "const-vel") & (anchors.k == 10)).sum())
    assert list(ll.train_rows) == [50, 100, n_source]          # 5 rows are too few to fit
    assert curve[curve.model == "speed"].train_rows.tolist() == [0]
    assert (ll.spearman_lo <= ll.spearman).all() and (ll.spearman <= ll.spearman_hi).all()
    # the last point is the loglinear sigma fitted on every source anchor, ranked on the test ones
    cells = anchor_cells(anchors)
    src, test = anchor_cell(cells, ["P01"], "const-vel", 10), anchor_cell(cells, list(splits["cal-P06"][1]), "const-vel", 10)
    sigma = LogLinearDifficulty().fit(anchor_features(data, src), src.score_geodesic).sigma(anchor_features(data, test))
    assert ll.spearman.iloc[-1] == pytest.approx(spearmanr(sigma, test.score_geodesic).statistic)
