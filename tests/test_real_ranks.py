"""The real-data row: the sigma methods on real trajectories, their rank table with intervals,
the sigma-quartile coverages, the reproduce stage (skipped with a note without the data) and
the page text."""

import shutil

import numpy as np
import pandas as pd
import pytest

from egocp.data import Participant, Video
from egocp.geometry import Poses
from egocp.study.real_sigma import (RANK_EXTRA_COLUMNS, REGION_COLUMNS, in_metres, real_rank_tables, real_regions,
                                    real_sequences, sequence_id, time_parts)
from egocp.study.quartiles import QUARTILE_COLUMNS, quartile_replicates, sigma_quartile_table
from egocp.study.uncertainty import SIGMA_RANK_COLUMNS


# --- the protocol ------------------------------------------------------------------------------

def test_time_parts_are_consecutive_with_a_k_frame_guard():
    anchors = np.r_[np.arange(1, 400), np.arange(450, 1000)]          # a registration gap
    for k in (1, 10, 30):
        train, cal, test = time_parts(anchors, k)
        assert len(train) == round(0.25 * len(anchors))
        assert anchors[cal[0]] > anchors[train[-1]] + k and anchors[test[0]] > anchors[cal[-1]] + k
        assert anchors[cal[0] - 1] <= anchors[train[-1]] + k        # only the guard was dropped
        assert cal[-1] + 1 == round(0.5 * len(anchors)) and test[-1] == len(anchors) - 1
        assert not (set(train) & set(cal)) and not (set(cal) & set(test))


def test_time_parts_refuse_what_is_not_one_video_or_not_fractions():
    with pytest.raises(ValueError, match="anchors"):
        time_parts([3, 2, 5, 6], 1)
    with pytest.raises(ValueError, match="bounds"):
        time_parts(np.arange(10), 1, (0.5, 0.25))
    with pytest.raises(ValueError, match="bounds"):
        time_parts(np.arange(10), 1, (0.0, 0.5))


def test_a_source_in_scene_units_becomes_metres():
    rng = np.random.default_rng(0)
    c = np.cumsum(rng.normal(size=(50, 3)), axis=0)
    p = Participant("P01", [Video("P01_01", np.arange(1, 51), Poses(np.broadcast_to(np.eye(3), (50, 3, 3)), c))])
    m = in_metres(p, 0.5)
    np.testing.assert_allclose(m.videos[0].poses.c, c * 0.0005)
    np.testing.assert_array_equal(m.videos[0].poses.R, p.videos[0].poses.R)
    assert m.id == "P01" and m.videos[0].id == "P01_01"
    with pytest.raises(ValueError, match="unit_mm"):
        in_metres(p, 0.0)
    assert sequence_id("tum_fr1_xyz_groundtruth.txt") == "tum_fr1_xyz"


# --- the tables on constructed regions ------------------------------------------------------------

def _regions(seed=0, n_cal=600, n_test=2000):
    """One cell of regions where the ``loglinear`` sigma is the frames' true difficulty and
    ``speed``/``knn`` are random: normalized CP for the sigmas, one threshold for std-cp."""
    from egocp.conformal import SplitCP

    rng = np.random.default_rng(seed)
    n = n_cal + n_test
    log_d = np.zeros(n)
    for i in range(1, n):                                   # slowly varying difficulty (autocorrelated frames)
        log_d[i] = 0.98 * log_d[i - 1] + 0.2 * rng.normal()
    d = np.exp(log_d)
    score = d * rng.exponential(size=n)
    cal, test = slice(0, n_cal), slice(n_cal, n)
    sigmas = {"loglinear": d, "speed": np.exp(rng.normal(size=n)), "knn": np.exp(rng.normal(size=n))}
    blocks = []
    std = SplitCP(0.1).calibrate(score[cal])
    for method, sig in {"std-cp": None, **sigmas}.items():
        cp = SplitCP(0.1).calibrate(score[cal], sigma=sig[cal] if sig is not None else None)
        radius = cp.threshold(sigma=sig[test]) if sig is not None else std.threshold(n=n_test)
        for role, part in (("calibration", cal), ("test", test)):
            m = part.stop - part.start
            blocks.append(pd.DataFrame({
                "split": "real:toy/trained-first-quarter", "sequence": "toy", "training": "trained-first-quarter",
                "predictor": "const-vel", "k": 10, "score": "geodesic", "participant": "toy", "video": "toy",
                "anchor": np.arange(part.start, part.stop) + 1, "role": role, "method": method,
                "sigma": np.nan if sig is None else sig[part],
                "radius": radius if role == "test" else np.nan,
                "covered": (score[test] <= radius) if role == "test" else pd.array([pd.NA] * m, dtype="boolean"),
                "score_value": score[part], "displacement": d[part], "trained_on": "", "training_rows": 0}))
    out = pd.concat(blocks, ignore_index=True)
    out["covered"] = out["covered"].astype("boolean")
    return out[REGION_COLUMNS]


def test_a_sigma_that_tracks_difficulty_ranks_positively_and_beats_a_random_one():
    ranks, quartiles = real_rank_tables(_regions(), n_resamples=200)
    assert list(ranks.columns) == SIGMA_RANK_COLUMNS + RANK_EXTRA_COLUMNS
    assert set(ranks["method"]) == {"speed", "knn", "loglinear"}          # std-cp has no sigma to rank
    r = ranks.set_index("method")
    assert (r["spearman_lo"] <= r["spearman"]).all() and (r["spearman"] <= r["spearman_hi"]).all()
    assert (r["n"] == 2000).all() and (r["block_frames"] == 100).all() and (r["n_cal"] == 600).all()
    good, rand = r.loc["loglinear"], r.loc["speed"]
    assert good.spearman > 0.3 and good.spearman_lo > 0
    assert rand.spearman_lo < 0 < rand.spearman_hi                          # a random sigma ranks nothing
    assert good.vs_baseline_lo > 0                                          # paired: it beats the random baseline
    assert r.loc["speed", "vs_baseline"] == 0
    assert good.best_causal == "loglinear" and good.leader == "loglinear"   # chosen on calibration frames
    assert r.loc["knn", "vs_leader_hi"] < 0 and good.vs_leader == 0


def test_quartile_coverage_of_a_sigma_that_tracks_difficulty_is_flat_where_one_threshold_is_not():
    _, q = real_rank_tables(_regions(), n_resamples=200)
    assert list(q.columns) == QUARTILE_COLUMNS
    own = q[(q["stratifier"] == "loglinear")].set_index(["method", "quartile"])
    assert own.loc[("loglinear", "Q1"), "n"] + own.loc[("loglinear", "Q2"), "n"] + own.loc[("loglinear", "Q3"), "n"] \
        + own.loc[("loglinear", "Q4"), "n"] == own.loc[("loglinear", "all"), "n"] == 2000
    assert (own["coverage_lo"] <= own["coverage"] + 1e-12).all() and (own["coverage"] <= own["coverage_hi"] + 1e-12).all()
    # one threshold under-covers the hard quartile and over-covers the easy one; the sigma does not
    assert own.loc[("std-cp", "Q4"), "coverage"] < 0.8 < own.loc[("std-cp", "Q1"), "coverage"]
    assert own.loc[("loglinear", "Q4"), "vs_reference_lo"] > 0 > own.loc[("loglinear", "Q1"), "vs_reference_hi"]
    assert np.isnan(own.loc[("std-cp", "Q4"), "vs_reference"])
    assert own.loc[("loglinear", "Q1"), "sigma_from"] == -np.inf and own.loc[("loglinear", "Q4"), "sigma_to"] == np.inf


def test_quartile_replicates_equal_a_loop_over_resamples():
    rng = np.random.default_rng(3)
    covered, bins = rng.random(300) < 0.9, rng.integers(0, 4, 300)
    idx = rng.integers(0, 300, size=(20, 300))
    got = quartile_replicates(covered, bins, idx)
    for r in range(20):
        c, b = covered[idx[r]], bins[idx[r]]
        want = [c[b == q].mean() if (b == q).any() else np.nan for q in range(4)] + [c.mean()]
        np.testing.assert_allclose(got[r], want)
    with pytest.raises(ValueError, match="bins"):
        quartile_replicates(covered, bins + 1, idx)
    with pytest.raises(ValueError, match="missing"):
        sigma_quartile_table(pd.DataFrame({"split": []}))


# --- on the real trajectories of ../shared ---------------------------------------------------------

@pytest.fixture
def sequences(real_data):
    return real_sequences(real_data)


def test_the_real_row_comes_from_the_shared_trajectories_in_metres(sequences):
    assert list(sequences) == ["tum_fr1_xyz", "tum_fr2_desk", "kitti_00"]
    fr1 = {"tum_fr1_xyz": sequences["tum_fr1_xyz"]}
    video = fr1["tum_fr1_xyz"]
    assert 850 < len(video) < 1000                                         # 30 s at 30 frames/s
    # a source given in half-millimetre units gives the regions of the same source in metres
    fr2 = sequences["tum_fr2_desk"]
    frames, poses = fr2.frames[:900], fr2.poses[:900]
    src_mm = Participant("P01", [Video("P01_01", frames, Poses(poses.R, poses.c * 2000.0))])
    src_m = Participant("P01", [Video("P01_01", frames, poses)])
    reg = real_regions(fr1, src_mm, 0.5, horizons=(10,))
    same = real_regions(fr1, src_m, 1000.0, horizons=(10,), methods=("loglinear",))
    ll = reg[reg["method"] == "loglinear"]
    np.testing.assert_allclose(ll["sigma"].to_numpy(float), same["sigma"].to_numpy(float), rtol=1e-9)
    assert list(reg.columns) == REGION_COLUMNS
    assert set(reg["split"]) == {"real:tum_fr1_xyz/trained-P01", "real:tum_fr1_xyz/trained-first-quarter"}
    assert set(reg["method"]) == {"std-cp", "speed", "knn", "loglinear", "leaky-loglinear", "conditional"}
    learned = reg[reg["method"] == "loglinear"].groupby("training")[["trained_on", "training_rows"]].first()
    assert learned.loc["trained-P01", "trained_on"] == "P01" and learned.loc["trained-P01", "training_rows"] > 800
    assert learned.loc["trained-first-quarter", "trained_on"] == "tum_fr1_xyz"
    first = reg[reg["split"] == "real:tum_fr1_xyz/trained-first-quarter"]
    cal, test = (first[(first["method"] == "speed") & (first["role"] == r)]["anchor"] for r in ("calibration", "test"))
    assert test.min() > cal.max() + 10                                      # the k-frame guard
    assert 0.5 < len(test) / (len(test) + len(cal)) < 0.7
    # const-vel scores of handheld TUM at k = 10 in radians and metres: a few degrees and centimetres
    assert 0.02 < first["score_value"].median() < 0.3
    ranks, quartiles = real_rank_tables(reg, n_resamples=200)
    assert len(ranks) == 2 * 5 and np.isfinite(ranks["spearman"]).all()
    assert (ranks["spearman_lo"] <= ranks["spearman_hi"]).all()
    assert set(quartiles["method"]) == {"std-cp", "speed", "knn", "loglinear", "leaky-loglinear", "conditional"}


def test_too_short_a_sequence_is_refused_by_name(sequences):
    v = sequences["tum_fr1_xyz"]
    short = {"tiny": Video("tiny", v.frames[:20], v.poses[:20])}
    with pytest.raises(ValueError, match="tiny"):
        real_regions(short, horizons=(10,))


# --- the reproduce stage -------------------------------------------------------------------------

def test_the_stage_skips_with_a_note_and_removes_a_stale_table_where_the_folder_is_missing(tmp_path):
    from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV
    from egocp.study.run.stages.real import real_rank_stage

    results = tmp_path / "results"
    results.mkdir()
    (results / RANKS_CSV).write_text("stale\n")
    out = real_rank_stage(results, tmp_path / "no-such-folder")
    assert "not found" in out["skipped"] and str(tmp_path / "no-such-folder") in out["skipped"]
    assert not (results / RANKS_CSV).exists() and not (results / QUARTILES_CSV).exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no real ground-truth trajectory" in real_rank_stage(results, empty)["skipped"]
    assert "no real-data folder" in real_rank_stage(results, None)["skipped"]


def test_the_stage_writes_both_tables_from_the_shared_folder(real_data, tmp_path):
    from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV
    from egocp.study.run.stages.real import real_rank_stage

    folder = tmp_path / "real"
    folder.mkdir()
    shutil.copy(real_data / "tum_fr1_xyz_groundtruth.txt", folder)         # one short sequence: a fast test
    out = real_rank_stage(tmp_path, folder, dataset=None, horizons=(10,), n_resamples=200)
    assert out["sequences"] == ["tum_fr1_xyz"] and "no P01" in out["note"]
    ranks = pd.read_csv(tmp_path / RANKS_CSV)
    assert set(ranks["split"]) == {"real:tum_fr1_xyz/trained-first-quarter"} and len(ranks) == out["rows"] == 5
    assert list(ranks.columns) == SIGMA_RANK_COLUMNS + RANK_EXTRA_COLUMNS
    assert list(pd.read_csv(tmp_path / QUARTILES_CSV).columns) == QUARTILE_COLUMNS


# --- the page text -------------------------------------------------------------------------------

def test_the_page_text_names_the_best_sigma_from_paired_intervals():
    from egocp.study.pages.real_data import leader_sentence, real_rank_markdown

    ranks, quartiles = real_rank_tables(_regions(), n_resamples=200)
    text = real_rank_markdown(ranks, quartiles)
    assert "| sequence | training | method | k = 10 |" in text
    assert "- toy, trained-first-quarter: k = 10: best loglinear" in text and "above speed, knn" in text
    assert "loglinear, ranks above" in text and "top quartile of loglinear's sigma" in text
    # where the paired interval reaches 0 the words say so
    tie = ranks.copy()
    tie.loc[tie["method"] == "knn", ["vs_leader_lo", "vs_leader_hi"]] = (-0.1, 0.05)
    assert "tied with knn" in leader_sentence(tie) and "above speed" in leader_sentence(tie)
    with pytest.raises(ValueError, match="missing"):
        real_rank_markdown(ranks.drop(columns=["leader"]))


def test_the_page_section_reads_the_run_or_says_why_there_is_no_row(tmp_path):
    import json

    from egocp.study.pages.real_data import real_rank_section
    from egocp.study.real_sigma import QUARTILES_CSV, RANKS_CSV

    (tmp_path / "run.json").write_text(json.dumps({"real_ranks": {"skipped": "real-data folder /x not found"}}))
    assert real_rank_section(tmp_path) == f"No real-data rank table in {tmp_path}: real-data folder /x not found."
    ranks, quartiles = real_rank_tables(_regions(), n_resamples=200)
    ranks.to_csv(tmp_path / RANKS_CSV, index=False)
    quartiles.to_csv(tmp_path / QUARTILES_CSV, index=False)
    assert "best loglinear" in real_rank_section(tmp_path)


def test_a_sigma_with_zeros_keeps_its_rows_flagged_without_an_interval():
    """A method whose sigma is not a normalized-CP scale (zero somewhere: conditional calibration's
    threshold function) cannot be recalibrated from sigma: its quartile rows keep their stored coverage
    and say so, where the run used to lose the whole real-data table."""
    from egocp.study.quartiles import NOT_RESAMPLED, sigma_quartile_table

    rng = np.random.default_rng(0)
    rows = []
    for role, n in (("calibration", 200), ("test", 200)):
        s = rng.gamma(2.0, size=n)
        for method, sigma in (("std-cp", np.full(n, np.nan)), ("speed", 0.5 + rng.random(n)),
                              ("conditional", np.where(np.arange(n) % 50 == 0, 0.0, 1.0 + rng.random(n)))):
            rows.append(pd.DataFrame({"split": "s", "predictor": "const-vel", "k": 10, "score": "geodesic",
                                      "video": "v", "anchor": np.arange(n), "role": role, "method": method,
                                      "sigma": sigma, "score_value": s, "covered": s <= np.quantile(s, 0.9)}))
    table = sigma_quartile_table(pd.concat(rows, ignore_index=True), n_resamples=20)
    cond = table[table.stratifier == "conditional"]
    assert len(cond) == 5 and (cond.block_source == NOT_RESAMPLED).all() and cond.coverage_lo.isna().all()
    assert cond.coverage.notna().all()
    speed = table[table.stratifier == "speed"]
    assert len(speed) == 10 and speed.coverage_lo.notna().all()       # itself and std-cp on its quartiles
