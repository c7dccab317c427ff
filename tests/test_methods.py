"""The adaptive methods as objects: one interface (fit, calibrate, predict, provenance), a
registry by name, and the guarantee each calibrated region carries on exchangeable rows."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from egocp.study.tables.adaptive import _check_methods
from egocp.study.methods import ADAPTIVE_METHODS
from egocp.study.methods import (METHODS, AdaptiveMethod, NormalizedCP, Region, SplitRows, get_method, method_names,
                                 register, unregister)


class SpeedSigma:
    """A stand-in sigma model: exp of the first feature column (floored), as a trained one gives."""

    def __init__(self, column: int = 0, floor: float = 0.05):
        self.column, self.floor = column, floor

    def sigma(self, x):
        return np.maximum(np.exp(np.asarray(x, float)[:, self.column]), self.floor)


def fake_models(k: int = 10):
    return SimpleNamespace(bridge=SpeedSigma(), kinematic=SpeedSigma(), pooled=SpeedSigma(), quantile=SpeedSigma(),
                           leaky={k: SpeedSigma()}, stage1=None, sigma_floor=0.05, source="P01",
                           pooled_from=("P02", "P03"), n_pooled=900, quantile_from=("P02", "P03"), n_stage1=300,
                           predictor="const-vel")


def rows(n: int, seed: int, speed_column: int | None = None) -> SplitRows:
    """Heteroscedastic scores whose scale is exp(feature 0), the displacement that scale:
    exchangeable across seeds. With ``speed_column``, that feature column holds the difficulty
    as a (positive) speed. The leaky features are 18 columns, the first the difficulty."""
    rng = np.random.default_rng(seed)
    feat = rng.normal(scale=0.7, size=(n, 20))
    score = np.exp(feat[:, 0]) * rng.exponential(size=n)
    if speed_column is not None:
        feat[:, speed_column] = np.exp(feat[:, 0])
    return SplitRows(score, feat, feat[:, :18].copy(), np.exp(feat[:, 0]))


#: Table 3's rows as the paper prints them: the registry's order must keep them.
TABLE3_ORDER = ("std-cp", "speed", "knn", "loglinear", "leaky-loglinear", "conditional", "bridge", "kinematic", "pooled",
                "quantile", "weighted", "stage1", "mondrian", "mondrian-displacement", "oracle", "oracle-calibration",
                "leaky")


def test_the_registry_gives_the_table_order_and_every_set_the_tables_use():
    assert ADAPTIVE_METHODS == TABLE3_ORDER
    assert all(issubclass(cls, AdaptiveMethod) and cls.name == name for name, cls in METHODS.items())
    assert all(METHODS[m].label and METHODS[m].tex for m in METHODS)
    # the candidates of "the best causal sigma" (transfer), of the real-data leader, of the
    # learned best chosen on the calibration frames, and the sigma-rank table's rows
    assert method_names(causal=True) == ("speed", "knn", "loglinear", "conditional", "bridge", "kinematic", "pooled",
                                         "quantile", "weighted", "mondrian-displacement")
    assert method_names(causal=True, ranked=True) == ("speed", "knn", "loglinear", "conditional", "bridge",
                                                      "kinematic", "pooled", "quantile")
    assert method_names(causal=True, learned=True, ranked=True) == ("knn", "loglinear", "bridge", "kinematic",
                                                                    "pooled", "quantile")
    assert method_names(ranked=True, order="ranks") == ("speed", "knn", "loglinear", "leaky-loglinear", "conditional",
                                                        "stage1", "bridge", "kinematic", "pooled", "quantile",
                                                        "oracle", "leaky")
    # nothing that sees the future, the outcome or the images is causal
    assert not {"leaky", "leaky-loglinear", "oracle", "oracle-calibration", "stage1"} & set(method_names(causal=True))
    assert method_names(kind="reference") == ("oracle", "oracle-calibration")
    assert method_names(kind="ablation") == ("leaky-loglinear", "leaky")


def test_registering_refuses_a_class_without_its_label_or_tex_and_unregistering_an_unknown_name():
    class Bare(NormalizedCP):
        name = "bare"

    with pytest.raises(ValueError, match="needs a label and a tex name"):
        register(Bare)
    assert "bare" not in METHODS
    with pytest.raises(KeyError, match="no method 'bare'"):
        unregister("bare")


def test_split_rows_check_their_shapes():
    with pytest.raises(ValueError, match=r"feat: expected shape \(3, F\)"):
        SplitRows(np.ones(3), feat=np.ones((2, 20)))
    with pytest.raises(ValueError, match="score: expected shape"):
        SplitRows(np.ones((3, 1)))
    r = SplitRows(np.ones(3), feat=np.zeros((3, 20)))
    assert len(r) == 3 and (r.with_score(np.zeros(3)).score == 0).all() and (r.score == 1).all()


def test_an_unknown_method_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown method 'bogus' \(known: std-cp, "):
        get_method("bogus")


@pytest.mark.parametrize("name", ["std-cp", "bridge", "kinematic", "pooled", "quantile", "leaky", "mondrian",
                                  "mondrian-displacement", "weighted"])
def test_each_method_covers_exchangeable_rows(name):
    cal, test = rows(3000, 1), rows(3000, 2)
    region = get_method(name, alpha=0.1).fit(fake_models(), k=10).calibrate(cal).predict(test)
    assert isinstance(region, Region)
    assert region.radius.shape == region.positions.shape == (3000,)
    assert region.n_cal == 3000
    covered = test.score[region.positions] <= region.radius
    assert 0.87 <= covered.mean() <= 0.93, covered.mean()
    if name in ("std-cp", "mondrian", "mondrian-displacement"):
        assert region.sigma is None
    else:
        assert region.sigma.shape == (3000,) and (region.sigma > 0).all()


def test_the_oracle_scales_by_the_realised_score_so_it_covers_every_frame_above_the_floor():
    cal, test = rows(3000, 1), rows(3000, 2)
    region = get_method("oracle").fit(fake_models(), k=10).calibrate(cal).predict(test)
    np.testing.assert_array_equal(region.sigma, np.maximum(test.score, 0.05))
    assert (test.score <= region.radius).all()    # a reference, not a method: it sees the outcome


def test_a_sigma_that_tracks_difficulty_gives_wider_regions_where_scores_are_larger():
    cal, test = rows(3000, 1), rows(3000, 2)
    region = get_method("kinematic").fit(fake_models(), k=10).calibrate(cal).predict(test)
    hard = test.feat[:, 0] > np.quantile(test.feat[:, 0], 0.75)
    assert np.median(region.radius[hard]) > 2 * np.median(region.radius[~hard])


def test_provenance_names_inputs_participants_and_rows():
    models = fake_models()
    assert get_method("std-cp").fit(models).provenance["trained_on"] == []
    kin = get_method("kinematic").fit(models).provenance
    assert kin["trained_on"] == ["P01"] and kin["training_rows"] == 300 and "kinematic" in kin["inputs"]
    pooled = get_method("pooled").fit(models).provenance
    assert pooled["trained_on"] == ["P01", "P02", "P03"] and pooled["training_rows"] == 900
    assert get_method("oracle").fit(models).provenance["trained_on"] == []


def test_methods_that_need_a_model_say_which_one():
    models = fake_models()
    models.pooled = None
    with pytest.raises(ValueError, match="pooled_sources"):
        get_method("pooled").fit(models).calibrate(rows(100, 0))
    with pytest.raises(ValueError, match="no model for k=20"):
        get_method("leaky").fit(fake_models(k=10), k=20).calibrate(rows(100, 0))


def test_adding_a_method_is_one_class():
    @register
    class FirstFeature(NormalizedCP):
        name, inputs = "first-feature", "the first kinematic feature, untrained"
        label, tex = "normalized CP, sigma = exp of the first kinematic feature", "First feature"

        def sigma(self, rows):
            return np.exp(rows.feat[:, 0])

    try:
        _check_methods(["std-cp", "first-feature"], backbone=None)   # the tables accept it
        assert method_names()[-1] == "first-feature" and "first-feature" in method_names(ranked=True)
        region = get_method("first-feature").fit(fake_models()).calibrate(rows(2000, 1)).predict(rows(2000, 2))
        assert region.radius.shape == (2000,)
    finally:
        unregister("first-feature")
    assert "first-feature" not in method_names()


def test_stage1_embeds_the_same_frames_at_every_horizon_and_never_loses_a_split():
    import pandas as pd

    from egocp.study.methods import Stage1CP

    method = Stage1CP().fit(fake_models(), stage1_stride=4)
    k10 = SplitRows(np.ones(9), rows=pd.DataFrame({"anchor": [0, 1, 2, 3, 4, 5, 6, 7, 8]}))
    k20 = SplitRows(np.ones(7), rows=pd.DataFrame({"anchor": [1, 2, 3, 4, 5, 7, 8]}))
    frames = lambda rows: rows.rows["anchor"].to_numpy()[method.subset(rows)].tolist()  # noqa: E731
    assert frames(k10) == [0, 4, 8] and frames(k20) == [4, 8]
    off_grid = SplitRows(np.ones(5), rows=pd.DataFrame({"anchor": [1, 5, 9, 13, 17]}))
    assert method.subset(off_grid).tolist() == [0, 4]


@pytest.mark.parametrize("name", ["speed", "knn", "loglinear", "leaky-loglinear", "conditional"])
def test_the_baselines_cover_exchangeable_rows_and_the_trained_ones_learn_on_the_source_rows(name):
    """The speed baseline reads the last step's speed column; knn and loglinear fit their own
    model on the source rows they are given (``train``), and refuse to run without them."""
    from egocp.difficulty import FEATURE_NAMES

    speed = FEATURE_NAMES.index("trans_vel")
    cal, test, train = rows(3000, 1, speed), rows(3000, 2, speed), rows(2000, 3, speed)
    obj = get_method(name, alpha=0.1).fit(fake_models(), k=10, train=train)
    region = obj.calibrate(cal).predict(test)
    covered = test.score[region.positions] <= region.radius
    assert 0.87 <= covered.mean() <= 0.93, covered.mean()
    hard = test.feat[:, 0] > np.quantile(test.feat[:, 0], 0.75)
    assert np.median(region.radius[hard]) > 2 * np.median(region.radius[~hard])     # it tracks the difficulty
    if name == "conditional":        # calibrated, never trained: the slack of its guarantee is a fact of the table
        assert obj.provenance["training_rows"] == 0 and region.extra["conditional_slack"] == pytest.approx(3 / 3001)
    elif name != "speed":
        assert obj.provenance["training_rows"] == 2000
        with pytest.raises(ValueError, match="source participant's rows"):
            get_method(name).fit(fake_models(), k=10)


def test_mondrian_on_displacement_covers_every_calibration_edged_quartile_and_never_reads_the_test_edges():
    from egocp.conformal import assign_bins, fit_bin_edges

    cal, test = rows(4000, 1), rows(4000, 2)
    obj = get_method("mondrian-displacement", alpha=0.1).fit(fake_models(), k=10).calibrate(cal)
    np.testing.assert_array_equal(obj.edges, fit_bin_edges(cal.disp, 4))      # the calibration frames' quartiles
    region = obj.predict(test)
    assert region.extra["mondrian_bins"] == 4 and len(np.unique(region.radius)) == 4
    quartile = assign_bins(test.disp, obj.edges)
    covered = test.score <= region.radius
    for q in range(4):
        assert 0.86 <= covered[quartile == q].mean() <= 0.94, (q, covered[quartile == q].mean())
    # where one threshold under-covers the top quartile of this heteroscedastic score
    one = get_method("std-cp").fit(fake_models()).calibrate(cal).predict(test)
    assert (test.score <= one.radius)[quartile == 3].mean() < 0.8
    # the thresholds are a function of the calibration rows alone: other test rows, the same thresholds per bin
    shifted = obj.predict(rows(500, 7))
    assert set(np.unique(shifted.radius)) <= set(np.unique(region.radius))


def test_mondrian_on_displacement_merges_quartiles_that_tied_displacements_leave_empty():
    cal = rows(1000, 1)
    still = SplitRows(cal.score, cal.feat, cal.leaky, np.where(np.arange(1000) < 600, 0.0, cal.disp))
    obj = get_method("mondrian-displacement").fit(fake_models()).calibrate(still)
    region = obj.predict(rows(1000, 2))
    assert region.extra["mondrian_bins"] < 4 and np.isfinite(region.radius).all()
    with pytest.raises(ValueError, match="displacement"):
        get_method("mondrian-displacement").calibrate(SplitRows(cal.score, cal.feat))
