"""Trajectory formats (``egocp.data.formats``): EuRoC, Aria MPS, generic CSV, detection, probes."""

from __future__ import annotations

import os
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.data import (
    FORMATS,
    Trajectory,
    Video,
    detect_format,
    read_aria,
    read_csv_poses,
    read_euroc,
    read_kitti,
    read_trajectory,
    read_tum,
    write_epic_fields,
    write_kitti,
    write_tum,
)
from egocp.data.formats import parse_columns, read_epic
from egocp.geometry import Poses

from egocp._read import NotRegularFileError
from helpers import TUM_FR2_GT, need
from no_hang import no_hang

#: The 28 columns of an Aria MPS closed_loop_trajectory.csv, in the order MPS writes them.
ARIA_COLUMNS = (
    "graph_uid,tracking_timestamp_us,utc_timestamp_ns,tx_world_device,ty_world_device,"
    "tz_world_device,qx_world_device,qy_world_device,qz_world_device,qw_world_device,"
    "device_linear_velocity_x_device,device_linear_velocity_y_device,device_linear_velocity_z_device,"
    "angular_velocity_x_device,angular_velocity_y_device,angular_velocity_z_device,"
    "gravity_x_world,gravity_y_world,gravity_z_world,quality_score,geo_available,"
    "tx_ecef_device,ty_ecef_device,tz_ecef_device,qx_ecef_device,qy_ecef_device,qz_ecef_device,"
    "qw_ecef_device"
).split(",")

#: The 17 columns of EuRoC's state_groundtruth_estimate0/data.csv.
EUROC_COLUMNS = [
    "#timestamp [ns]", "p_RS_R_x [m]", "p_RS_R_y [m]", "p_RS_R_z [m]", "q_RS_w []", "q_RS_x []",
    "q_RS_y []", "q_RS_z []", "v_RS_R_x [m s^-1]", "v_RS_R_y [m s^-1]", "v_RS_R_z [m s^-1]",
    "b_w_RS_S_x [rad s^-1]", "b_w_RS_S_y [rad s^-1]", "b_w_RS_S_z [rad s^-1]",
    "b_a_RS_S_x [m s^-2]", "b_a_RS_S_y [m s^-2]", "b_a_RS_S_z [m s^-2]",
]


def _num(v) -> str:
    """A float as Python writes it (shortest repr; round-trips exactly)."""
    return repr(float(v))


def _known(n: int = 30, seed: int = 0):
    """Random poses: rotations, scipy quaternions (x, y, z, w), centres, integer times."""
    rng = np.random.default_rng(seed)
    rot = Rotation.random(n, random_state=seed)
    c = rng.normal(scale=3.0, size=(n, 3))
    ticks = np.sort(rng.integers(1_403_636_579_000_000_000, 1_403_636_679_000_000_000, size=n))
    return rot.as_matrix(), rot.as_quat(), c, [int(t) for t in ticks]


def _assert_poses(traj: Trajectory, R, c) -> None:
    np.testing.assert_allclose(traj.poses.R, R, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(traj.poses.c, c)


def _euroc_text(q_xyzw, c, ns, columns=EUROC_COLUMNS, extra_seed=1) -> str:
    rng = np.random.default_rng(extra_seed)
    rows = [",".join(columns)]
    for t, q, p in zip(ns, q_xyzw, c):
        vals = [str(t), *map(_num, p), _num(q[3]), _num(q[0]), _num(q[1]), _num(q[2])]
        vals += [_num(v) for v in rng.normal(size=len(columns) - 8)]
        rows.append(",".join(vals))
    return "\n".join(rows) + "\n"


def _aria_text(q_xyzw, c, us, order=None, uids=None, seed=2) -> str:
    rng = np.random.default_rng(seed)
    cols = list(ARIA_COLUMNS)
    rows = []
    for k, (t, q, p) in enumerate(zip(us, q_xyzw, c)):
        row = {name: _num(v) for name, v in zip(cols, rng.normal(size=len(cols)))}
        row.update({
            "graph_uid": uids[k] if uids else "b2b9d5b7-2a7b-4c5e-9c0e-3f1e7c1d2a44",
            "tracking_timestamp_us": str(t), "utc_timestamp_ns": str(1_700_000_000_000_000_000 + t * 1000),
            "tx_world_device": _num(p[0]), "ty_world_device": _num(p[1]), "tz_world_device": _num(p[2]),
            "qx_world_device": _num(q[0]), "qy_world_device": _num(q[1]),
            "qz_world_device": _num(q[2]), "qw_world_device": _num(q[3]), "geo_available": "0",
        })
        rows.append(row)
    order = cols if order is None else order
    return ",".join(order) + "\n" + "".join(",".join(r[n] for n in order) + "\n" for r in rows)


# --- EuRoC ------------------------------------------------------------------------------------


def test_euroc_ground_truth_reads_back_exactly(tmp_path):
    R, q, c, ns = _known()
    path = tmp_path / "data.csv"
    path.write_text(_euroc_text(q, c, ns))
    traj = read_euroc(path)
    _assert_poses(traj, R, c)
    np.testing.assert_array_equal(traj.timestamps, [t / 10**9 for t in ns])


def test_euroc_nanoseconds_become_correctly_rounded_seconds(tmp_path):
    R, q, c, _ = _known(3)
    ns = [1403636579763555584, 1403636579768555520, 1403636579773555456]
    path = tmp_path / "data.csv"
    path.write_text(_euroc_text(q, c, ns))
    got = read_euroc(path).timestamps
    assert [float(Fraction(t, 10**9)) for t in ns] == got.tolist()


def test_euroc_eight_column_pose_file_reads_alike(tmp_path):
    R, q, c, ns = _known(seed=3)
    path = tmp_path / "vicon0.csv"
    path.write_text(_euroc_text(q, c, ns, columns=EUROC_COLUMNS[:8]))
    _assert_poses(read_euroc(path), R, c)
    assert detect_format(path) == "euroc"


def test_euroc_quaternion_is_w_first_body_to_world(tmp_path):
    s = float(np.sqrt(0.5))
    path = tmp_path / "data.csv"
    path.write_text(",".join(EUROC_COLUMNS[:8]) + f"\n1000,1,2,3,{s!r},0,0,{s!r}\n")
    traj = read_euroc(path)
    np.testing.assert_allclose(traj.poses.R[0] @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)
    np.testing.assert_array_equal(traj.poses.c[0], [1.0, 2.0, 3.0])
    assert traj.timestamps[0] == 1e-6


def test_euroc_without_header_is_refused_naming_the_line(tmp_path):
    path = tmp_path / "data.csv"
    path.write_text("1000,1,2,3,1,0,0,0\n")
    with pytest.raises(ValueError, match=rf"{path}:1: expected the EuRoC header line"):
        read_euroc(path)


# --- Aria MPS ---------------------------------------------------------------------------------


def test_aria_closed_loop_trajectory_reads_back_exactly(tmp_path):
    R, q, c, ns = _known(seed=4)
    us = [t // 1000 for t in ns]
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, us))
    assert len(path.read_text().splitlines()[0].split(",")) == 28
    traj = read_aria(path)
    _assert_poses(traj, R, c)
    np.testing.assert_array_equal(traj.timestamps, [t / 10**6 for t in us])


def test_aria_columns_are_found_by_name_in_any_order(tmp_path):
    R, q, c, ns = _known(seed=5)
    order = list(np.random.default_rng(0).permutation(ARIA_COLUMNS))
    assert order[:3] != ARIA_COLUMNS[:3]
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, [t // 1000 for t in ns], order=order))
    _assert_poses(read_aria(path), R, c)
    _assert_poses(read_trajectory(path), R, c)


def test_aria_with_28_columns_is_detected_and_read_by_read_trajectory(tmp_path):
    R, q, c, ns = _known(seed=6)
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, [t // 1000 for t in ns]))
    assert detect_format(path) == "aria"
    traj = read_trajectory(path)
    _assert_poses(traj, R, c)
    assert read_trajectory(path, "aria").timestamps.tolist() == traj.timestamps.tolist()


def test_aria_quaternion_is_x_y_z_w(tmp_path):
    R, q, c, ns = _known(1, seed=7)
    s = np.sqrt(0.5)
    q = np.array([[0.0, 0.0, s, s]])                   # 90 deg about z, w last
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, [5]))
    np.testing.assert_allclose(read_aria(path).poses.R[0] @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)


def test_aria_rows_of_several_world_frames_are_refused_unless_one_is_chosen(tmp_path):
    R, q, c, ns = _known(6, seed=8)
    uids = ["frame-a"] * 4 + ["frame-b"] * 2
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, list(range(6)), uids=uids))
    with pytest.raises(ValueError, match=rf"{path}:6: the rows are in 2 world frames .*'frame-a' \(4 rows\)"):
        read_aria(path)
    _assert_poses(read_aria(path, graph_uid="frame-b"), R[4:], c[4:])
    with pytest.raises(ValueError, match="no row has graph_uid 'frame-z'"):
        read_aria(path, graph_uid="frame-z")


def test_aria_missing_column_names_file_line_and_column(tmp_path):
    R, q, c, ns = _known(3, seed=9)
    order = [n for n in ARIA_COLUMNS if n != "qw_world_device"]
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text(_aria_text(q, c, [1, 2, 3], order=order))
    with pytest.raises(ValueError, match=rf"{path}:1: the Aria MPS header has no column 'qw_world_device'"):
        read_aria(path)


# --- generic CSV ------------------------------------------------------------------------------


def _csv(path, R_q_c_t, header="time,px,py,pz,w,x,y,z", sep=","):
    _, q, c, t = R_q_c_t
    rows = [header.replace(",", sep)]
    for ti, qi, ci in zip(t, q, c):
        rows.append(sep.join([str(ti), *map(_num, ci), _num(qi[3]), _num(qi[0]), _num(qi[1]), _num(qi[2])]))
    path.write_text("\n".join(rows) + "\n")
    return path


SPEC = "t=time,x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z"


@pytest.mark.parametrize("sep", [",", "\t", ";", " "])
def test_csv_with_chosen_columns_reads_back_exactly(tmp_path, sep):
    known = _known(seed=10)
    path = _csv(tmp_path / "poses.csv", known, sep=sep)
    traj = read_csv_poses(path, SPEC, time_unit="ns")
    _assert_poses(traj, known[0], known[2])
    np.testing.assert_array_equal(traj.timestamps, [t / 10**9 for t in known[3]])


def test_csv_columns_as_mapping_and_time_units(tmp_path):
    known = _known(5, seed=11)
    path = _csv(tmp_path / "poses.csv", known)
    spec = parse_columns(SPEC)
    assert spec == {"t": "time", "x": "px", "y": "py", "z": "pz", "qw": "w", "qx": "x", "qy": "y", "qz": "z"}
    for unit, p in (("s", 0), ("ms", 3), ("us", 6), ("ns", 9)):
        traj = read_csv_poses(path, spec, time_unit=unit)
        np.testing.assert_array_equal(traj.timestamps, [t / 10**p for t in known[3]])


def test_csv_without_time_column_is_timed_by_row(tmp_path):
    known = _known(4, seed=12)
    path = _csv(tmp_path / "poses.csv", known)
    traj = read_trajectory(path, columns="x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z")
    np.testing.assert_array_equal(traj.timestamps, np.arange(4.0))
    _assert_poses(traj, known[0], known[2])


def test_csv_header_names_match_without_their_units(tmp_path):
    known = _known(3, seed=13)
    path = _csv(tmp_path / "poses.csv", known, header="# t [s],px [m],py [m],pz [m],w [],x [],y [],z []")
    _assert_poses(read_csv_poses(path, SPEC.replace("t=time", "t=t")), known[0], known[2])


@pytest.mark.parametrize(
    "spec,message",
    [
        ("x=px,y=py,z=pz,qw=w,qx=x,qy=y", r"columns: no column given for qz"),
        ("x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z,roll=r", r"columns: unknown role 'roll'"),
        ("x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz", r"columns: expected role=column entries, got 'qz'"),
        ("x=px,y=py,z=pz,qw=w,qx=x,qy=y,qz=z,x=pz", r"columns: role 'x' given twice"),
        ("x=px,y=px,z=pz,qw=w,qx=x,qy=y,qz=z", r"columns: column 'px' given for both x and y"),
        ("x=,y=py,z=pz,qw=w,qx=x,qy=y,qz=z", r"columns: role 'x' needs a column name"),
        (42, r"columns: expected a mapping or a 'role=column,...' string, got int"),
    ],
)
def test_bad_column_spec_names_columns(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_columns(spec)


def test_csv_missing_column_and_bad_time_unit(tmp_path):
    path = _csv(tmp_path / "poses.csv", _known(3, seed=14))
    with pytest.raises(ValueError, match=rf"{path}:1: the CSV header has no column 'tx'"):
        read_csv_poses(path, SPEC.replace("x=px", "x=tx"))
    with pytest.raises(ValueError, match="time_unit: expected one of s, ms, us, ns, got 'min'"):
        read_csv_poses(path, SPEC, time_unit="min")


# --- detection and read_trajectory -------------------------------------------------------------


def _tum_kitti_epic(tmp_path):
    rot = Rotation.random(5, random_state=15)
    poses = Poses(rot.as_matrix(), np.random.default_rng(15).normal(size=(5, 3)))
    traj = Trajectory(1.3e9 + np.arange(5) / 30, poses)
    write_tum(tmp_path / "traj.txt", traj)
    write_kitti(tmp_path / "poses.txt", traj)
    json_path = write_epic_fields(tmp_path, Video("P01_01", np.array([1, 2, 5, 6, 9]), poses))
    return traj, tmp_path / "traj.txt", tmp_path / "poses.txt", json_path


def test_detect_format_on_each_format(tmp_path):
    traj, tum, kitti, epic = _tum_kitti_epic(tmp_path)
    _, q, c, ns = _known(3, seed=16)
    (tmp_path / "euroc.csv").write_text(_euroc_text(q, c, ns))
    (tmp_path / "aria.csv").write_text(_aria_text(q, c, [1, 2, 3]))
    assert detect_format(tum) == "tum"
    assert detect_format(kitti) == "kitti"
    assert detect_format(epic) == "epic"
    assert detect_format(tmp_path / "euroc.csv") == "euroc"
    assert detect_format(tmp_path / "aria.csv") == "aria"
    (tmp_path / "commented.txt").write_text("# timestamp tx ty tz qx qy qz qw\n\n1.0 0 0 0 0 0 0 1\n")
    assert detect_format(tmp_path / "commented.txt") == "tum"


def test_a_partial_aria_header_is_detected_so_the_reader_names_the_missing_column(tmp_path):
    path = tmp_path / "closed_loop_trajectory.csv"
    path.write_text("graph_uid,tracking_timestamp_us\ng,1\n")
    assert detect_format(path) == "aria"
    with pytest.raises(ValueError, match=rf"{path}:1: the Aria MPS header has no column 'tx_world_device'"):
        read_trajectory(path)


def test_read_trajectory_auto_matches_each_reader(tmp_path):
    traj, tum, kitti, epic = _tum_kitti_epic(tmp_path)
    for path, direct in ((tum, read_tum(tum)), (kitti, read_kitti(kitti)), (epic, read_epic(epic))):
        got = read_trajectory(path)
        np.testing.assert_array_equal(got.timestamps, direct.timestamps)
        np.testing.assert_array_equal(got.poses.R, direct.poses.R)
        np.testing.assert_array_equal(got.poses.c, direct.poses.c)
    e = read_trajectory(epic, "epic")
    np.testing.assert_array_equal(e.timestamps, [1, 2, 5, 6, 9])
    assert e.poses.allclose(traj.poses, atol=1e-12)


def test_read_trajectory_reads_the_real_tum_file():
    path = need(TUM_FR2_GT)
    got, direct = read_trajectory(path), read_tum(path)
    assert len(got) == 20957
    np.testing.assert_array_equal(got.timestamps, direct.timestamps)


@pytest.mark.parametrize(
    "text,message",
    [
        ("1 2 3 4 5 6 7\n", r":1: cannot tell the format from a line of 7 numbers .*pass --format"),
        (",".join(["1"] * 17) + "\n", r":1: cannot tell the format from a line of 17 numbers"),
        ("# comment\n1403636579763555584,1,2,3,1,0,0,0\n", r":2: 8 numbers but the first .* pass --format"),
        ("time,px,py,pz,w,x,y,z\n1,0,0,0,1,0,0,0\n", r":1: a header that is neither Aria MPS nor EuRoC.*--format csv"),
        ("# only a comment\n\n", r": no poses"),
        ("", r": no poses"),
    ],
)
def test_ambiguous_files_name_the_file_and_the_format_option(tmp_path, text, message):
    path = tmp_path / "mystery.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=str(path) + message):
        detect_format(path)


def test_read_trajectory_argument_errors(tmp_path):
    _, tum, _, _ = _tum_kitti_epic(tmp_path)
    assert FORMATS == ("auto", "tum", "kitti", "euroc", "aria", "csv", "epic")
    with pytest.raises(ValueError, match="fmt: expected one of auto, tum, kitti, euroc, aria, csv, epic, got 'ply'"):
        read_trajectory(tum, "ply")
    with pytest.raises(ValueError, match="columns: only for the csv format, not tum"):
        read_trajectory(tum, "tum", columns=SPEC)
    with pytest.raises(ValueError, match="time_unit: only for the csv format"):
        read_trajectory(tum, time_unit="ms")
    with pytest.raises(ValueError, match="columns: the csv format needs the column mapping"):
        read_trajectory(tum, "csv")


# --- reader probes: every text reader -----------------------------------------------------------

#: name -> (reader, header lines, a good row). The good row is a pose at the origin.
_READERS = {
    "tum": (read_tum, "", "1.5 0 0 0 0 0 0 1"),
    "kitti": (read_kitti, "", "1 0 0 0 0 1 0 0 0 0 1 0"),
    "euroc": (read_euroc, ",".join(EUROC_COLUMNS[:8]) + "\n", "1000,0,0,0,1,0,0,0"),
    "aria": (read_aria, "graph_uid,tracking_timestamp_us,tx_world_device,ty_world_device,tz_world_device,"
                        "qx_world_device,qy_world_device,qz_world_device,qw_world_device\n",
             "g,1000,0,0,0,0,0,0,1"),
    "csv": (lambda p: read_csv_poses(p, SPEC), "time,px,py,pz,w,x,y,z\n", "1,0,0,0,1,0,0,0"),
    "auto": (read_trajectory, "", "1.5 0 0 0 0 0 0 1"),
}
READER_IDS = list(_READERS)


@pytest.mark.parametrize("name", READER_IDS)
def test_probe_utf8_bom_is_accepted(tmp_path, name):
    reader, header, row = _READERS[name]
    path = tmp_path / "bom.txt"
    path.write_bytes(b"\xef\xbb\xbf" + (header + row + "\n" + row + "\n").encode())
    traj = reader(path)
    assert len(traj) == 2
    np.testing.assert_array_equal(traj.poses.R[0], np.eye(3))


@pytest.mark.parametrize("name", READER_IDS)
def test_probe_undecodable_bytes_name_the_file_and_line(tmp_path, name):
    reader, header, row = _READERS[name]
    path = tmp_path / "latin1.txt"
    path.write_bytes((header + row + "\n").encode() + b"# caf\xe9\n" + (row + "\n").encode())
    line = header.count("\n") + 2
    with pytest.raises(ValueError, match=rf"{path}:{line}: not UTF-8 text"):
        reader(path)


@pytest.mark.parametrize("name", READER_IDS)
@pytest.mark.parametrize("content", ["", "# a comment\n\n   \n"], ids=["empty", "only_comments"])
def test_probe_file_without_poses_names_the_file(tmp_path, name, content):
    reader, header, _ = _READERS[name]
    path = tmp_path / "empty.txt"
    path.write_text(content if name in ("tum", "kitti", "auto") else header + content)
    with pytest.raises(ValueError, match=rf"{path}: no poses"):
        reader(path)


#: (reader, bad cell): Python's float takes the first two; an empty cell exists only in CSV.
_BAD_NUMBERS = [(name, bad) for name in READER_IDS for bad in ["1_0", "\u0661", "0x1", "1e", "--1", ""]
                if bad or "," in _READERS[name][2]]


@pytest.mark.parametrize("name,bad", _BAD_NUMBERS)
def test_probe_number_float_takes_but_no_tool_writes_is_refused_with_its_line(tmp_path, name, bad):
    reader, header, row = _READERS[name]
    sep = "," if "," in row else " "
    parts = row.split(sep)
    parts[2] = bad                                     # a centre coordinate (KITTI: R[0, 2])
    path = tmp_path / "underscore.txt"
    path.write_text(header + row + "\n" + sep.join(parts) + "\n")
    line = header.count("\n") + 2
    with pytest.raises(ValueError, match=rf"{path}:{line}: "):
        reader(path)


def test_probe_underscore_is_accepted_by_float_but_refused_here(tmp_path):
    assert float("1_0") == 10.0                         # the trap
    path = tmp_path / "t.txt"
    path.write_text("1.0 0 0 0 0 0 0 1\n2.0 1_0 0 0 0 0 0 1\n")
    with pytest.raises(ValueError, match=rf"{path}:2: not a plain decimal number '1_0'"):
        read_tum(path)


@pytest.mark.parametrize("name", ["euroc", "aria", "csv"])
@pytest.mark.parametrize("value,ok", [("1.0005", True), ("1.01", False)])
def test_quaternion_norm_normalised_within_tolerance_refused_beyond(tmp_path, name, value, ok):
    reader, header, row = _READERS[name]
    parts = row.split(",")
    w_index = {"euroc": 4, "aria": 8, "csv": 4}[name]
    parts[w_index] = value
    path = tmp_path / "q.txt"
    path.write_text(header + row + "\n" + ",".join(parts) + "\n")
    if ok:
        np.testing.assert_allclose(reader(path).poses.R[1], np.eye(3), atol=1e-15)
    else:
        with pytest.raises(ValueError, match=rf"{path}:3: quaternion norm 1.01 is outside 1 \+- 0.001"):
            reader(path)


@pytest.mark.parametrize("name", ["euroc", "aria", "csv"])
def test_row_of_wrong_width_and_non_finite_value_name_the_line(tmp_path, name):
    reader, header, row = _READERS[name]
    path = tmp_path / "w.txt"
    path.write_text(header + row + "\n" + row + ",7\n")
    with pytest.raises(ValueError, match=rf"{path}:3: expected \d+ values \(as the header on line 1\)"):
        reader(path)
    parts = row.split(",")
    parts[3] = "nan"
    path.write_text(header + row + "\n" + row + "\n" + ",".join(parts) + "\n")
    with pytest.raises(ValueError, match=rf"{path}:4: non-finite value 'nan' in column"):
        reader(path)


# --- probes: paths that are not files, centres whose squares overflow ---------------------------

_NOT_FILES = {"fifo with no writer": ("fifo", r"is a FIFO, not a regular file"),
              "/dev/null": ("/dev/null", r"is a character device, not a regular file"),
              "a folder": ("folder", r"is a folder, not a regular file")}


@pytest.mark.parametrize("name", READER_IDS + ["epic"])
@pytest.mark.parametrize("probe", list(_NOT_FILES))
def test_probe_a_fifo_device_or_folder_is_refused_without_blocking(tmp_path, name, probe):
    where, message = _NOT_FILES[probe]
    if where == "fifo":
        path = tmp_path / "pipe.txt"
        os.mkfifo(path)                 # nobody writes: a blocking open would wait forever
    elif where == "folder":
        path = tmp_path
    else:
        path = Path(where)
        if not path.exists():
            pytest.skip(f"{where} is absent on this system")
    reader = read_epic if name == "epic" else _READERS[name][0]
    with no_hang(10, f"{name} reader on a {probe}"), pytest.raises(NotRegularFileError, match=message) as err:
        reader(path)
    assert str(err.value).startswith(f"{path}: ") and isinstance(err.value, OSError)


#: The field of each reader's good row that holds the centre's x coordinate.
_CENTRE_FIELD = {"tum": 1, "kitti": 3, "euroc": 1, "aria": 2, "csv": 1, "auto": 1}


@pytest.mark.parametrize("name", READER_IDS)
@pytest.mark.parametrize("value", ["1e300", "-3.5e200", "1e151"])
def test_probe_a_centre_whose_square_overflows_names_the_file_and_line(tmp_path, name, value):
    reader, header, row = _READERS[name]
    sep = "," if "," in row else " "
    cells = row.split(sep)
    cells[_CENTRE_FIELD[name]] = value
    path = tmp_path / "huge.txt"
    path.write_text(header + row + "\n" + sep.join(cells) + "\n")
    line = header.count("\n") + 2
    with pytest.raises(ValueError, match=rf"^{path}:{line}: camera centre coordinate x = {re.escape(f'{float(value):.6g}')} "
                                         r"is beyond \+-1e\+150"):
        reader(path)
    cells[_CENTRE_FIELD[name]] = "1e149"           # large but squarable: read
    path.write_text(header + row + "\n" + sep.join(cells) + "\n")
    assert reader(path).poses.c[1, 0] == 1e149


def test_probe_real_tum_file_with_one_centre_of_1e300_names_its_line(tmp_path):
    lines = need(TUM_FR2_GT).read_text().splitlines(keepends=True)
    no = next(i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")) + 10
    cells = lines[no].split()
    cells[2] = "1e300"
    lines[no] = " ".join(cells) + "\n"
    path = tmp_path / "fr2_desk_1e300.txt"
    path.write_text("".join(lines))
    with pytest.raises(ValueError, match=rf"^{path}:{no + 1}: camera centre coordinate y = 1e\+300"):
        read_tum(path)
