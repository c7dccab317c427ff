"""The synthetic world against real video: head motion, the paper's participant ordering,
activities, and where the visual predictors fall back (egocp.study.world)."""

import json

import numpy as np
import pandas as pd
import pytest

from egocp.study import world
from egocp.data import load_epic_fields, make_synthetic
from egocp.data.motion_stats import motion_statistics
from egocp.study.dataset import frame_angular_speed
from egocp.data.synthetic import (
    ACTIVITIES,
    GENERATOR_VERSION,
    METADATA_NAME,
    SCORE_UNIT_MM,
    STYLES,
    activity_labels,
    check_existing_set,
    default_kitchen,
    read_metadata,
    remove_stale_set,
    simulate_video,
)
from egocp.data.synthetic.motion import GLANCE, WALK
from egocp.study.protocol import motion_groups
from egocp.predictors import FALLBACK_CAUSES, get_predictor

from helpers import REAL


@pytest.fixture(scope="module")
def poses_only(tmp_path_factory):
    """All twelve participants at the default profile's length, poses only (a few seconds)."""
    root = tmp_path_factory.mktemp("world")
    make_synthetic(root, frames=3000, seed=0, render=False, progress=False)
    return root, load_epic_fields(root), read_metadata(root)


def test_every_participant_moves_within_the_real_head_motion_targets(poses_only):
    _, data, meta = poses_only
    groups = {p: i["group"] for p, i in meta["participants"].items()}
    checks = world.motion_checks(world.participant_motion(data, groups, length_unit_mm=meta["score_unit_mm"]))
    assert len(checks) == 6 * 3 + 6 * 2
    assert checks.ok.all(), checks.loc[~checks.ok].to_string()


def test_every_participant_turns_like_the_real_head_worn_reference(poses_only):
    _, data, meta = poses_only
    groups = {p: i["group"] for p, i in meta["participants"].items()}
    motion = world.participant_motion(data, groups, length_unit_mm=meta["score_unit_mm"])
    checks = world.head_worn_checks(motion)
    assert len(checks) == 12 and checks.ok.all(), checks.loc[~checks.ok].to_string()
    # with margin inside [0.5x, 2x], so that another seed or length passes too
    assert motion.angular_p90.between(0.7 * world.HEAD_WORN_P90_DEG_S, 1.7 * world.HEAD_WORN_P90_DEG_S).all()
    assert set(checks.check) <= set(world.world_checks(motion).check)
    slow = motion.assign(angular_p90=motion.angular_p90 * 3)
    assert not world.head_worn_checks(slow).ok.any()


def test_the_head_worn_reference_is_measured_on_its_file():
    path = REAL / world.HEAD_WORN_REFERENCE
    if not path.is_file():
        pytest.skip(f"real head-worn trajectory not found under {REAL}")
    (label, video), = world.real_trajectories(REAL, files=[world.HEAD_WORN_REFERENCE]).items()
    assert label == world.REAL_TRAJECTORIES[world.HEAD_WORN_REFERENCE][0]
    p90 = motion_statistics(video, horizons=(), length_unit_mm=1000.0)["angular_p90"]
    assert p90 == pytest.approx(world.HEAD_WORN_P90_DEG_S, abs=0.05)


def test_rho_ranks_the_displacement_against_the_const_vel_score():
    from egocp.data import Video
    from egocp.geometry import Poses

    rng = np.random.default_rng(0)
    n = 400
    # a walk whose step length changes slowly: a long step now, a large const-vel miss later
    step = 1.0 + 0.5 * np.sin(np.arange(n) / 15.0)
    c = np.cumsum(np.column_stack([step * rng.uniform(0.5, 1.5, n), np.zeros(n), np.zeros(n)]), axis=0)
    video = Video("v", np.arange(1, n + 1), Poses(np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), c))
    s = motion_statistics(video, horizons=(10,), length_unit_mm=1.0)
    assert 0.0 < s["rho_displacement_score_10"] <= 1.0
    still = Video("still", np.arange(1, n + 1), Poses(np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3))))
    assert np.isnan(motion_statistics(still, horizons=(10,))["rho_displacement_score_10"])


def test_participants_are_ordered_as_in_the_paper(poses_only):
    _, data, meta = poses_only
    rule = motion_groups(data, k=10, threshold=50.0)
    med = rule.set_index("participant").median_calibration_score
    assert med.idxmax() == "P06"
    assert list(med.sort_values(ascending=False).index[:3]) == ["P06", "P08", "P07"]
    high = med[list(world.PAPER_HIGH)]
    low = med.drop(list(world.PAPER_HIGH))
    assert high.min() >= 2 * low.max() and high.min() > 50 > low.max()
    assert world.ordering_checks(rule).ok.all()
    assert meta["score_unit_mm"] == SCORE_UNIT_MM and meta["generator_version"] == GENERATOR_VERSION


@pytest.mark.parametrize("seed", [1, 2])
def test_the_ordering_does_not_hang_on_one_seed(tmp_path, seed):
    make_synthetic(tmp_path, frames=3000, seed=seed, render=False, progress=False)
    assert world.ordering_checks(motion_groups(load_epic_fields(tmp_path))).ok.all()


def test_fast_glances_are_brief_events():
    sim = simulate_video(STYLES["P07"], default_kitchen(), 20000, np.random.default_rng(3),
                         second_style=STYLES["P07"].second())
    speed = np.degrees(np.r_[0.0, sim["angular_speed"][1:]]) * 30
    glance = sim["activity"] == GLANCE
    assert 0.003 < glance.mean() < 0.08
    assert np.median(speed[glance]) > 3 * np.median(speed[~glance])
    assert (speed > 150).mean() < 0.05


def test_every_frame_has_an_activity_label_and_activities_move_differently(poses_only):
    root, data, meta = poses_only
    labels, speeds = [], []
    for part in data.values():
        for v in part.videos:
            lab = activity_labels(meta, v.id, v.frames)
            assert lab.shape == v.frames.shape
            labels.append(lab)
            speeds.append(frame_angular_speed(v))
    lab, w = np.concatenate(labels), np.concatenate(speeds)
    known = {a.name for a in ACTIVITIES.values()} | {WALK, GLANCE}
    assert set(lab) <= known and {"chopping", "stirring", WALK} <= set(lab)
    by = pd.Series(w).groupby(lab).median()
    assert by[GLANCE] > by[WALK] > by["chopping"]
    assert by["fridge"] > by["chopping"]
    with pytest.raises(ValueError, match="frames"):
        activity_labels(meta, data["P01"].videos[0].id, [0])


def test_a_set_of_an_older_generator_is_refused_and_replaced_only_where_asked(tmp_path):
    make_synthetic(tmp_path, participants=["P02"], frames=300, render=False, progress=False)
    meta_path = tmp_path / METADATA_NAME
    meta = read_metadata(tmp_path)
    meta["generator_version"] = "1.0"
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="generator version 1.0"):
        check_existing_set(tmp_path, 0)
    with pytest.raises(ValueError, match="generator version"):
        make_synthetic(tmp_path, participants=["P03"], frames=300, render=False, progress=False)
    assert remove_stale_set(tmp_path) is True
    assert not meta_path.exists() and not list(tmp_path.glob("P02_*.json"))
    assert remove_stale_set(tmp_path) is False


def test_real_trajectories_and_the_synthetic_world_in_one_table(poses_only):
    real = world.real_trajectories(REAL)
    if not real:
        pytest.skip(f"real trajectories not found under {REAL}")
    stats = {name: motion_statistics(v, length_unit_mm=1000.0) for name, v in real.items()}
    handheld = [s for n, s in stats.items() if n.startswith("TUM")]
    # the Low participants move like handheld sequences, the High ones faster
    _, data, meta = poses_only
    groups = {p: i["group"] for p, i in meta["participants"].items()}
    m = world.participant_motion(data, groups, length_unit_mm=meta["score_unit_mm"])
    low, high = m[m.group == "Low"], m[m.group == "High"]
    assert all(low.angular_median.max() < s["angular_median"] + 5 for s in handheld)
    assert high.angular_median.min() > min(s["angular_median"] for s in handheld)
    table = world.head_motion_table(world.motion_comparison(data, groups, real, meta["score_unit_mm"]))
    assert list(table.group).count("real") == len(real) and len(table) == 12 + len(real)
    assert table.rho_displacement_score_10.notna().all()


def test_the_paper_table_of_head_motion(tmp_path, poses_only):
    from egocp.study.report.world_latex import world_motion_latex

    _, data, meta = poses_only
    groups = {p: i["group"] for p, i in meta["participants"].items()}
    table = world.head_motion_table(world.motion_comparison(dict(list(data.items())[:2]), groups,
                                                            length_unit_mm=meta["score_unit_mm"]))
    tex = world_motion_latex(table, tmp_path / "t.tex", "Quest", world.HEAD_WORN_P90_DEG_S).read_text()
    assert "tab:world-motion" in tex and "P01" in tex and r"\rho_{10}" in tex and "22.9-91.4" in tex
    note = world_motion_latex(None, tmp_path / "n.tex", "Quest", 45.7).read_text()
    assert "not computed" in note


@pytest.mark.slow
def test_sift_falls_back_rarely_and_is_accurate_on_small_renders(tmp_path):
    make_synthetic(tmp_path, participants=["P02", "P10"], frames=600, render=False, progress=False)
    data = load_epic_fields(tmp_path)
    sift = get_predictor("sift", anchor_stride=10)
    preds = {(v.id, k): p for part in data.values() for v in part.videos
             for k, p in sift.predict_many(v, (10, 30)).items()}
    acc = world.predictor_accuracy({"sift": preds}).set_index("k")
    assert acc.loc[10, "anchors"] > 80
    assert acc.loc[10, "fallback"] <= world.FALLBACK_TARGETS["sift"][10]
    assert acc.loc[30, "fallback"] <= world.FALLBACK_TARGETS["sift"][30]
    assert acc.loc[10, "rot_median_deg"] <= world.ROTATION_TARGET_DEG[10]
    checks = world.predictor_checks(acc.reset_index())
    assert checks.ok.all(), checks.to_string()
    causes = {c for p in preds.values() for c in p.fallback_cause[p.fallback]}
    assert causes <= set(FALLBACK_CAUSES)


def test_predictor_checks_flag_a_predictor_that_falls_back_too_often():
    acc = pd.DataFrame([
        {"predictor": "lightglue", "backend": "lightglue-disk", "k": 10, "anchors": 100, "fallback": 0.25,
         "rot_median_deg": 0.4, "centre_median": 5.0, "rot_median_all_deg": 2.0},
        {"predictor": "monodepth2", "backend": "x", "k": 10, "anchors": 100, "fallback": 0.3,
         "rot_median_deg": 1.5, "centre_median": 5.0, "rot_median_all_deg": 2.0},
    ])
    c = world.predictor_checks(acc).set_index(["check", "subject"]).ok
    assert not c[("fallbacks: fraction of anchors", "lightglue k=10")]
    assert not c[("fallbacks: MonoDepth2 no more than LightGlue", "monodepth2 k=10")]
    assert c[("accuracy: median rotation error without fallback [deg]", "lightglue k=10")]
    assert not c[("accuracy: median rotation error without fallback [deg]", "monodepth2 k=10")]
    summary = world.checks_summary(world.predictor_checks(acc))
    assert summary["n_failed"] == 3 and summary["n_checks"] == 4
