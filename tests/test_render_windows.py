"""The renderer casts each box only on the pixel block that can see it: the same image as
casting every box on the whole image, for any camera pose, near a box or inside one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egocp.data.synthetic import KitchenRenderer, RenderSettings, default_kitchen
from egocp.data.synthetic.generate import _camera


@pytest.fixture(scope="module")
def renderer():
    kitchen = default_kitchen()
    cam = _camera((228, 128))
    return KitchenRenderer(kitchen, cam.width, cam.height, cam.K, RenderSettings(noise=0.0))


def _whole_image(r: KitchenRenderer):
    """The same renderer with every box's block the whole image (the cast before the blocks)."""
    whole = object.__new__(KitchenRenderer)
    whole.__dict__.update(r.__dict__)
    whole._box_windows = lambda R, c: np.tile([0, r.height, 0, r.width], (len(r._lo), 1))
    return whole


def _poses(r: KitchenRenderer, n: int, seed: int):
    """Camera centres anywhere in the room and at a few mm from box corners and faces, each
    with a random orientation."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(r.kitchen.room_lo, float), np.asarray(r.kitchen.room_hi, float)
    room = rng.uniform(lo + 50, hi - 50, size=(n, 3))
    corners = r._corners.reshape(-1, 3)
    near = corners[rng.integers(0, len(corners), n)] + rng.normal(0, 3.0, (n, 3))
    faces = r._box_lo[rng.integers(0, len(r._box_lo), n)] + rng.uniform(0, 1, (n, 3)) * (
        r._box_hi - r._box_lo)[rng.integers(0, len(r._box_lo), n)]
    centres = np.concatenate([room, near, faces])
    rotations = Rotation.random(len(centres), random_state=seed).as_matrix()
    return rotations, centres


def test_the_blocks_give_the_whole_image_cast_for_any_pose(renderer):
    whole = _whole_image(renderer)
    for R, c in zip(*_poses(renderer, 80, seed=3)):
        got, want = renderer._cast(R, c), whole._cast(R, c)
        for name, a, b in zip(("depth", "axis", "material", "rays"), got, want):
            np.testing.assert_array_equal(a, b, err_msg=f"{name} at centre {c}")


def test_a_box_behind_the_camera_is_not_cast_and_one_within_reach_is_cast_everywhere(renderer):
    r = renderer
    box = 0
    lo, hi = r._box_lo[box], r._box_hi[box]
    centre = (lo + hi) / 2
    # looking along +x from beyond the box's +x face: the box is wholly behind the camera
    c = centre.copy()
    c[0] = hi[0] + 500.0
    R = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])   # camera z = world +x
    r0, r1, c0, c1 = r._box_windows(R, c)[box]
    assert r0 >= r1 or c0 >= c1
    # the same view from 0.5 mm outside the face: within reach, so the whole image
    c[0] = hi[0] + 0.5
    assert tuple(r._box_windows(R, c)[box]) == (0, r.height, 0, r.width)
    # looking back at the box from 2 m: a block smaller than the image that holds every hit
    c[0] = hi[0] + 2000.0
    R_back = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])   # camera z = world -x
    r0, r1, c0, c1 = r._box_windows(R_back, c)[box]
    assert 0 <= r0 < r1 <= r.height and 0 <= c0 < c1 <= r.width
    assert (r1 - r0) * (c1 - c0) < r.height * r.width
