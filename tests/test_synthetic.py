"""The synthetic egocentric kitchens: layout, determinism, gaps, rendering, motion groups."""

import json

import cv2
import numpy as np
import pytest

from egocp.data import load_epic_fields, read_epic_video
from egocp.data.synthetic import (
    HIGH_GROUP,
    METADATA_NAME,
    STYLES,
    RenderSettings,
    default_kitchen,
    exposure_gain,
    look_rotation,
    make_synthetic,
    read_metadata,
    registration_gaps,
    simulate_video,
)
from egocp.geometry import geodesic_score, rotation_angle
from egocp.predictors import get_predictor

from helpers import static_view


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    make_synthetic(root, participants=["P01", "P02"], frames=1500, seed=0, render=False, progress=False)
    return root


def sharpness(rgb):
    return cv2.Laplacian(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), cv2.CV_64F).var()


def test_loads_through_the_epic_fields_reader_with_its_gaps(small):
    data = load_epic_fields(small)
    meta = read_metadata(small)
    assert list(data) == ["P01", "P02"]
    for pid, part in data.items():
        ids = [v.id for v in part.videos]
        assert ids == sorted(ids) and 3 <= len(ids) <= 5
        info = meta["participants"][pid]
        total = sum(info["videos"][v]["n_frames"] for v in ids)
        assert total == 1500
        missing = 0
        for v in part.videos:
            vmeta = info["videos"][v.id]
            full = np.arange(1, vmeta["n_frames"] + 1)
            np.testing.assert_array_equal(np.setdiff1d(full, v.frames), vmeta["gap_frames"])
            assert len(v) == vmeta["n_registered"]
            missing += len(vmeta["gap_frames"])
        assert 0.005 <= missing / total <= 0.06


def test_gaps_include_multi_frame_holes(small):
    meta = read_metadata(small)
    gaps = np.concatenate([np.asarray(v["gap_frames"]) for p in meta["participants"].values()
                           for v in p["videos"].values()])
    runs = np.split(gaps, np.flatnonzero(np.diff(gaps) != 1) + 1)
    lengths = [len(r) for r in runs if len(r)]
    assert max(lengths) >= 2 and min(lengths) == 1


def test_metadata_records_version_seed_units_and_parameters(small):
    meta = json.loads((small / METADATA_NAME).read_text())
    assert meta["generator_version"] and meta["seed"] == 0
    assert meta["score_unit_mm"] == 0.5 and "0.5 mm" in meta["units"]["length"] and meta["fps"] == 30
    assert meta["participants"]["P01"]["group"] == "High" and meta["participants"]["P02"]["group"] == "Low"
    assert meta["participants"]["P01"]["style"]["walk_speed"] == STYLES["P01"].walk_speed
    assert meta["scene"]["boxes"] and meta["camera"]["model"] == "OPENCV"
    # poses are in scene units: the centres of the first video lie inside the 4 m x 3.2 m room
    v = read_epic_video(small / "P01_01.json")
    assert 0 < v.poses.c[:, 0].max() * meta["score_unit_mm"] < 4000 < v.poses.c[:, 0].max() * 2 * meta["score_unit_mm"] + 4000
    assert v.poses.c[:, 2].min() * meta["score_unit_mm"] > 1400


def test_deterministic_from_the_seed(small, tmp_path):
    make_synthetic(tmp_path / "a", participants=["P02"], frames=1500, seed=0, render=False, progress=False)
    make_synthetic(tmp_path / "b", participants=["P02"], frames=1500, seed=1, render=False, progress=False)
    assert (tmp_path / "a" / "P02_01.json").read_bytes() == (small / "P02_01.json").read_bytes()
    a = read_epic_video(tmp_path / "a" / "P02_01.json")
    b = read_epic_video(tmp_path / "b" / "P02_01.json")
    assert len(a) != len(b) or not np.allclose(a.poses.c, b.poses.c)


def test_frames_render_on_demand_identically_with_metric_depth(small):
    video = load_epic_fields(small, participants="P01")["P01"].videos[0]
    f = int(video.frames[50])
    img = video.image(f)
    assert img.shape == (128, 228, 3) and img.dtype == np.uint8
    np.testing.assert_array_equal(img, video.image(f))
    depth = video.images.depth(video.id, f)
    assert depth.shape == (128, 228) and np.isfinite(depth).all()
    assert 50 < depth.min() and depth.max() < np.linalg.norm([4000, 3200, 2600])


def test_written_frames_match_the_on_demand_render(tmp_path):
    make_synthetic(tmp_path, participants=["P03"], frames=300, seed=2, render=True, progress=False)
    video = load_epic_fields(tmp_path)["P03"].videos[0]
    folder = tmp_path / "P03" / "rgb_frames" / video.id
    assert len(list(folder.glob("frame_*.jpg"))) == len(video)
    f = int(video.frames[len(video) // 2])
    from_disk = video.image(f)
    rendered = video.images.render(f)[0]
    # identical up to the JPEG encoding: re-encoding the on-demand render reproduces the file
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rendered, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    np.testing.assert_array_equal(from_disk, cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))


def test_visual_difficulty_varies_without_motion():
    # a still camera facing a blank wall against one facing the labelled jars
    r, R, c = static_view("blank_wall")
    blank = sharpness(r.render(R, c, 0, 1)[0])
    r, R, c = static_view("west_counter")
    busy = sharpness(r.render(R, c, 0, 1)[0])
    assert busy > 10 * blank


def test_motion_blur_follows_the_camera_motion():
    r, R, c = static_view("west_counter", blur=True)
    turned = look_rotation(np.array([np.pi + 0.15]), np.array([-0.3]), np.zeros(1))[0]
    sharp = sharpness(r.render(R, c, 0, 1, R_prev=R, c_prev=c)[0])
    blurred = sharpness(r.render(R, c, 0, 1, R_prev=turned, c_prev=c)[0])
    assert blurred < 0.5 * sharp


def test_exposure_flickers_deterministically():
    g = exposure_gain(np.arange(3000), 0, 101, RenderSettings())
    assert g.std() > 0.05 and np.abs(np.diff(g)).max() > 0.02
    np.testing.assert_array_equal(g, exposure_gain(np.arange(3000), 0, 101, RenderSettings()))


def test_head_motion_has_fast_turns_and_tremor():
    sim = simulate_video(STYLES["P07"], default_kitchen(), 6000, np.random.default_rng(0))
    speed = np.degrees(rotation_angle(sim["R"][1:], sim["R"][:-1], check=False)) * 30
    assert 200 < speed.max() < 450  # saccade-like head turns
    assert np.percentile(speed, 10) > 0  # tremor: never perfectly still
    assert 0.1 < sim["walking"].mean() < 0.6


def test_registration_gaps_rate_and_first_frame_kept(rng):
    gaps = registration_gaps(10000, np.abs(rng.normal(size=10000)), 0.03, rng)
    assert 0.03 <= len(gaps) / 10000 <= 0.035 and 0 not in gaps


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown id"):
        make_synthetic(tmp_path, participants=["P13"], render=False)
    with pytest.raises(ValueError, match="frames"):
        make_synthetic(tmp_path, frames=10, render=False)


def first_half_median_score(participant):
    cv = get_predictor("const-vel")
    s = np.concatenate([geodesic_score(p.true, p.pred) for p in (cv.predict(v, 10) for v in participant.videos)])
    return float(np.median(s[: len(s) // 2]))


@pytest.mark.slow
def test_motion_groups_match_the_paper(tmp_path):
    # at the full profile's length: the paper's groups, its three hardest participants in its
    # order, and medians on its scale (High 70.9-141.1, Low 8.0-34.5 in its units)
    from egocp.study import world
    from egocp.study.protocol import motion_groups

    make_synthetic(tmp_path, frames=20000, render=False, progress=False)
    data = load_epic_fields(tmp_path)
    medians = {pid: first_half_median_score(part) for pid, part in data.items()}
    for pid, m in medians.items():
        if pid in HIGH_GROUP:
            assert 60 <= m <= 160, (pid, m)
        else:
            assert 8 <= m <= 40, (pid, m)
    checks = world.ordering_checks(motion_groups(data))
    assert checks.ok.all(), checks.to_string()


def test_activity_changes_within_a_recording(tmp_path):
    # P01's second half carries 25% more sway and jitter and more glances (its activity
    # shift), P02's 20% less: the score rises for one and falls for the other
    make_synthetic(tmp_path, participants=["P01", "P02"], frames=6000, seed=0, render=False, progress=False)
    data = load_epic_fields(tmp_path)
    assert rises_of(data["P01"]) > 1.02 and rises_of(data["P02"]) < 0.95


def rises_of(participant):
    cv = get_predictor("const-vel")
    rises = []
    for v in participant.videos:
        p = cv.predict(v, 10)
        s = geodesic_score(p.true, p.pred)
        half = len(s) // 2
        rises.append(np.median(s[half:]) / np.median(s[:half]))
    return float(np.median(rises))


def test_a_folder_of_another_seed_is_refused_and_left_as_it_was(tmp_path):
    root = tmp_path / "set"
    make_synthetic(root, participants=["P02"], frames=300, seed=0, render=False, progress=False)
    before = {p.name: p.read_bytes() for p in root.iterdir()}
    with pytest.raises(ValueError, match=rf"{root}: holds a synthetic set made with seed 0, not 1"):
        make_synthetic(root, participants=["P03"], frames=300, seed=1, render=False, progress=False)
    with pytest.raises(ValueError, match="image size"):
        make_synthetic(root, participants=["P03"], frames=300, seed=0, image_size=(114, 64), render=False,
                       progress=False)
    assert {p.name: p.read_bytes() for p in root.iterdir()} == before
    make_synthetic(root, participants=["P03"], frames=300, seed=0, render=False, progress=False)   # same seed: adds
    assert set(read_metadata(root)["participants"]) == {"P02", "P03"}


@pytest.mark.parametrize("size, shown", [(("0", "0"), "got 0 x 0"), (("-5", "10"), "got -5 x 10"),
                                         (("16", "128"), "got 16 x 128"), (("228", "5000"), "got 228 x 5000")])
def test_synth_refuses_a_frame_size_naming_the_size_option(tmp_path, capsys, size, shown):
    from egocp.cli import main

    root = tmp_path / "syn"
    assert main(["synth", "--root", str(root), "--size", *size, "--participants", "P02", "--frames", "200",
                 "--no-render"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [f"egocp synth: error: --size: width and height must each lie in [32, 4096] "
                                f"pixels, {shown}"]
    assert not root.exists()            # refused before anything is written
    with pytest.raises(ValueError, match=r"^image_size: expected \(width, height\)"):
        make_synthetic(root, participants=["P02"], frames=200, image_size=(228,), render=False)
    with pytest.raises(ValueError, match=r"^image_size: width and height must be whole numbers"):
        make_synthetic(root, participants=["P02"], frames=200, image_size=(228.5, 128), render=False)
