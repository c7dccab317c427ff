"""Aria MPS ``open_loop_trajectory.csv`` (odometry frame, ``session_uid``): read and detected as
``aria``, and against its closed loop the time split's drift warning, then a meaningful
region with ``--relation relative``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.cli import main
from egocp.data.formats import detect_format, read_aria, read_trajectory

N = 1200                      # 60 s at 20 Hz

CLOSED = ["graph_uid", "tracking_timestamp_us", "utc_timestamp_ns", "tx_world_device", "ty_world_device",
          "tz_world_device", "qx_world_device", "qy_world_device", "qz_world_device", "qw_world_device",
          "device_linear_velocity_x_device", "quality_score"]
OPEN = ["tracking_timestamp_us", "utc_timestamp_ns", "session_uid", "tx_odometry_device", "ty_odometry_device",
        "tz_odometry_device", "qx_odometry_device", "qy_odometry_device", "qz_odometry_device", "qw_odometry_device",
        "device_linear_velocity_x_odometry", "angular_velocity_x_device", "gravity_x_odometry"]


def _write(path: Path, header, uid: str, t_us, c, rot: Rotation) -> Path:
    q = rot.as_quat()                                             # x y z w
    lines = []
    for k in range(len(t_us)):
        pose = [f"{v:.9f}" for v in (*c[k], *q[k])]
        if header is CLOSED:
            cells = [uid, str(t_us[k]), "-1", *pose, "0.1", "1.0"]
        else:
            cells = [str(t_us[k]), "-1", uid, *pose, "0.1", "0.0", "-9.81"]
        lines.append(",".join(cells))
    path.write_text(",".join(header) + "\n" + "\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def aria_pair(tmp_path_factory) -> tuple[Path, Path]:
    """The closed loop (device-to-world) of a walk, and its open loop: the same motion in another
    (odometry) frame, a few mm / 0.05 deg of noise a frame and a drift that grows along the walk
    (1 mm and 0.01 deg of heading a frame)."""
    rng = np.random.default_rng(11)
    folder = tmp_path_factory.mktemp("aria")
    t_us = 1_000_000 + 50_000 * np.arange(N)
    c = np.cumsum(rng.normal(scale=0.02, size=(N, 3)), axis=0)
    rot = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.01, size=(N, 3)), axis=0))
    closed = _write(folder / "closed_loop_trajectory.csv", CLOSED, "g-1", t_us, c, rot)
    k = np.arange(N)
    drift = Rotation.from_euler("z", np.radians(0.01) * k[:, None])
    frame = Rotation.from_euler("xyz", [0.3, -0.2, 1.0])
    c_odo = frame.apply(drift.apply(c) + np.outer(k, [1e-3, 0.0, 0.0]) + rng.normal(scale=0.002, size=(N, 3)))
    rot_odo = frame * drift * rot * Rotation.from_rotvec(rng.normal(scale=np.radians(0.05), size=(N, 3)))
    opened = _write(folder / "open_loop_trajectory.csv", OPEN, "s-1", t_us, c_odo + [5.0, -2.0, 0.3], rot_odo)
    return closed, opened


def test_open_loop_file_is_read_and_detected(aria_pair):
    closed, opened = aria_pair
    assert detect_format(opened) == detect_format(closed) == "aria"
    traj = read_trajectory(opened, "aria")
    assert len(traj) == N and traj.timestamps[1] - traj.timestamps[0] == pytest.approx(0.05)
    first = opened.read_text().splitlines()[1].split(",")
    np.testing.assert_allclose(traj.poses.c[0], [float(v) for v in first[3:6]])
    q_xyzw = [float(v) for v in first[6:10]]
    np.testing.assert_allclose(traj.poses.R[0], Rotation.from_quat(q_xyzw).as_matrix(), atol=1e-9)
    assert len(read_aria(opened, graph_uid="s-1")) == N          # the session_uid selects the frame
    with pytest.raises(ValueError, match="no row has session_uid 'x'"):
        read_aria(opened, graph_uid="x")
    mixed = opened.with_name("mixed.csv")
    text = opened.read_text().splitlines()
    mixed.write_text("\n".join(text[:600] + [line.replace(",s-1,", ",s-2,") for line in text[600:]]) + "\n")
    with pytest.raises(ValueError, match=r"2 odometry frames \(session_uid 's-1' \(599 rows\)"):
        read_aria(mixed)


def _run(tmp_path, capsys, *args) -> tuple[dict, str]:
    out = tmp_path / "s.json"
    rc = main(["calibrate", *args, "--json", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return json.loads(out.read_text()), cap.err


def test_drift_warning_then_a_relative_region(aria_pair, tmp_path, capsys):
    closed, opened = aria_pair
    base = ["--cal-est", str(opened), "--cal-gt", str(closed), "--align", "se3", "--split", "time"]
    absolute, err = _run(tmp_path, capsys, *base)
    assert absolute["formats"] == {"cal_est": "aria", "cal_gt": "aria"}
    assert absolute["test_coverage"] < 0.1
    assert any("falls far below the target" in w and "--relation relative" in w for w in absolute["warnings"])
    assert "--relation relative" in err
    relative, _ = _run(tmp_path, capsys, *base, "--relation", "relative", "--delta", "1")
    assert 0.8 <= relative["test_coverage"] <= 1.0
    assert not any("falls far below the target" in w for w in relative["warnings"])
    assert relative["relation"]["n_dropped_straddling"] == 1
    # a region of the motion over one frame: a few mm and a fraction of a degree
    assert relative["region_translation"] < 0.02 and relative["region_rotation_deg"] < 1.5
