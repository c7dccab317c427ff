"""TUM and KITTI trajectory files and timestamp association (``egocp.data.trajectories``)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from egocp.data import Trajectory, associate, read_kitti, read_tum, write_kitti, write_tum
from egocp.geometry import Poses

from helpers import KITTI_GT, TUM_EST, TUM_GT, need


def _random_trajectory(n: int = 50, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=seed).as_matrix()
    c = rng.normal(scale=5.0, size=(n, 3))
    t = np.sort(rng.uniform(1.3e9, 1.3e9 + 100.0, size=n))
    return Trajectory(t, Poses(R, c))


def _assert_same_poses(a: Poses, b: Poses, atol: float = 1e-12) -> None:
    assert len(a) == len(b)
    np.testing.assert_allclose(a.R, b.R, rtol=0, atol=atol)
    np.testing.assert_allclose(a.c, b.c, rtol=0, atol=atol)


# --- round trips ------------------------------------------------------------------------


def test_tum_round_trip_keeps_poses_and_exact_timestamps(tmp_path):
    traj = _random_trajectory()
    path = tmp_path / "traj.txt"
    write_tum(path, traj)
    back = read_tum(path)
    np.testing.assert_array_equal(back.timestamps, traj.timestamps)
    _assert_same_poses(back.poses, traj.poses)


def test_kitti_round_trip_keeps_poses_and_gives_frame_indices(tmp_path):
    traj = _random_trajectory(seed=1)
    path = tmp_path / "poses.txt"
    write_kitti(path, traj)
    back = read_kitti(path)
    _assert_same_poses(back.poses, traj.poses)
    np.testing.assert_array_equal(back.timestamps, np.arange(len(traj)))


def test_kitti_reader_takes_given_timestamps(tmp_path):
    traj = _random_trajectory(n=5, seed=2)
    path = tmp_path / "poses.txt"
    write_kitti(path, traj)
    np.testing.assert_array_equal(read_kitti(path, timestamps=traj.timestamps).timestamps,
                                  traj.timestamps)


# --- conventions ------------------------------------------------------------------------


def test_tum_columns_are_timestamp_centre_then_quaternion_xyzw(tmp_path):
    rot = Rotation.from_rotvec([0.3, -1.1, 0.7])
    qx, qy, qz, qw = rot.as_quat().tolist()  # scipy is scalar-last
    path = tmp_path / "one.txt"
    path.write_text(f"1305031098.6659 1.5 -2.25 3.125 {qx!r} {qy!r} {qz!r} {qw!r}\n")
    traj = read_tum(path)
    assert traj.timestamps.tolist() == [1305031098.6659]
    np.testing.assert_allclose(traj.poses.R[0], rot.as_matrix(), atol=1e-12)
    np.testing.assert_array_equal(traj.poses.c[0], [1.5, -2.25, 3.125])  # camera centre


def test_write_tum_puts_the_quaternion_last_in_xyzw_order(tmp_path):
    rot = Rotation.from_rotvec([[0.2, 0.4, -0.9]])
    traj = Trajectory([7.5], Poses(rot.as_matrix(), [[4.0, 5.0, 6.0]]))
    path = tmp_path / "one.txt"
    write_tum(path, traj)
    row = np.array(path.read_text().split(), dtype=float)
    assert row.shape == (8,)
    assert row[0] == 7.5
    np.testing.assert_array_equal(row[1:4], [4.0, 5.0, 6.0])
    q = rot.as_quat()[0]
    assert abs(abs(np.dot(row[4:], q)) - 1.0) < 1e-12  # same rotation, either sign


def test_kitti_rows_are_row_major_3x4_camera_to_world(tmp_path):
    R = Rotation.from_rotvec([0.1, 0.2, -0.3]).as_matrix()
    t = np.array([10.0, -20.0, 30.0])
    T = np.concatenate([R, t[:, None]], axis=1)
    path = tmp_path / "one.txt"
    path.write_text(" ".join(repr(v) for v in T.ravel().tolist()) + "\n")
    traj = read_kitti(path)
    np.testing.assert_allclose(traj.poses.R[0], R, atol=1e-12)
    np.testing.assert_array_equal(traj.poses.c[0], t)


def test_comments_and_blank_lines_are_skipped(tmp_path):
    path = tmp_path / "c.txt"
    path.write_text("# timestamp tx ty tz qx qy qz qw\n\n"
                    "1.0 0 0 0 0 0 0 1\n"
                    "   \n# another comment\n"
                    "2.0 1 1 1 0 0 0 1\n\n")
    traj = read_tum(path)
    assert traj.timestamps.tolist() == [1.0, 2.0]
    np.testing.assert_array_equal(traj.poses.c, [[0, 0, 0], [1, 1, 1]])


def test_duplicate_timestamps_are_kept_not_merged(tmp_path):
    path = tmp_path / "dup.txt"
    path.write_text("1.0 0 0 0 0 0 0 1\n1.0 5 5 5 0 0 0 1\n2.0 1 1 1 0 0 0 1\n")
    traj = read_tum(path)
    assert traj.timestamps.tolist() == [1.0, 1.0, 2.0]
    np.testing.assert_array_equal(traj.poses.c[:2], [[0, 0, 0], [5, 5, 5]])


def test_quaternion_slightly_off_unit_norm_is_normalised(tmp_path):
    q = Rotation.from_rotvec([0.5, 0.1, -0.2]).as_quat() * (1 + 5e-4)
    path = tmp_path / "q.txt"
    path.write_text("0.0 1 2 3 " + " ".join(repr(v) for v in q.tolist()) + "\n")
    R = read_tum(path).poses.R[0]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), atol=1e-12)


# --- malformed lines --------------------------------------------------------------------

#: format -> (reader, the lines before the bad one, which is line 4; a good line after it)
_MALFORMED_FILES = {
    "tum": (read_tum, "# header\n\n0.0 0 0 0 0 0 0 1\n", "0.5 0 0 0 0 0 0 1\n"),
    "kitti": (read_kitti, "# header\n\n1 0 0 0 0 1 0 0 0 0 1 0\n", "1 0 0 0 0 1 0 0 0 0 1 0\n"),
}


@pytest.mark.parametrize(
    "fmt,bad_line",
    [
        pytest.param("tum", "1.0 0 0 0 0 0 1", id="tum-seven_columns"),
        pytest.param("tum", "1.0 0 0 0 0 0 0 1 9", id="tum-nine_columns"),
        pytest.param("tum", "1.0 0 0 0 0 0 zero 1", id="tum-not_a_number"),
        pytest.param("tum", "1.0 0 0 0 0 0 0 1.01", id="tum-quaternion_norm_1.01"),
        pytest.param("tum", "1.0 0 0 0 0 0 0 nan", id="tum-nan"),
        pytest.param("kitti", "1 0 0 0 0 1 0 0 0 0 1", id="kitti-eleven_columns"),
        pytest.param("kitti", "1 0 0 0 0 1 0 0 0 0 1 x", id="kitti-not_a_number"),
        pytest.param("kitti", "1 0 0 0 0 1 0 0 0 0 1.01 0", id="kitti-scaled_axis"),
        pytest.param("kitti", "1 0 0 0 0 1 0 0 0 0 -1 0", id="kitti-reflection"),
        pytest.param("kitti", "1 0 0 0 1 0 0 0 0 0 1 0", id="kitti-repeated_row"),
    ],
)
def test_malformed_line_names_file_and_line(tmp_path, fmt, bad_line):
    reader, before, after = _MALFORMED_FILES[fmt]
    path = tmp_path / f"bad_{fmt}.txt"
    path.write_text(before + bad_line + "\n" + after)
    with pytest.raises(ValueError) as info:
        reader(path)
    msg = str(info.value)
    assert str(path) in msg
    assert f"{path}:4" in msg


def test_kitti_accepts_rotations_printed_with_seven_digits(tmp_path):
    R = Rotation.random(20, random_state=4).as_matrix()
    T = np.concatenate([R, np.ones((20, 3, 1))], axis=2).reshape(20, 12)
    path = tmp_path / "seven.txt"
    path.write_text("".join(" ".join(f"{v:.6e}" for v in row) + "\n" for row in T))
    back = read_kitti(path).poses.R
    np.testing.assert_allclose(np.einsum("nki,nkj->nij", back, back), np.broadcast_to(np.eye(3), back.shape),
                               atol=1e-12)
    np.testing.assert_allclose(back, R, atol=1e-6)


# --- atomic writes ----------------------------------------------------------------------


@pytest.mark.parametrize("writer", [write_tum, write_kitti], ids=["tum", "kitti"])
def test_write_leaves_no_temporary_files(tmp_path, writer):
    writer(tmp_path / "traj.txt", _random_trajectory(n=10))
    assert sorted(os.listdir(tmp_path)) == ["traj.txt"]


@pytest.mark.parametrize("writer,reader", [(write_tum, read_tum), (write_kitti, read_kitti)],
                         ids=["tum", "kitti"])
def test_writing_over_an_existing_file_replaces_it_wholly(tmp_path, writer, reader):
    path = tmp_path / "traj.txt"
    writer(path, _random_trajectory(n=40, seed=0))
    short = _random_trajectory(n=3, seed=9)
    writer(path, short)
    back = reader(path)
    assert len(back) == 3
    _assert_same_poses(back.poses, short.poses)
    assert sorted(os.listdir(tmp_path)) == ["traj.txt"]


def test_interrupted_write_keeps_the_old_file_and_cleans_up(tmp_path, monkeypatch):
    path = tmp_path / "traj.txt"
    write_tum(path, _random_trajectory(n=5))
    before = path.read_bytes()

    def fail(*args, **kwargs):
        raise OSError("disk went away")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        write_tum(path, _random_trajectory(n=7, seed=3))
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["traj.txt"]


# --- association ------------------------------------------------------------------------


def _evo_matching_time_indices(a, b, max_diff):
    """evo's ``matching_time_indices``: for each time in a, argmin |b - t| if <= max_diff."""
    ia, ib = [], []
    b = np.asarray(b, dtype=float)
    for i, t in enumerate(a):
        if len(b) == 0:
            break
        diffs = np.abs(b - t)
        j = int(np.argmin(diffs))
        if diffs[j] <= max_diff:
            ia.append(i)
            ib.append(j)
    return np.array(ia, dtype=int), np.array(ib, dtype=int)


# half-integers: duplicates and exact ties (t exactly midway between two b times) are common
_grid_times = st.lists(st.integers(-20, 20).map(lambda k: k / 2), max_size=30)
# timestamps as recorded (microsecond resolution, one epoch): distances are exact there
_any_times = st.lists(st.integers(0, 10**8).map(lambda k: 1.3e9 + k * 1e-6), max_size=30)


@settings(max_examples=300, deadline=None)
@given(a=_grid_times, b=_grid_times, max_diff=st.sampled_from([0.0, 0.25, 0.5, 1.0, 100.0]))
def test_associate_matches_evo_on_grid_times_with_duplicates_and_ties(a, b, max_diff):
    ia, ib = associate(a, b, max_diff)
    ea, eb = _evo_matching_time_indices(a, b, max_diff)
    np.testing.assert_array_equal(ia, ea)
    np.testing.assert_array_equal(ib, eb)


@settings(max_examples=200, deadline=None)
@given(a=_any_times, b=_any_times, max_diff=st.floats(0.0, 50.0))
def test_associate_matches_evo_on_arbitrary_times(a, b, max_diff):
    ia, ib = associate(a, b, max_diff)
    ea, eb = _evo_matching_time_indices(a, b, max_diff)
    np.testing.assert_array_equal(ia, ea)
    np.testing.assert_array_equal(ib, eb)


def test_associate_tie_takes_the_first_of_equally_near_times():
    # 1.0 is midway between 0.5 and 1.5; b lists 1.5 first, so evo's argmin takes index 0
    ia, ib = associate([1.0], [1.5, 0.5, 0.5], max_diff=1.0)
    assert ia.tolist() == [0] and ib.tolist() == [0]
    ia, ib = associate([1.0], [0.5, 1.5, 0.5], max_diff=1.0)
    assert ib.tolist() == [0]


@pytest.mark.parametrize("a,b", [([], []), ([], [1.0, 2.0]), ([1.0, 2.0], [])])
def test_associate_with_empty_input_matches_nothing(a, b):
    ia, ib = associate(a, b, 0.02)
    assert ia.shape == (0,) and ib.shape == (0,)
    assert np.issubdtype(ia.dtype, np.integer) and np.issubdtype(ib.dtype, np.integer)


# --- real files -------------------------------------------------------------------------


@pytest.mark.parametrize("path,reader,n", [
    pytest.param(TUM_GT, read_tum, 3000, id="tum_groundtruth"),
    pytest.param(TUM_EST, read_tum, 788, id="tum_estimate"),
    pytest.param(KITTI_GT, read_kitti, 4541, id="kitti_00"),
])
def test_real_file_has_the_published_pose_count(path, reader, n):
    traj = reader(need(path))
    assert len(traj) == n
    R = traj.poses.R
    np.testing.assert_allclose(np.einsum("nki,nkj->nij", R, R), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)


@pytest.mark.parametrize("path,reader,writer", [
    pytest.param(TUM_GT, read_tum, write_tum, id="tum_groundtruth"),
    pytest.param(TUM_EST, read_tum, write_tum, id="tum_estimate"),
    pytest.param(KITTI_GT, read_kitti, write_kitti, id="kitti_00"),
])
def test_real_file_read_write_read_round_trips(tmp_path, path, reader, writer):
    first = reader(need(path))
    out = tmp_path / path.name
    writer(out, first)
    second = reader(out)
    np.testing.assert_array_equal(second.timestamps, first.timestamps)
    _assert_same_poses(second.poses, first.poses)


def test_real_tum_first_pose_is_read_in_the_tum_column_order():
    traj = read_tum(need(TUM_GT))
    # first data line: 1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986
    assert traj.timestamps[0] == 1305031098.6659
    np.testing.assert_array_equal(traj.poses.c[0], [1.3563, 0.6305, 1.6380])
    expected = Rotation.from_quat([0.6132, 0.5962, -0.3311, -0.3986]).as_matrix()
    np.testing.assert_allclose(traj.poses.R[0], expected, atol=1e-12)


def test_real_estimate_associates_786_pairs_with_the_groundtruth():
    est, gt = read_tum(need(TUM_EST)), read_tum(need(TUM_GT))
    ia, ib = associate(est.timestamps, gt.timestamps, max_diff=0.02)
    assert len(ia) == len(ib) == 786
    assert np.all(np.abs(est.timestamps[ia] - gt.timestamps[ib]) <= 0.02)
    np.testing.assert_array_equal(ia, np.sort(ia))  # in the estimate's order
