"""egocp.study.tube: the uncertainty tube of page 03 (one test video's path, each anchor's region)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from egocp.study import tube as T


def test_tube_video_takes_the_longest_path_among_videos_with_enough_anchors():
    def path(length):
        c = np.zeros((5, 3))
        c[:, 0] = np.linspace(0, length, 5)
        return c

    paths = {"a": path(1.0), "b": path(9.0), "c": path(5.0)}
    vids = np.array(["a"] * 60 + ["b"] * 10 + ["c"] * 50)
    assert T.tube_video(paths, vids) == "c"                   # b travels further but has 10 anchors
    assert T.tube_video(paths, vids, min_anchors=5) == "b"


def test_tube_regions_scale_with_sigma():
    radius, covered = T.tube_regions(np.arange(1.0, 101.0), np.ones(100), [10.0, 500.0], [1.0, 2.0], 0.1)
    assert radius[1] == pytest.approx(2 * radius[0]) and list(covered) == [True, False]


def _anchors():
    return pd.DataFrame({"participant": "P07", "video": ["v1"] * 3 + ["v2"] * 2, "predictor": "const-vel",
                         "k": 10, "anchor": [2, 0, 1, 0, 1], "true_cx": [2.0, 0.0, 1.0, 5.0, 6.0],
                         "true_cy": 0.0, "true_cz": 0.0, "pred_cx": 9.0, "pred_cy": 0.0, "pred_cz": 0.0})


def test_video_paths_read_the_spine_in_time_order():
    paths = T.video_paths(_anchors(), "P07")
    assert list(paths) == ["v1", "v2"] and paths["v1"][:, 0].tolist() == [0.0, 1.0, 2.0]
    assert T.video_paths(_anchors(), "P08") == {}
