"""The linear probe of a backbone for the activity label, and the small CNN's Stage-1 row."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.study.probe import PROBE_COLUMNS, linear_probe, probe_backbones, probe_scores, probe_table

pytestmark = pytest.mark.usefixtures("one_torch_thread")

CLASSES = np.array(["chopping", "fridge", "walk", "washing"])


def labelled(n, d, separation, seed):
    """``n`` rows of ``d`` features whose class shifts the first four columns by ``separation``."""
    rng = np.random.default_rng(seed)
    y = CLASSES[rng.integers(0, len(CLASSES), n)]
    X = rng.normal(size=(n, d))
    X[np.arange(n), np.searchsorted(CLASSES, y)] += separation
    return X, y


def test_separable_classes_are_told_apart_and_noise_is_at_chance():
    X, y = labelled(400, 20, 6.0, 0)
    Xt, yt = labelled(400, 20, 6.0, 1)
    s = probe_scores(yt, linear_probe(X, y, Xt), y)
    assert s["accuracy"] > 0.95 and s["balanced_accuracy"] > 0.95 and s["above_chance"]
    assert s["accuracy_lo"] <= s["accuracy"] <= s["accuracy_hi"] and s["accuracy_lo"] > 0.9
    assert s["n_classes"] == 4 and s["chance_uniform"] == 0.25 and s["classes"] == ";".join(CLASSES)
    # features that carry nothing of the class: at chance, and the interval says so
    rng = np.random.default_rng(2)
    noise = probe_scores(yt, linear_probe(rng.normal(size=X.shape), y, rng.normal(size=Xt.shape)), y)
    assert abs(noise["accuracy"] - 0.25) < 0.08 and not noise["above_chance"]
    assert noise["accuracy_lo"] < max(noise["chance_majority"], 0.25)


def test_chance_levels_are_the_majority_share_and_one_over_the_classes():
    y_train = np.array(["a"] * 6 + ["b"] * 3 + ["c"])
    y_test = np.array(["a", "b", "b", "b", "c"])
    s = probe_scores(y_test, y_test, y_train)            # a perfect prediction
    assert s["majority_class"] == "a" and s["chance_majority"] == pytest.approx(1 / 5)
    assert s["chance_uniform"] == pytest.approx(1 / 3) and s["accuracy"] == 1.0 and s["balanced_accuracy"] == 1.0
    # a constant "b" is right on 3 of 5 and recalls one of three classes
    s = probe_scores(y_test, np.array(["b"] * 5), y_train)
    assert s["accuracy"] == pytest.approx(0.6) and s["balanced_accuracy"] == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match="y_true, y_pred"):
        probe_scores(y_test, y_test[:-1], y_train)


def test_more_columns_than_rows_fit_the_same_probe_in_the_rows_span():
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    X, y = labelled(40, 300, 1.5, 3)
    Xt, _ = labelled(200, 300, 1.5, 4)
    scaler = StandardScaler().fit(X)
    full = LogisticRegression(max_iter=20000, tol=1e-10).fit(scaler.transform(X), y).predict(scaler.transform(Xt))
    np.testing.assert_array_equal(linear_probe(X, y, Xt), full)


def test_the_diagnostic_sigma_is_the_sources_typical_score_of_the_predicted_activity():
    from scipy.stats import spearmanr

    from egocp.study.probe import _activity_sigma_rank

    typical = pd.Series({"walk": 120.0, "chopping": 50.0, "fridge": 90.0})
    pred = np.array(["walk", "chopping", "fridge", "walk", "chopping", "fridge"] * 10)
    score = np.random.default_rng(0).gamma(2.0, 30.0, len(pred)) + np.where(pred == "walk", 80.0, 0.0)
    out = _activity_sigma_rank(typical, pred, score, np.arange(len(pred)) * 8, np.full(len(pred), "P06_01"), 0)
    assert out["rho_activity_sigma"] == pytest.approx(spearmanr(typical[pred].to_numpy(), score).statistic)
    assert out["rho_activity_sigma"] > 0.3 and out["n_sigma"] == len(pred)
    assert out["rho_activity_sigma_lo"] < out["rho_activity_sigma"] < out["rho_activity_sigma_hi"]


def test_the_probe_refuses_what_it_cannot_fit():
    X, y = labelled(30, 5, 2.0, 0)
    with pytest.raises(ValueError, match="two classes"):
        linear_probe(X, np.full(30, "walk"), X)
    with pytest.raises(ValueError, match="X_train, X_test"):
        linear_probe(X, y, X[:, :4])
    bad = X.copy()
    bad[7, 2] = np.nan
    with pytest.raises(ValueError, match="X_test: non-finite value at row 7"):
        linear_probe(X, y, bad)


# --- on a synthetic world: held-out participants, the small CNN's Stage-1 row ------------------
@pytest.fixture(scope="module")
def world(tmp_path_factory):
    from egocp.data import load_epic_fields, make_synthetic
    from egocp.data.synthetic.generate import read_metadata
    from egocp.predictors import predict_dataset
    from egocp.study.anchors import anchor_table

    root = tmp_path_factory.mktemp("probe")
    make_synthetic(root, participants=["P01", "P06"], frames=600, seed=0, render=False, progress=False)
    data = load_epic_fields(root, progress=False)
    predictions = {"const-vel": predict_dataset(data, "const-vel", ks=[10], cache_dir=None, workers=1,
                                                progress=False)}
    return data, predictions, anchor_table(data, predictions, ks=[10], meta=read_metadata(root))


class LabelBackbone:
    """A 'backbone' whose embedding is the frame's activity, one-hot (``noise`` = 0), or noise."""

    dim = len(CLASSES) + 3

    def __init__(self, anchors, noise: bool, name: str):
        self.name, self.noise = name, noise
        self.label = {(v, int(a)): act for v, a, act in zip(anchors.video, anchors.anchor, anchors.activity)}

    def embed(self, video, frames, progress=None):
        rng = np.random.default_rng(int(frames[0]) if len(frames) else 0)
        out = rng.normal(size=(len(frames), self.dim)).astype(np.float32)
        if not self.noise:
            out[:, : len(CLASSES)] = 0.1 * out[:, : len(CLASSES)]
            for i, f in enumerate(frames):
                lab = self.label[(video.id, int(f))]
                out[i, np.flatnonzero(CLASSES == lab)] += 3.0
                out[i, len(CLASSES) + hash(lab) % 3] += 3.0
        return out


def test_probe_table_trains_on_the_source_and_scores_held_out_frames(world):
    data, _, anchors = world
    cv = anchors[(anchors.predictor == "const-vel") & (anchors.k == 10)]
    assert (cv.activity != "").all() and cv[cv.participant == "P01"].activity.nunique() >= 2
    backbones = {"labels": LabelBackbone(anchors, False, "labels"), "noise": LabelBackbone(anchors, True, "noise")}
    table = probe_table(data, anchors, backbones, "P01", ["P06"], train_stride=4, test_stride=8)
    assert tuple(table.columns) == PROBE_COLUMNS and list(table.backbone) == ["labels", "noise"]
    t = table.set_index("backbone")
    assert t.loc["labels", "accuracy"] > 0.95 and bool(t.loc["labels", "above_chance"])
    assert not bool(t.loc["noise", "above_chance"])
    # the diagnostic sigma's rank, on every held-out frame, within its interval
    every = cv[(cv.participant == "P06") & (cv.anchor % 8 == 0)]
    assert (t.n_sigma == len(every)).all()
    assert t.loc["labels", "rho_activity_sigma_lo"] <= t.loc["labels", "rho_activity_sigma"] <= \
        t.loc["labels", "rho_activity_sigma_hi"]
    # real data carry no activity labels: no rows, the same columns
    unlabelled = anchors.assign(activity="")
    assert probe_table(data, unlabelled, backbones, "P01", ["P06"]).columns.tolist() == list(PROBE_COLUMNS)
    assert probe_table(data, unlabelled, backbones, "P01", ["P06"]).empty
    with pytest.raises(ValueError, match="source"):
        probe_table(data, anchors, backbones, "P99", ["P06"])


def test_the_small_cnn_gets_a_stage1_row_and_a_probe_row(world, tmp_path):
    from egocp.difficulty.models import TrainConfig
    from egocp.difficulty.pipeline import stage1_targets
    from egocp.difficulty.small_cnn import CnnConfig
    from egocp.study.backbone_quality import QUALITY_COLUMNS, fit_other_backbones, stage1_quality

    data, _, anchors = world
    # a large step: from an output of 0 the net must first reach the log scores' level (about 5)
    fast = TrainConfig(hidden=(16,), max_epochs=40, patience=40, lr=1e-2)
    fitted, skipped = fit_other_backbones(data["P01"], {}, names=("small-cnn",), cache_dir=tmp_path,
                                          backbone_kwargs={"small-cnn": {"config": CnnConfig(max_epochs=4)}},
                                          k=10, stage1_stride=4, stage1_config=fast, bridge_config=fast)
    assert skipped == {} and set(fitted) == {"small-cnn"}
    models, cnn = fitted["small-cnn"]
    assert cnn.name == "small-cnn" and models.backbone_name == "small-cnn" and models.quantile is None
    # trained on Stage 1's rows and target
    refs, _, _ = stage1_targets(data["P01"], 10, 4)
    assert cnn.history["n_rows"] == len(refs) == models.n_stage1 and cnn.history["source"] == "P01"
    # its thumbnails are cached on disk beside the other embeddings
    assert any(p.name.startswith("thumbnail-") for p in tmp_path.iterdir())
    q = stage1_quality(data, anchors, fitted, ["P06"], stride=8).set_index("backbone")
    assert tuple(q.reset_index().columns) == QUALITY_COLUMNS
    assert q.loc["small-cnn", "rho_score_lo"] <= q.loc["small-cnn", "rho_score"] <= q.loc["small-cnn", "rho_score_hi"]
    assert q.rho_score.between(-1, 1).all() and (q.block_rows >= 1).all()
    # the held-out anchors of an activity P01 shows, and Stage 1's rank on them alone
    held = anchors[(anchors.predictor == "const-vel") & (anchors.participant == "P06") & (anchors.anchor % 8 == 0)]
    p01 = set(anchors[(anchors.predictor == "const-vel") & (anchors.participant == "P01")].activity)
    assert q.loc["small-cnn", "n_seen"] == int(held.activity.isin(p01).sum()) > 0
    assert -1 <= q.loc["small-cnn", "rho_seen"] <= 1
    backbones = probe_backbones(fitted, tmp_path)
    assert list(backbones) == ["small-cnn", "thumbnail"] and backbones["thumbnail"] is cnn.thumbnail
    table = probe_table(data, anchors, backbones, "P01", ["P06"], train_stride=4, test_stride=8)
    assert list(table.backbone) == list(backbones) and table.accuracy.between(0, 1).all()
    assert (table.chance_uniform == 1 / table.n_classes).all()
