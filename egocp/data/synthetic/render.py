"""A small ray caster for the synthetic kitchen: RGB and metric depth per frame.

Every pixel's ray is intersected with the room (the inside of a box) and with each piece
of furniture (slab test), the nearest hit is textured by its material and lit by a ceiling
lamp (Lambert plus a Blinn-Phong highlight on shiny materials, so highlights move with the
camera). Then the camera's own effects: motion blur along the image motion during the
exposure, a frame-varying exposure gain with flicker, and gain-dependent sensor noise.

Everything runs in float32 numpy on one core; the per-frame random numbers come from a
generator seeded by ``(seed, video index, frame)``, so a frame renders identically however
often and in whatever order it is asked for.

Units: millimetres for geometry and depth (z-depth along the optical axis), pixels for
images, frames for time.
"""

from __future__ import annotations

from egocp._extras import needs

needs("cv2", extra="vision", what="egocp.data.synthetic (the synthetic renderer)")   # one line naming the extra, not a bare error

from dataclasses import dataclass

import cv2
import numpy as np

from egocp.data.synthetic.scene import Kitchen
from egocp.data.synthetic.textures import MATERIALS, TILE, make_texture

__all__ = ["RenderSettings", "KitchenRenderer", "exposure_gain"]


@dataclass(frozen=True)
class RenderSettings:
    """Camera effects.

    Attributes
    ----------
    exposure : fraction of the frame interval the shutter is open (motion-blur length).
    gain_sigma : size of the slow exposure-gain changes (log scale).
    flicker : relative amplitude of the mains flicker.
    noise : sensor noise standard deviation at unit gain (fraction of full scale).
    blur : whether to apply motion blur.
    """

    exposure: float = 0.45
    gain_sigma: float = 0.25
    flicker: float = 0.04
    noise: float = 0.012
    blur: bool = True


def exposure_gain(frame: np.ndarray | int, seed: int, video_index: int, settings: RenderSettings) -> np.ndarray:
    """Exposure gain of frame numbers: slow auto-exposure drift plus mains flicker.

    A deterministic function of ``(seed, video_index, frame)``: sums of sinusoids with
    random periods (2-40 s at 30 fps) and phases, and an aliased 100 Hz flicker.
    """
    rng = np.random.default_rng([seed, video_index, 7])
    f = np.asarray(frame, dtype=np.float64)
    periods = rng.uniform(60, 1200, size=3)
    phases = rng.uniform(0, 2 * np.pi, size=3)
    slow = sum(np.sin(2 * np.pi * f / p + ph) for p, ph in zip(periods, phases)) / np.sqrt(1.5)
    flick = settings.flicker * np.sin(2 * np.pi * f * (100.0 / 30.0) % (2 * np.pi) + phases[0])
    return np.exp(settings.gain_sigma * slow) * (1 + flick)


#: Pixels added on every side of a box's projected bounding rectangle (:meth:`KitchenRenderer._box_windows`):
#: float32 rounding moves a silhouette by far less than a pixel.
_WINDOW_MARGIN_PX = 2.0
#: How far in front of the camera (z-depth, mm) every hit lies unless the camera is within
#: reach of the box (:meth:`KitchenRenderer._box_windows`; then the block is the whole image).
_NEAR_MM = 1.0
#: The twelve edges of a box as pairs of corner indices (bit ``a`` of an index: the high side
#: along axis ``a``).
_BOX_EDGES = np.array([(i, i | 1 << a) for a in range(3) for i in range(8) if not i >> a & 1])


def _pick(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``v[axis[i], i]`` for a (3, P) array, without fancy-index overhead."""
    return np.where(axis == 0, v[0], np.where(axis == 1, v[1], v[2]))


class KitchenRenderer:
    """Render frames of a :class:`~egocp.data.synthetic.scene.Kitchen`.

    Parameters
    ----------
    kitchen : Kitchen
    width, height : int
        Image size (pixels).
    K : array_like (3, 3)
        Pinhole intrinsics (pixels).
    settings : RenderSettings
    seed : int
        Seed of the per-frame noise (textures use ``kitchen.texture_seed``).
    """

    def __init__(self, kitchen: Kitchen, width: int, height: int, K, settings: RenderSettings = RenderSettings(),
                 seed: int = 0):
        self.kitchen, self.width, self.height = kitchen, int(width), int(height)
        self.K = np.asarray(K, dtype=np.float64)
        self.settings, self.seed = settings, int(seed)
        u, v = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        pix = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=0)
        self._rays_cam = (np.linalg.inv(self.K) @ pix).astype(np.float32)  # (3, P), z = 1
        names = kitchen.materials()
        self._mat_index = {n: i for i, n in enumerate(names)}
        self._tex = np.stack([make_texture(n, kitchen.texture_seed) for n in names])  # (M, T, T, 3)
        self._tex_flat = self._tex.reshape(-1, 3)
        self._scale = np.array([MATERIALS[n].scale for n in names], np.float32)
        self._spec = np.array([MATERIALS[n].specular for n in names], np.float32)
        self._shine = np.array([MATERIALS[n].shininess for n in names], np.float32)
        # the boxes in float64 (their pixel blocks) and float32 (the slab test, as the rays)
        self._box_lo = np.array([b.lo for b in kitchen.boxes], float).reshape(-1, 3)
        self._box_hi = np.array([b.hi for b in kitchen.boxes], float).reshape(-1, 3)
        self._lo, self._hi = self._box_lo.astype(np.float32), self._box_hi.astype(np.float32)
        # every box's eight corners (B, 8, 3) mm, for the pixel block that can see it
        pick = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], bool)   # (8, 3)
        self._corners = np.where(pick[None], self._box_hi[:, None, :], self._box_lo[:, None, :])
        # the longest pixel ray with unit z-depth: a hit at distance r lies at z-depth >= r / this
        self._max_ray_norm = float(np.sqrt((self._rays_cam.astype(float) ** 2).sum(0)).max())
        self._side = np.array([self._mat_index[b.side] for b in kitchen.boxes])
        self._top = np.array([self._mat_index[b.top] for b in kitchen.boxes])
        f = kitchen.room_faces
        # room face materials indexed by (axis, positive side): x- west, x+ east, ...
        self._room_mat = np.array([[self._mat_index[f["west"]], self._mat_index[f["east"]]],
                                   [self._mat_index[f["south"]], self._mat_index[f["north"]]],
                                   [self._mat_index[f["floor"]], self._mat_index[f["ceiling"]]]])
        lo, hi = np.array(kitchen.room_lo, np.float32), np.array(kitchen.room_hi, np.float32)
        self._room_lo, self._room_hi = lo, hi
        self._light = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] - 100], np.float32)

    # geometry ---------------------------------------------------------------------------
    def _box_windows(self, R: np.ndarray, c: np.ndarray) -> np.ndarray:
        """The pixel block whose rays can hit each box: ``(B, 4)`` int rows ``(r0, r1, c0, c1)``
        (rows ``r0:r1``, columns ``c0:c1``; empty where no ray can hit the box).

        Every hit lies at least :data:`_NEAR_MM` in front of the camera unless the camera is
        within reach of the box (then its block is the whole image). So the box's part in front
        of that plane, a convex polytope whose vertices are the box's corners there and the
        points where its edges cross the plane, holds every hit; its image lies inside the
        bounding rectangle of those vertices' projections (a perspective image of a convex body
        is convex), and rays through pixels outside that rectangle, widened by
        :data:`_WINDOW_MARGIN_PX`, cannot hit the box. The hits inside a block are computed
        exactly as on the whole image, so the render does not change.
        """
        H, W = self.height, self.width
        gap = np.maximum(np.maximum(self._box_lo - c, c - self._box_hi), 0.0)      # (B, 3) mm
        near = np.sqrt((gap * gap).sum(1)) <= _NEAR_MM * self._max_ray_norm
        cam = (self._corners - c) @ R                       # (B, 8, 3): R.T @ (X - c) per corner
        front = cam[..., 2] >= _NEAR_MM
        a, e = cam[:, _BOX_EDGES[:, 0]], cam[:, _BOX_EDGES[:, 1]]                 # (B, 12, 3)
        cross = front[:, _BOX_EDGES[:, 0]] != front[:, _BOX_EDGES[:, 1]]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(cross, (_NEAR_MM - a[..., 2]) / (e[..., 2] - a[..., 2]), 0.0)
        points = np.concatenate([cam, a + s[..., None] * (e - a)], axis=1)           # (B, 20, 3)
        valid = np.concatenate([front, cross], axis=1)
        z = np.where(valid, points[..., 2], 1.0)
        uv = (points @ self.K.T)[..., :2] / z[..., None]    # pixel coordinates, centres at j + 0.5
        big = float(max(H, W) + 1)
        lo_uv = np.clip(np.where(valid[..., None], uv, np.inf).min(1) - _WINDOW_MARGIN_PX - 0.5, -1.0, big)
        hi_uv = np.clip(np.where(valid[..., None], uv, -np.inf).max(1) + _WINDOW_MARGIN_PX - 0.5, -1.0, big)
        out = np.empty((len(cam), 4), np.int64)
        out[:, 0] = np.maximum(0, np.floor(lo_uv[:, 1]))
        out[:, 1] = np.minimum(H, np.ceil(hi_uv[:, 1]) + 1)
        out[:, 2] = np.maximum(0, np.floor(lo_uv[:, 0]))
        out[:, 3] = np.minimum(W, np.ceil(hi_uv[:, 0]) + 1)
        out[~valid.any(1)] = 0
        out[near] = (0, H, 0, W)
        return out

    def _cast(self, R: np.ndarray, c: np.ndarray):
        """Nearest hit per pixel: z-depth t (P,), hit axis (P,), material (P,), ray dirs (3, P)."""
        H, W = self.height, self.width
        d = (R.astype(np.float32) @ self._rays_cam)  # world directions with unit camera z
        o = c.astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
        # room: the exit distance along each axis, nearest of the three
        t_best = np.full(d.shape[1], np.inf, np.float32)
        axis = np.zeros(d.shape[1], np.int64)
        for a in range(3):
            ta = np.where(d[a] > 0, (self._room_hi[a] - o[a]) * inv[a],
                          np.where(d[a] < 0, (self._room_lo[a] - o[a]) * inv[a], np.inf))
            closer = ta < t_best
            t_best = np.where(closer, ta, t_best)
            axis[closer] = a
        positive = _pick(d, axis) > 0
        mat = self._room_mat[axis, positive.astype(np.int64)]
        # furniture: slab test on the pixels that can see each box; a box face hit replaces
        # the room (or an earlier box) if nearer
        inv_img, dz_img = inv.reshape(3, H, W), d[2].reshape(H, W)
        t_img, axis_img, mat_img = t_best.reshape(H, W), axis.reshape(H, W), mat.reshape(H, W)
        windows = self._box_windows(R, c)
        for b in range(len(self._lo)):
            r0, r1, c0, c1 = windows[b]
            if r0 >= r1 or c0 >= c1:
                continue
            rows, cols = slice(r0, r1), slice(c0, c1)
            inv_b = inv_img[:, rows, cols]
            t_block = t_img[rows, cols]
            tmin = []
            t_far = None
            for a in range(3):
                t1 = (self._lo[b, a] - o[a]) * inv_b[a]
                t2 = (self._hi[b, a] - o[a]) * inv_b[a]
                tmin.append(np.minimum(t1, t2))
                far = np.maximum(t1, t2)
                t_far = far if t_far is None else np.minimum(t_far, far)
            t_near = np.maximum(np.maximum(tmin[0], tmin[1]), tmin[2])
            hit = (t_near <= t_far) & (t_near > 0) & (t_near < t_block)
            if not hit.any():
                continue
            tn = t_near[hit]
            na = np.where(tmin[2][hit] >= tn, 2, np.where(tmin[1][hit] >= tn, 1, 0))
            t_block[hit] = tn                               # views: these write into t_best, axis, mat
            axis_img[rows, cols][hit] = na
            top = (na == 2) & (dz_img[rows, cols][hit] < 0)
            mat_img[rows, cols][hit] = np.where(top, self._top[b], self._side[b])
        return t_best, axis, mat, d

    def render(self, R: np.ndarray, c: np.ndarray, video_index: int = 0, frame: int = 0,
               R_prev: np.ndarray | None = None, c_prev: np.ndarray | None = None,
               with_depth: bool = True):
        """Render one frame.

        Parameters
        ----------
        R : (3, 3) camera-to-world rotation.
        c : (3,) camera centre (mm).
        video_index, frame : int
            Key of the frame's noise and exposure.
        R_prev, c_prev : pose one frame earlier (or later), for motion blur; no blur if None.

        Returns
        -------
        rgb : numpy.ndarray (H, W, 3) uint8
        depth : numpy.ndarray (H, W) float32, z-depth in mm (only if ``with_depth``)
        """
        H, W = self.height, self.width
        t, axis, mat, d = self._cast(np.asarray(R, float), np.asarray(c, float))
        p = c.astype(np.float32)[:, None] + d * t  # hit points (3, P)
        # texture coordinates: the two in-plane axes of the hit face
        scale = self._scale[mat]
        u_coord = np.where(axis == 0, p[1], p[0])
        v_coord = np.where(axis == 2, p[1], p[2])
        ui = (u_coord / scale).astype(np.int64) % TILE
        vi = (v_coord / scale).astype(np.int64) % TILE
        albedo = np.take(self._tex_flat, (mat * TILE + vi) * TILE + ui, axis=0)  # (P, 3)
        # lighting: the normal faces the camera along the hit axis
        sign = -np.sign(_pick(d, axis))
        to_light = self._light[:, None] - p
        dist = np.sqrt((to_light * to_light).sum(0)) + 1e-3
        lam = np.clip(_pick(to_light, axis) * sign / dist, 0, 1)
        shade = 0.35 + 0.75 * lam * (1.6e3 / (1.6e3 + 0.25 * dist))
        img = albedo * shade[:, None]
        # Blinn-Phong highlight, computed on every pixel: a matte material's specular weight is
        # 0, so it adds exactly 0 there (cheaper than gathering the shiny pixels)
        spec = self._spec[mat]
        if spec.any():
            view = -d / np.sqrt((d * d).sum(0))
            half = to_light / dist + view
            half /= np.sqrt((half * half).sum(0)) + 1e-6
            n_dot_h = np.clip(_pick(half, axis) * sign, 0, 1)
            img += (spec * n_dot_h ** self._shine[mat])[:, None]
        img = img.reshape(H, W, 3)
        if self.settings.blur and R_prev is not None:
            img = self._motion_blur(img, t.reshape(H, W), np.asarray(R, float), np.asarray(c, float),
                                    np.asarray(R_prev, float), np.asarray(c_prev, float))
        rng = np.random.default_rng([self.seed, int(video_index), int(frame)])
        gain = float(exposure_gain(frame, self.seed, video_index, self.settings))
        img *= gain
        img += rng.standard_normal(img.shape, dtype=np.float32) * (self.settings.noise * max(gain, 0.5))
        rgb = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
        if with_depth:
            return rgb, t.reshape(H, W).astype(np.float32)
        return rgb

    def _motion_blur(self, img, depth, R, c, R_prev, c_prev):
        """Blur along the image motion of the central point during the exposure."""
        H, W = self.height, self.width
        z = float(np.median(depth[H // 3: 2 * H // 3, W // 3: 2 * W // 3]))
        centre = np.array([W / 2, H / 2, 1.0])
        X = c + R @ (np.linalg.solve(self.K, centre) * z)  # world point seen at the centre
        x_prev = self.K @ (R_prev.T @ (X - c_prev))
        if x_prev[2] <= 1e-6:
            return img
        shift = (x_prev[:2] / x_prev[2] - centre[:2]) * self.settings.exposure
        length = float(np.hypot(*shift))
        if length < 0.75:
            return img
        n = int(min(np.ceil(length), 31)) | 1
        kernel = np.zeros((n, n), np.float32)
        half = n // 2
        direction = shift / length
        for s in np.linspace(-0.5, 0.5, 2 * n):
            x, y = half + s * min(length, n - 1) * direction
            kernel[int(round(y)), int(round(x))] += 1.0
        kernel /= kernel.sum()
        return cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT)
