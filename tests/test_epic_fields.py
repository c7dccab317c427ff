"""EPIC-Fields reader, folder loader and writer (``egocp.data.epic_fields``)."""

from __future__ import annotations

import json
import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import egocp.data.epic_fields as epic_fields
from egocp.data.epic_fields import frame_number, read_epic_video, write_epic_fields
from egocp.data.loader import _frame_source, load_epic_fields
from egocp.data.formats import read_epic, read_trajectory
from egocp.data.model import Camera, JpegFrames, Participant, Video, frame_name
from egocp.geometry import Poses

CAMERA = Camera(456, 256, (230.5, 231.25, 228.0, 128.0, 0.01, -0.002, 1e-4, -2e-4))
CAMERA_JSON = {"model": "OPENCV", "width": 456, "height": 256,
               "params": [230.5, 231.25, 228.0, 128.0, 0.01, -0.002, 1e-4, -2e-4]}
# 90 degrees about z: R_cw maps world x to camera y
Q_Z90 = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
R_Z90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _video(n: int = 40, seed: int = 0, vid: str = "P01_01", frames=None, camera=CAMERA) -> Video:
    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=seed).as_matrix()
    c = rng.normal(scale=3.0, size=(n, 3))
    if frames is None:
        frames = np.cumsum(rng.integers(1, 4, size=n))  # gaps of 0-2 frames
    return Video(vid, np.asarray(frames), Poses(R, c), camera=camera)


def _assert_same(a: Video, b: Video, atol: float = 1e-12) -> None:
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_allclose(a.poses.R, b.poses.R, rtol=0, atol=atol)
    np.testing.assert_allclose(a.poses.c, b.poses.c, rtol=0, atol=atol)
    assert a.camera == b.camera


def _entry(frame: int, q=(1.0, 0.0, 0.0, 0.0), t=(0.0, 0.0, 0.0)) -> tuple[str, list]:
    return frame_name(frame), [*q, *t]


def _write_json(path, doc) -> None:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")


# --- round trips ------------------------------------------------------------------------


@pytest.mark.parametrize("images_format", ["dict", "list"])
def test_round_trip_is_exact(tmp_path, images_format):
    video = _video()
    pts = np.random.default_rng(3).normal(size=(25, 6))
    path = write_epic_fields(tmp_path, video, points=pts, images_format=images_format)
    assert path == tmp_path / "P01_01.json"
    back = read_epic_video(path)
    assert back.id == "P01_01"
    _assert_same(back, video)
    doc = json.loads(path.read_text())  # the standard library reads what we write
    assert doc["camera"] == CAMERA_JSON
    assert isinstance(doc["images"], dict if images_format == "dict" else list)
    np.testing.assert_array_equal(np.array(doc["points"]), pts)
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed


def test_writer_stores_world_to_camera_with_positive_w(tmp_path):
    video = _video(n=10)
    doc = json.loads(write_epic_fields(tmp_path, video).read_text())
    q_cw = np.array([v[:4] for v in doc["images"].values()])
    t_cw = np.array([v[4:] for v in doc["images"].values()])
    R_cw = Rotation.from_quat(q_cw, scalar_first=True).as_matrix()
    np.testing.assert_allclose(R_cw, np.swapaxes(video.poses.R, 1, 2), atol=1e-12)
    np.testing.assert_allclose(t_cw, -np.einsum("nij,nj->ni", R_cw, video.poses.c), atol=1e-12)
    assert (q_cw[:, 0] >= 0).all()
    assert list(doc["images"]) == [frame_name(f) for f in video.frames]
    assert doc["points"] == []


def test_writer_without_camera_omits_the_key_and_keeps_integer_points(tmp_path):
    video = _video(n=3, camera=None)
    pts = np.array([[0, 1, 2, 255, 128, 0], [3, 4, 5, 1, 2, 3]], dtype=np.int64)
    path = write_epic_fields(tmp_path / "new", video, points=pts, images_format="list")
    doc = json.loads(path.read_text())
    assert "camera" not in doc and doc["points"] == pts.tolist()
    back = read_epic_video(path)
    assert back.camera is None
    _assert_same(back, video)


def test_writer_refuses_bad_arguments(tmp_path):
    video = _video(n=3)
    with pytest.raises(ValueError, match="images_format"):
        write_epic_fields(tmp_path, video, images_format="csv")
    with pytest.raises(ValueError, match=r"points: expected shape \(M, 6\)"):
        write_epic_fields(tmp_path, video, points=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="points: non-finite"):
        write_epic_fields(tmp_path, video, points=np.full((1, 6), np.nan))
    assert not list(tmp_path.iterdir())


def test_empty_images_give_an_empty_video(tmp_path):
    path = tmp_path / "P02_01.json"
    _write_json(path, {"images": {}, "points": []})
    video = read_epic_video(path)
    assert len(video) == 0 and video.poses.R.shape == (0, 3, 3) and video.camera is None
    _write_json(path, {"images": []})
    assert len(read_epic_video(path)) == 0


# --- the world-to-camera convention ------------------------------------------------------


@pytest.mark.parametrize("form", ["dict", "list"])
def test_world_to_camera_convention(tmp_path, form):
    t = [1.0, 2.0, 3.0]
    entry = Q_Z90 + t
    images = ({"frame_0000000007.jpg": entry} if form == "dict"
              else [entry + ["frame_0000000007.jpg"]])
    path = tmp_path / "P01_01.json"
    _write_json(path, {"camera": CAMERA_JSON, "images": images})
    video = read_epic_video(path)
    assert video.frames.tolist() == [7]
    np.testing.assert_allclose(video.poses.R[0], R_Z90.T, atol=1e-14)
    np.testing.assert_allclose(video.poses.c[0], -R_Z90.T @ np.array(t), atol=1e-14)
    # the camera centre maps to the camera origin: R_cw c + t = 0
    np.testing.assert_allclose(R_Z90 @ video.poses.c[0] + t, 0.0, atol=1e-14)
    assert video.camera == CAMERA


def test_quaternion_is_normalised_within_tolerance(tmp_path):
    path = tmp_path / "P01_01.json"
    q = np.array(Q_Z90) * (1 + 9e-4)
    _write_json(path, {"images": {frame_name(1): [*q, 0.0, 0.0, 0.0]}})
    np.testing.assert_allclose(read_epic_video(path).poses.R[0], R_Z90.T, atol=1e-14)


# --- structure: key order, unknown keys, chunk boundaries ---------------------------------

TRICKY = {
    "note": 'a ] tricky } " [ string \\ with { all "kinds" ] of ]] brackets',
    "nested": [{"a": ["]", "[", "}", "{", "\\\"", "\\"]}, [[[]]], {}, [], "é ü 中文 \u2028"],
    "flag": True, "nothing": None, "count": -12.5e-3,
}


def _tricky_docs():
    images = dict(_entry(f, Q_Z90, (f, -f, 0.5)) for f in (1, 2, 5, 6))
    pts = [[0.5, 1.5, -2.5, 255, 0, 12]] * 5
    return images, [
        # points before images, camera last, unknown keys everywhere
        '{"points": %s, "meta": %s, "images": %s, "camera": %s}'
        % (json.dumps(pts), json.dumps(TRICKY), json.dumps(images), json.dumps(CAMERA_JSON)),
        # points absent, pretty-printed with odd whitespace
        json.dumps({"meta": TRICKY, "camera": CAMERA_JSON, "images": images}, indent=3),
        # non-ASCII written raw, scalars as values, images first
        json.dumps({"images": images, "x": 3, "camera": CAMERA_JSON, "meta": TRICKY, "y": "]",
                    "points": pts, "z": False}, ensure_ascii=False),
        # compact separators, a key with an escape
        json.dumps({"me\"ta": TRICKY, "images": images, "camera": CAMERA_JSON, "points": pts},
                   separators=(",", ":")),
    ]


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 64, 1 << 16])
def test_keys_in_any_order_and_unknown_keys_are_skipped(tmp_path, monkeypatch, chunk):
    monkeypatch.setattr(epic_fields, "CHUNK_SIZE", chunk)
    images, docs = _tricky_docs()
    for i, doc in enumerate(docs):
        path = tmp_path / f"P01_0{i}.json"
        _write_json(path, doc)
        video = read_epic_video(path)
        assert video.frames.tolist() == [1, 2, 5, 6], i
        assert video.camera == CAMERA
        want = Poses.from_w2c(np.array([v[:4] for v in images.values()]),
                              np.array([v[4:] for v in images.values()]))
        np.testing.assert_allclose(video.poses.R, want.R, atol=1e-14)
        np.testing.assert_allclose(video.poses.c, want.c, atol=1e-14)


_json_leaf = (st.none() | st.booleans() | st.integers(-10**6, 10**6)
              | st.floats(allow_nan=False, allow_infinity=False)
              | st.text(alphabet=st.sampled_from('[]{}"\\,:ab é\n\t'), max_size=8))
_json_value = st.recursive(_json_leaf, lambda kids: st.lists(kids, max_size=4)
                           | st.dictionaries(st.text(alphabet='[]{}"\\a', max_size=3), kids, max_size=3),
                           max_leaves=25)


@settings(max_examples=150)
@given(junk=_json_value, chunk=st.integers(1, 40), before=st.booleans(), indent=st.none() | st.just(1))
def test_any_unknown_value_is_skipped_at_any_chunk_size(tmp_path_factory, junk, chunk, before, indent):
    images = dict([_entry(3, Q_Z90, (1.0, 2.0, 3.0)), _entry(9)])
    doc = {"junk": junk, "images": images} if before else {"images": images, "junk": junk}
    path = tmp_path_factory.mktemp("h") / "P01_01.json"
    _write_json(path, json.dumps(doc, indent=indent))
    old = epic_fields.CHUNK_SIZE
    epic_fields.CHUNK_SIZE = chunk
    try:
        video = read_epic_video(path)
    finally:
        epic_fields.CHUNK_SIZE = old
    assert video.frames.tolist() == [3, 9]
    np.testing.assert_allclose(video.poses.R[0], R_Z90.T, atol=1e-14)


def test_gaps_are_kept_and_frames_sorted(tmp_path):
    path = tmp_path / "P03_02.json"
    entries = [[*Q_Z90, float(f), 0.0, 0.0, frame_name(f)] for f in (5, 1, 6, 2)]
    _write_json(path, {"images": entries})
    video = read_epic_video(path)
    assert video.frames.tolist() == [1, 2, 5, 6]
    assert video.gaps().tolist() == [3, 4]
    # each pose moved with its frame when sorting
    np.testing.assert_allclose(video.poses.c, [[0.0, f, 0.0] for f in (1, 2, 5, 6)], atol=1e-14)  # c = -R_cw^T t


def test_frame_number():
    assert frame_number("frame_0000000042.jpg") == 42
    for bad in ("frame_42.jpg", "frame_0000000042.png", "0000000042.jpg", "frame_000000004٢.jpg"):
        assert frame_number(bad) is None


# --- memory -----------------------------------------------------------------------------


def test_20mb_file_streams_with_bounded_memory(tmp_path):
    video = _video(n=2000, seed=5)
    pts = np.random.default_rng(6).normal(scale=10.0, size=(170_000, 6))
    path = write_epic_fields(tmp_path, video, points=pts)
    del pts
    size = path.stat().st_size
    assert size >= 20e6, size
    read_epic_video(path)  # warm up caches (regex, numpy dispatch) outside the measurement
    tracemalloc.start()
    try:
        back = read_epic_video(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    pose_bytes = back.poses.R.nbytes + back.poses.c.nbytes + back.frames.nbytes
    assert peak <= 3 * pose_bytes, (peak, pose_bytes, peak / pose_bytes)
    _assert_same(back, video)


# --- errors name the file (and the frame) ------------------------------------------------


def _bad(tmp_path, doc, *patterns):
    path = tmp_path / "P09_01.json"
    _write_json(path, doc)
    with pytest.raises(ValueError) as err:
        read_epic_video(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}:"), msg
    text = msg[len(str(path)):]  # the patterns must not match the (test-named) folder
    for p in patterns:
        assert p in text, msg
    return msg


def test_bad_quaternion_norm_names_file_frame_and_norm(tmp_path):
    msg = _bad(tmp_path, {"images": dict([_entry(1), _entry(4, (1.0, 0.0, 0.0, 0.5))])},
               "frame_0000000004.jpg", "1.11803", "norm")
    assert msg.startswith(f"{tmp_path / 'P09_01.json'}:1: ")
    _bad(tmp_path, {"images": dict([_entry(4, (0.0, 0.0, 0.0, 0.0))])}, "frame_0000000004.jpg", "norm 0")


@pytest.mark.parametrize("chunk", [5, 1 << 16])
def test_error_gives_the_line(tmp_path, monkeypatch, chunk):
    monkeypatch.setattr(epic_fields, "CHUNK_SIZE", chunk)
    images = dict([_entry(f) for f in range(1, 30)] + [_entry(30, (2.0, 0.0, 0.0, 0.0))])
    doc = {"points": [[1, 2, 3, 4, 5, 6]] * 20, "camera": CAMERA_JSON, "images": images}
    msg = _bad(tmp_path, json.dumps(doc, indent=1), "frame_0000000030.jpg", "norm 2")
    path = tmp_path / "P09_01.json"
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if "frame_0000000030" in text)
    assert msg.startswith(f"{path}:{line}: ")
    doc = {"points": [[1, 2, 3, 4, 5, 6]] * 20, "camera": {**CAMERA_JSON, "width": -1}}
    msg = _bad(tmp_path, json.dumps(doc, indent=1), "camera size")
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if '"camera"' in text)
    assert msg.startswith(f"{path}:{line}: ")


@pytest.mark.parametrize("name", ["frame_12.jpg", "img_0000000001.jpg", "frame_0000000001.png", ""])
def test_bad_frame_name(tmp_path, name):
    _bad(tmp_path, {"images": {name: [1.0, 0, 0, 0, 0, 0, 0]}}, repr(name), "frame_%010d.jpg")
    _bad(tmp_path, {"images": [[1.0, 0, 0, 0, 0, 0, 0, name]]}, repr(name))


def test_duplicate_frame(tmp_path):
    text = '{"images": {"frame_0000000002.jpg": [1,0,0,0,0,0,0], "frame_0000000001.jpg": [1,0,0,0,0,0,0],' \
           ' "frame_0000000002.jpg": [1,0,0,0,1,1,1]}}'
    _bad(tmp_path, text.replace(", ", ",\n"), "frame_0000000002.jpg", "twice", "(lines 1, 3)")
    _bad(tmp_path, {"images": [[1, 0, 0, 0, 0, 0, 0, frame_name(5)]] * 2}, "frame_0000000005.jpg", "twice")


@pytest.mark.parametrize("cut", ["camera", "images", "entry", "points", "end"])
def test_truncated_json(tmp_path, cut):
    full = json.dumps({"camera": CAMERA_JSON, "images": dict([_entry(1), _entry(2)]),
                       "points": [[1.0, 2.0, 3.0, 4, 5, 6]] * 3, "meta": {"s": "x]y"}})
    at = {"camera": full.index("456"), "images": full.index('"frame_0000000002'),
          "entry": full.index("frame_0000000002") + 25, "points": full.index("3.0, 4") + 5,
          "end": len(full) - 1}[cut]
    _bad(tmp_path, full[:at], "truncated")


@pytest.mark.parametrize("doc, patterns", [
    ("", ["empty"]),
    ("[1, 2]", ["expected a JSON object"]),
    ('{"images": {"frame_0000000001.jpg": [1,0,0,0,0,0,0]}} trailing', ["extra data"]),
    ('{"images": {"frame_0000000001.jpg": [1,0,0,0,0,0,0]} "points": []}', ["expected ',' or '}'"]),
    ('{"images": {"frame_0000000001.jpg": [1,0,0,0,0,0,0],}}', ["malformed"]),
    ('{"images": {"frame_0000000001.jpg": [1,0,0,[0],0,0,0]}}', ["frame_0000000001.jpg", "7 numbers"]),
    ('{"images": {"frame_0000000001.jpg": [1,0,0,0,0,0,true]}}', ["frame_0000000001.jpg", "not a number"]),
    ('{"images": 5}', ["'images' must be"]),
    ('{images: {}}', ["malformed JSON"]),
    ('{"points": [], "other": {"images": {}}}', ["no 'images'"]),
    ('{"images": {}, "camera": {"model": "OPENCV", "width": 4}}', ["malformed camera"]),
    ('{"images": {}, "camera": {"width": 4, "height": 4, "params": [1, 1, 2, 2]}}', ["8 values"]),
    ('{"images": {}, "images": {}}', ["twice"]),
])
def test_malformed_files_name_the_file(tmp_path, doc, patterns):
    _bad(tmp_path, doc, *patterns)


@pytest.mark.parametrize("values", [[1.0, 0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0, 0, 0, 0], []])
def test_wrong_entry_length(tmp_path, values):
    _bad(tmp_path, {"images": {frame_name(3): values}}, "frame_0000000003.jpg",
         "expected 7 values", f"got {len(values)}")
    _bad(tmp_path, {"images": [values + [frame_name(3)]]}, "frame_0000000003.jpg", "expected 7 values")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_value(tmp_path, bad):
    # json.dumps writes NaN / Infinity, as Python-made files do
    _bad(tmp_path, {"images": dict([_entry(1), _entry(8, t=(0.0, bad, 0.0))])},
         "frame_0000000008.jpg", "non-finite")


# --- folders ----------------------------------------------------------------------------


def _tree(root, ids, nested=False):
    for i, vid in enumerate(ids):
        folder = root / vid.split("_")[0] if nested else root
        write_epic_fields(folder, _video(n=5, seed=i, vid=vid))


def test_load_groups_and_orders_participants_and_videos(tmp_path):
    ids = ["P10_01", "P02_03", "P02_01", "P01_02", "P01_01", "P02_02"]
    _tree(tmp_path, ids)
    (tmp_path / "notes.json").write_text("{}")  # not a video file: ignored
    (tmp_path / "P01_01_extra.json").write_text("{}")
    data = load_epic_fields(tmp_path)
    assert list(data) == ["P01", "P02", "P10"]
    assert all(isinstance(p, Participant) for p in data.values())
    assert [v.id for v in data["P02"].videos] == ["P02_01", "P02_02", "P02_03"]
    assert data["P01"].n_frames == 10
    _assert_same(data["P02"].video("P02_03"), _video(n=5, seed=ids.index("P02_03"), vid="P02_03"))


def test_load_participants_filter_and_subfolders(tmp_path):
    _tree(tmp_path, ["P01_01", "P01_02", "P06_01", "P07_01", "P07_02"], nested=True)
    data = load_epic_fields(tmp_path, participants=["P07", "P01"])
    assert list(data) == ["P01", "P07"]
    assert [v.id for v in data["P07"].videos] == ["P07_01", "P07_02"]
    assert list(load_epic_fields(tmp_path, participants="P06")) == ["P06"]


def test_load_errors(tmp_path):
    with pytest.raises(ValueError, match=r"P05.*" + str(tmp_path).replace("\\", "\\\\")):
        _tree(tmp_path, ["P01_01"])
        load_epic_fields(tmp_path, participants=["P01", "P05"])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match=f"{empty}.*no video files"):
        load_epic_fields(empty)
    with pytest.raises(ValueError, match=f"{tmp_path / 'missing'}.*does not exist"):
        load_epic_fields(tmp_path / "missing")
    (tmp_path / "P01").mkdir()
    write_epic_fields(tmp_path / "P01", _video(n=3))
    with pytest.raises(ValueError, match="P01_01 found twice"):
        load_epic_fields(tmp_path)


def test_load_shows_progress_for_many_files(tmp_path, capsys):
    _tree(tmp_path, [f"P01_{i:02d}" for i in range(1, 7)])
    assert len(load_epic_fields(tmp_path)["P01"].videos) == 6
    assert "EPIC-Fields" in capsys.readouterr().err


def test_frames_are_read_lazily_as_rgb(tmp_path):
    cv2 = pytest.importorskip("cv2")
    write_epic_fields(tmp_path, _video(n=4, frames=[1, 2, 4, 5]))
    rgb = {1: (200, 30, 60), 2: (10, 220, 90)}
    folder = tmp_path / "P01" / "rgb_frames" / "P01_01"
    folder.mkdir(parents=True)
    for f, colour in rgb.items():
        bgr = np.zeros((32, 48, 3), np.uint8)
        bgr[:] = colour[::-1]
        assert cv2.imwrite(str(folder / frame_name(f)), bgr)
    video = load_epic_fields(tmp_path)["P01"].videos[0]
    assert video.images == _frame_source(tmp_path, tmp_path) == JpegFrames(tmp_path)
    for f, colour in rgb.items():
        img = video.image(f)
        assert img.dtype == np.uint8 and img.shape == (32, 48, 3)
        assert np.abs(img.astype(int) - colour).max() <= 3, (f, img[0, 0])
    with pytest.raises(FileNotFoundError, match=str(folder / frame_name(4))):
        video.image(4)


def test_frames_root_is_separate_from_the_poses_root(tmp_path):
    write_epic_fields(tmp_path / "poses", _video(n=3))
    video = load_epic_fields(tmp_path / "poses", frames_root=tmp_path / "jpg")["P01"].videos[0]
    assert video.images == JpegFrames(tmp_path / "jpg")
    with pytest.raises(FileNotFoundError, match="jpg"):
        video.image(int(video.frames[0]))


# --- probes: a list at the top level, no images, a centre of 1e300 -----------------------------


@pytest.mark.parametrize("doc", [[{"images": {}}], [[1, 0, 0, 0, 0, 0, 0, "frame_0000000001.jpg"]], []],
                         ids=["list of objects", "list of entries", "empty list"])
def test_probe_a_json_list_at_the_top_level_is_called_one(tmp_path, doc):
    path = tmp_path / "P01_01.json"
    _write_json(path, json.dumps(doc, indent=1))
    for read in (read_epic_video, read_trajectory):
        with pytest.raises(ValueError, match=r"top level is a JSON list|a JSON list at the top level") as err:
            read(path)
        assert str(path) in str(err.value) and "Aria" not in str(err.value) and "EuRoC" not in str(err.value)


@pytest.mark.parametrize("doc", [{"images": {}, "points": []}, {"images": []}, {"camera": None, "images": {}}],
                         ids=["empty dict", "empty list", "camera but no images"])
def test_probe_a_file_with_no_images_says_so(tmp_path, doc):
    path = tmp_path / "P01_01.json"
    _write_json(path, doc)
    for read in (read_epic, read_trajectory):
        with pytest.raises(ValueError, match=rf"^{path}: no images: its 'images' holds no registered frame"):
            read(path)


def test_probe_an_epic_centre_of_1e300_names_the_file_and_frame(tmp_path):
    path = tmp_path / "P01_01.json"
    _write_json(path, {"images": dict([_entry(1), _entry(2, t=(0.0, 1e300, 0.0))])})
    with pytest.raises(ValueError, match=rf"^{path}: frame frame_0000000002.jpg: camera centre coordinate y"):
        read_trajectory(path)
