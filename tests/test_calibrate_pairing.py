"""One-to-one pairing as evo pairs (each ground-truth pose used once), and what ``associate`` refuses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egocp.cli import main
from egocp.data import Trajectory, associate, read_tum
from egocp.geometry import Poses
from egocp.pairing import match_poses

from helpers import TUM_FR2_EST, TUM_FR2_GT, need


def _traj(times) -> Trajectory:
    n = len(times)
    return Trajectory(np.asarray(times, dtype=float), Poses(np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3))))


def test_one_to_one_uses_each_partner_once_and_keeps_the_nearest():
    # three estimate times near one ground-truth time: only the nearest (0.001) keeps it
    ia, ib = associate([0.003, 0.001, 0.002, 1.0], [0.0, 1.0], max_diff=0.01, one_to_one=True)
    assert ia.tolist() == [1, 3] and ib.tolist() == [0, 1]
    # the many-to-one rule (evo's matching_time_indices) reuses the ground-truth pose
    assert associate([0.003, 0.001, 0.002, 1.0], [0.0, 1.0], max_diff=0.01)[1].tolist() == [0, 0, 0, 1]


def test_one_to_one_gives_the_same_pairs_whichever_side_is_longer(rng):
    a = np.sort(rng.uniform(0, 10, 300))
    b = np.sort(rng.uniform(0, 10, 40))
    ia, ib = associate(a, b, 0.05, one_to_one=True)
    jb, ja = associate(b, a, 0.05, one_to_one=True)
    assert sorted(zip(ia.tolist(), ib.tolist())) == sorted(zip(ja.tolist(), jb.tolist()))
    assert len(set(ib.tolist())) == len(ib) and len(set(ia.tolist())) == len(ia)


@pytest.mark.parametrize("max_diff", [-1, -1e-9, float("nan"), "x"])
def test_associate_refuses_a_negative_or_nan_tolerance(max_diff):
    with pytest.raises(ValueError, match="max_diff"):
        associate([0.0, 1.0], [0.0, 1.0], max_diff)


@pytest.mark.parametrize("side", ["times_a", "times_b"])
def test_associate_refuses_nan_timestamps_with_their_count(side):
    good, bad = [0.0, 1.0, 2.0, 3.0], [0.0, float("nan"), 2.0, float("nan")]
    args = (bad, good) if side == "times_a" else (good, bad)
    with pytest.raises(ValueError, match=rf"{side}: 2 of 4 timestamps are not finite \(first at index 1"):
        associate(*args, 0.02)


def test_match_poses_counts_estimate_poses_that_compete_for_one_ground_truth_pose():
    est, gt = _traj(np.arange(100) / 1000), _traj([0.0, 0.05, 0.099])
    m = match_poses(est, gt, max_diff=0.0105, name="--cal-est est.txt")
    assert len(m.est_index) == 3 and m.n_in_range == 11 + 21 + 11 and m.n_competing == 40
    # a denser estimate over the ground truth's own time extent competes as its rate implies: no note
    assert not m.looks_swapped() and m.note("--cal-est est.txt") is None
    # the same estimate running on 2 s past a ground truth that ends at 0.099 s: the files look swapped
    longer = _traj(np.concatenate([np.arange(100) / 1000, 0.2 + np.arange(2000) / 1000]))
    m = match_poses(longer, gt, max_diff=0.0105, name="--cal-est est.txt")
    note = m.note("--cal-est est.txt")
    assert "--cal-est est.txt" in note and "40 estimate poses" in note and "3 pairs" in note
    assert "swapped" in note


def test_a_dense_ground_truth_with_a_few_competing_poses_is_not_warned_of():
    est = _traj(np.arange(200) / 30.0)
    gt = _traj(np.arange(700) / 100.0)
    m = match_poses(est, gt, max_diff=0.02)
    assert m.n_competing == 0 and m.note() is None


def test_swapped_fr2_desk_files_pair_as_evo_and_warn_with_the_counts(tmp_path, capsys):
    """The probe: ``--cal-est GT --cal-gt ORB`` paired 20573 frames from 2893 poses; evo pairs 2174 either way."""
    gt, est = str(need(TUM_FR2_GT)), str(need(TUM_FR2_EST))
    runs = {}
    for name, (e, g) in {"right": (est, gt), "swapped": (gt, est)}.items():
        out = tmp_path / f"{name}.json"
        assert main(["calibrate", "--cal-est", e, "--cal-gt", g, "--max-diff", "0.01", "--align", "sim3",
                     "--json", str(out)]) == 0
        runs[name] = (json.loads(out.read_text()), capsys.readouterr())
    (right, cap_r), (swapped, cap_s) = runs["right"], runs["swapped"]
    assert right["n_pairs"] == swapped["n_pairs"] == 2174           # evo_ape's pairs, both ways
    assert "swapped" not in cap_r.err
    warning = [w for w in swapped["warnings"] if "swapped" in w]
    assert len(warning) == 1 and "20957 poses" in warning[0] and "2893 ground-truth poses" in warning[0]
    assert "swapped" in cap_s.err
    assert swapped["pairing"]["n_competing"]["cal"] == 12341 - 2174 and right["pairing"]["n_competing"]["cal"] == 0


def test_pairing_one_to_one_on_real_fr2_desk_equals_evo_at_its_tolerance():
    gt, est = read_tum(need(TUM_FR2_GT)), read_tum(need(TUM_FR2_EST))
    ia, ib = associate(est.timestamps, gt.timestamps, 0.01, one_to_one=True)
    assert len(ia) == 2174 and np.all(np.abs(est.timestamps[ia] - gt.timestamps[ib]) <= 0.01)
    # evo's own rule (each estimate pose its nearest ground-truth pose) gives the same pairs there
    ea, eb = associate(est.timestamps, gt.timestamps, 0.01)
    np.testing.assert_array_equal(ia, ea)
    np.testing.assert_array_equal(ib, eb)


def test_no_overlap_in_time_names_both_ranges_and_the_unit_options():
    est, gt = _traj(np.arange(10) * 1e9 + 1.3e18), _traj(np.arange(10) + 1.3e9)
    with pytest.raises(ValueError, match="--gt-time-unit"):
        match_poses(est, gt, 0.02, name="--cal-est e.txt")
