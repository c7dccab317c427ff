"""egocp.study.dataset: what the data are (label, unit, groups, lengths, kitchen, the first videos' paths)."""

from __future__ import annotations

import numpy as np

from egocp.data import Participant, Video
from egocp.data.synthetic import HIGH_GROUP, default_kitchen
from egocp.geometry import Poses, so3_exp
from egocp.study.dataset import data_description, first_video_paths, world_facts


def _video(vid, n, step_mm=10.0, first=1):
    frames = np.arange(first, first + n)
    c = np.column_stack([frames * step_mm, 2.0 * frames * step_mm, np.zeros(n)])
    return Video(vid, frames, Poses(so3_exp(np.zeros((n, 3))), c))


def _dataset():
    return {pid: Participant(pid, [_video(f"{pid}_01", 30 * (i + 1)), _video(f"{pid}_02", 10)])
            for i, pid in enumerate(("P01", "P02", "P03"))}


def test_the_data_are_named_with_their_unit():
    assert data_description({"score_unit_mm": 0.5}, "/d") == (
        "the synthetic egocentric kitchens (not EPIC-Fields)", 0.5, "scene units of 0.5 mm")
    assert data_description({}, "/d")[1:] == (1.0, "scene units of 1 mm")       # before generator 2.0
    assert data_description(None, "/d") == ("EPIC-Fields data from /d", None, "COLMAP units")


def test_world_facts_from_the_metadata_or_the_papers_groups():
    groups, lengths, kitchen = world_facts(None, ["P01", "P02"])
    assert groups == {p: "High" if p in HIGH_GROUP else "Low" for p in ("P01", "P02")}
    assert lengths is None and kitchen is None
    meta = {"participants": {"P01": {"group": "Low", "videos": {"P01_01": {"n_frames": 40}}}},
            "scene": default_kitchen().to_json()}
    groups, lengths, kitchen = world_facts(meta, ["P01"])
    assert groups == {"P01": "Low"} and lengths == {"P01_01": 40}
    assert kitchen.to_json() == meta["scene"]


def test_first_video_paths_are_scaled_centres_of_the_first_video():
    paths = first_video_paths(_dataset(), length_scale=1e-3)
    assert set(paths.video) == {"P01_01", "P02_01", "P03_01"}
    p1 = paths[paths.participant == "P01"]
    assert len(p1) == 30
    np.testing.assert_allclose(p1.x, np.arange(1, 31) * 0.01)        # 10 mm a frame, in metres
    np.testing.assert_allclose(p1.y, 2 * p1.x)
