"""Stage-1/Bridge regressors and the source-participant pipeline."""

import numpy as np
import pytest
import torch

from egocp.data import load_epic_fields, make_synthetic
from egocp.difficulty import (
    SIGMA_FLOOR_FRACTION,
    DifficultyRegressor,
    TrainConfig,
    fit_difficulty_models,
    get_backbone,
    train_regressor,
)
from egocp.study.tables.adaptive import adaptive_table
from egocp.study.methods import ADAPTIVE_METHODS
from egocp.predictors import predict_dataset

FAST = TrainConfig(hidden=(16,), max_epochs=25, patience=5, batch_size=512)


def toy(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 5))
    y = 0.8 * X[:, 0] - 0.5 * X[:, 1] ** 2 + 0.1 * rng.normal(size=n)
    return X, y


def test_learns_a_signal_with_early_stopping_on_the_chronological_tail():
    X, y = toy()
    m = train_regressor(X, y, FAST)
    pred = m.predict_log(X[-400:])
    assert np.corrcoef(pred, y[-400:])[0, 1] > 0.8
    h = m.history
    assert len(h["val_loss"]) <= FAST.max_epochs and 0 <= h["best_epoch"] < len(h["val_loss"])
    assert h["val_loss"][h["best_epoch"]] == min(h["val_loss"])
    # standardisation statistics come from the training rows only (not the tail)
    np.testing.assert_allclose(m.mean, X[:1600].mean(axis=0))


def test_training_is_deterministic_given_the_seed():
    X, y = toy()
    a, b = train_regressor(X, y, FAST), train_regressor(X, y, FAST)
    np.testing.assert_array_equal(a.predict_log(X[:100]), b.predict_log(X[:100]))
    c = train_regressor(X, y, TrainConfig(**{**FAST.__dict__, "seed": 1}))
    assert not np.array_equal(a.predict_log(X[:100]), c.predict_log(X[:100]))


def test_pinball_loss_learns_the_conditional_quantile():
    # heteroscedastic noise: the 0.9-quantile is 1.2816 * spread(x) above the mean
    rng = np.random.default_rng(3)
    X = rng.normal(size=(6000, 3))
    spread = 0.2 + 0.6 * (X[:, 0] > 0)
    y = 0.5 * X[:, 1] + spread * rng.normal(size=len(X))
    cfg = TrainConfig(hidden=(32,), max_epochs=60, patience=8, batch_size=256, loss="pinball", quantile=0.9)
    q = train_regressor(X[:5000], y[:5000], cfg)
    pred = q.predict_log(X[5000:])
    held = y[5000:] <= pred
    assert abs(held.mean() - 0.9) < 0.03
    for side in (X[5000:, 0] > 0, X[5000:, 0] <= 0):   # conditional, not only marginal
        assert abs(held[side].mean() - 0.9) < 0.07
    mean = train_regressor(X[:5000], y[:5000], TrainConfig(hidden=(32,), max_epochs=60, patience=8, batch_size=256))
    assert (y[5000:] <= mean.predict_log(X[5000:])).mean() < 0.65   # the MSE model targets the mean
    with pytest.raises(ValueError, match="config.loss"):
        train_regressor(X[:100], y[:100], TrainConfig(loss="l1"))
    with pytest.raises(ValueError, match="config.quantile"):
        train_regressor(X[:100], y[:100], TrainConfig(loss="pinball", quantile=1.0))


def test_sigma_is_floored_never_dropped():
    X, y = toy()
    m = train_regressor(X, y - 50.0, FAST, sigma_floor=0.3)  # predictions near exp(-50)
    s = m.sigma(X[:200])
    assert s.shape == (200,) and np.all(s >= 0.3) and np.all(np.isfinite(s))
    default = train_regressor(X, y, FAST)
    assert default.sigma_floor == pytest.approx(SIGMA_FLOOR_FRACTION * np.median(np.exp(y)))
    # and capped at the largest training target: inputs far outside the training range
    # (another participant's motion) cannot give a sigma beyond any seen in training
    assert default.sigma_ceiling == pytest.approx(np.exp(y.max()))
    far = default.sigma(np.vstack([X[:5] * 1e3, -X[:5] * 1e3]))
    assert np.all(far <= default.sigma_ceiling * (1 + 1e-12)) and np.all(far >= default.sigma_floor)


def test_save_and_load_roundtrip_without_pickle(tmp_path):
    X, y = toy()
    m = train_regressor(X, y, FAST, kind="bridge", feature_names=[f"f{i}" for i in range(5)])
    path = m.save(tmp_path / "bridge")
    assert path.suffix == ".safetensors" and (tmp_path / "bridge.json").is_file()
    back = DifficultyRegressor.load(tmp_path / "bridge")
    np.testing.assert_array_equal(back.predict_log(X[:50]), m.predict_log(X[:50]))
    assert back.kind == "bridge" and back.sigma_floor == m.sigma_floor and back.feature_names[0] == "f0"
    assert back.sigma_ceiling == m.sigma_ceiling and np.isfinite(back.sigma_ceiling)
    # a pickled object where weights belong is refused
    torch.save({"evil": object()}, tmp_path / "bad.safetensors")
    (tmp_path / "bad.json").write_text((tmp_path / "bridge.json").read_text())
    with pytest.raises(ValueError, match="cannot load"):
        DifficultyRegressor.load(tmp_path / "bad")


def test_bad_inputs_name_the_row():
    X, y = toy(200)
    y[7] = np.nan
    with pytest.raises(ValueError, match="y: non-finite value at row 7"):
        train_regressor(X, y, FAST)
    m = train_regressor(*toy(200), FAST)
    X2 = X.copy()
    X2[3, 1] = np.inf
    with pytest.raises(ValueError, match="X: non-finite feature at row 3"):
        m.predict_log(X2)
    with pytest.raises(ValueError, match=r"expected shape \(N, 5\)"):
        m.predict_log(X[:, :4])


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("adaptive")
    make_synthetic(root, participants=["P01", "P02", "P06", "P07", "P10"], frames=1500, render=False, progress=False)
    data = load_epic_fields(root)
    preds = {"const-vel": predict_dataset(data, "const-vel", ks=[10, 20], cache_dir=None, workers=1,
                                          progress=False)}
    backbone = get_backbone("image-stats", progress=False)
    models = fit_difficulty_models(data["P01"], backbone, stage1_stride=6, stage1_config=FAST,
                                   bridge_config=FAST, pooled_sources=[data["P02"]])
    return data, preds, backbone, models


def test_the_pooled_model_learns_from_participants_outside_the_splits(study):
    from egocp.study.anchors import anchor_features, anchor_table
    from egocp.study.tables.adaptive import available_methods

    data, preds, backbone, models = study
    assert models.pooled_from == ("P01", "P02") and models.pooled.kind == "pooled"
    assert models.pooled.in_dim == models.kinematic.in_dim == 20
    rows = anchor_table({"P07": data["P07"]}, preds, ks=[10])
    feat = anchor_features(data, rows)
    assert not np.allclose(models.pooled.sigma(feat), models.kinematic.sigma(feat))
    assert "pooled" in available_methods(models)
    alone = fit_difficulty_models(data["P01"], backbone, stage1_stride=6, stage1_config=FAST, bridge_config=FAST,
                                  leaky_ks=())
    assert alone.pooled is None and "pooled" not in available_methods(alone)
    assert "pooled" not in available_methods({"const-vel": models, "other": alone})
    # the quantile regressor learns from the same rows as pooled, with the pinball loss
    assert models.quantile_from == ("P01", "P02") and models.quantile.config.loss == "pinball"
    assert models.quantile.config.quantile == 0.9 and "quantile" in available_methods(models)
    above = (models.quantile.sigma(feat) > models.pooled.sigma(feat)).mean()
    assert above > 0.8   # the upper tail sits above the typical (geometric-mean) score
    none = fit_difficulty_models(data["P01"], backbone, stage1_stride=6, stage1_config=FAST, bridge_config=FAST,
                                 leaky_ks=(), quantile_level=None)
    assert none.quantile is None and "quantile" not in available_methods(none)
    assert alone.quantile_from == ("P01",)


def test_models_are_trained_on_the_source_only(study):
    data, _, _, models = study
    assert models.source == "P01" and models.backbone_name == "image-stats"
    assert models.n_stage1 == len(range(0, models.n_source, 6))
    assert models.bridge.in_dim == 20 and models.kinematic.in_dim == 20
    assert sorted(models.leaky) == [10, 20, 30] and all(m.in_dim == 18 for m in models.leaky.values())
    assert models.leaky[20].kind == "leaky-k20"


def test_adaptive_table_has_every_method_split_and_horizon(study):
    data, preds, backbone, models = study
    splits = {"cal-P06": ("P06", ("P07", "P10")), "cal-P10": ("P10", ("P06", "P07"))}
    tab = adaptive_table(data, preds, models, backbone=backbone, splits=splits, ks=[10, 20],
                         stage1_stride=10, progress=False)
    assert len(tab) == 2 * 1 * 2 * len(ADAPTIVE_METHODS)
    for col in ["split", "predictor", "k", "method", "n_cal", "n_test", "coverage", "q4_own", "q4_identity",
                "q4_sigma", "q4_displacement", "radius_deg_median", "radius_trans_median"]:
        assert col in tab.columns
    std = tab[tab.method == "std-cp"]
    # the paper's Q4 of standard CP is the identity of its coverage (up to ties and bin rounding)
    np.testing.assert_allclose(std.q4_own, std.q4_identity, atol=0.01)
    assert (tab[tab.method == "oracle"].coverage == 1.0).all()
    s1 = tab[tab.method == "stage1"]
    assert (s1.n_test < std.n_test.values).all()
    assert tab[["coverage", "q4_own", "q4_sigma", "q4_displacement"]].apply(lambda c: c.between(0, 1)).all().all()


def test_a_split_without_calibration_anchors_keeps_a_nan_row_per_method(study):
    data, preds, backbone, models = study
    cal_videos = {v.id for v in data["P06"].videos}
    empty = {name: {key: p.subset(slice(0)) if key[0] in cal_videos else p
                    for key, p in table.items()} for name, table in preds.items()}
    methods = ("std-cp", "bridge", "mondrian")
    tab = adaptive_table(data, empty, models, splits={"cal-P06": ("P06", ("P07",)), "cal-P10": ("P10", ("P07",))},
                         ks=[10], methods=methods, progress=False)
    bad, good = tab[tab.split == "cal-P06"], tab[tab.split == "cal-P10"]
    assert list(bad.method) == list(methods) and (bad.note == "no calibration anchors").all()
    assert bad.coverage.isna().all() and (bad.n_cal == 0).all() and (bad.n_test > 0).all()
    assert good.coverage.notna().all() and (good[good.method != "mondrian"].note == "").all()
    # a Mondrian bin with few calibration anchors is named, not hidden (generator 3.0's P10 has one)
    assert good[good.method == "mondrian"].note.str.fullmatch(r"(infinite threshold in Mondrian bin.*)?").all()


def test_transfer_checks_measure_every_target_and_say_what_was_missed(study):
    from egocp.study.methods import method_names
    from egocp.study.transfer import best_causal, transfer_checks, transfer_sentences

    CAUSAL_METHODS = method_names(causal=True)

    data, preds, backbone, models = study
    splits = {"cal-P06": ("P06", ("P07", "P10"))}
    checks = transfer_checks(data, preds, models, splits, [10, 20])
    have = {"std-cp", "mondrian", *CAUSAL_METHODS} & set(checks.method)
    assert set(checks.method) == have and len(checks) == 2 * len(have) and "mondrian" in have
    std = checks[checks.method == "std-cp"]
    assert np.allclose(std.radius_ratio, 1.0) and (std.coverage == std.std_coverage).all()
    assert ((checks.shortfall == 0) == checks.meets).all() and (checks.shortfall >= 0).all()
    assert (checks.q_min <= checks[["q1", "q2", "q3", "q4"]].mean(axis=1) + 1e-12).all()
    best = best_causal(checks)
    assert len(best) == 2 and set(best.method) <= set(CAUSAL_METHODS)
    assert (best.method == best.recommended).all()
    lines = transfer_sentences(checks)
    assert f"met in {int(best.meets.sum())} of 2 cells" in lines[0]
    assert len([ln for ln in lines if ln.startswith("  - ")]) == int((~best.meets).sum())
    assert any(ln.startswith("- **Mondrian CP on the Bridge's sigma:**") for ln in lines)


def test_a_shortfall_adds_the_amounts_by_which_each_target_is_missed():
    from egocp.study.transfer import _shortfall

    row = {"method": "kinematic", "coverage": 0.86, "q_min": 0.80, "q_max": 0.99, "radius_ratio": 1.0}
    assert _shortfall(row) == pytest.approx(0.02 + 0.05 + 0.02 + 0.15)
    assert _shortfall({**row, "coverage": 0.9, "q_min": 0.9, "q_max": 0.95, "radius_ratio": 0.8}) == 0.0
    assert _shortfall({**row, "method": "mondrian"}) == pytest.approx(0.05)
    assert _shortfall({**row, "method": "std-cp"}) == 0.0


def test_the_best_causal_method_is_chosen_on_the_calibration_frames_not_on_the_test_outcome():
    import pandas as pd

    from egocp.study.transfer import best_causal, transfer_sentences

    checks = pd.DataFrame({"split": "cal-P06", "k": 10, "method": ["std-cp", "kinematic", "loglinear"],
                           "coverage": [0.9, 0.95, 0.86], "q1": 0.9, "q2": 0.9, "q3": 0.9, "q4": 0.9,
                           "q_min": 0.9, "q_max": 0.9, "radius_ratio": [1.0, 0.8, 0.8], "std_coverage": 0.9,
                           "spearman_cal": [np.nan, 0.2, 0.6]})
    checks["shortfall"] = [0.0, 0.0, 0.02]
    checks["coverage_shortfall"] = [0.0, 0.0, 0.02]
    checks["meets"] = checks.shortfall == 0
    assert best_causal(checks).method.tolist() == ["loglinear"]          # better ranked, though it covers less
    assert "picked by its sigma's rank on the calibration frames" in transfer_sentences(checks)[0]
    # without calibration ranks there is no pick (no fallback to the test outcome)
    assert best_causal(checks.drop(columns="spearman_cal")).empty
