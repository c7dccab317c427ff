"""Two-view geometry of the visual predictors: relative pose from matches, lifting, PnP.

* :func:`essential_relative_pose`: the rotation and unit translation between two views from
  pixel matches (essential matrix, MAGSAC via OpenCV's USAC, then ``recoverPose``);
* :func:`lift_points`: pixels of frame ``i`` with a depth map to 3-D points of its camera;
* :func:`solve_pnp`: the pose of frame ``i + k`` from those points and their matches.

Pixel coordinates put the centre of the top-left pixel at (0.5, 0.5) (COLMAP, the renderer,
:data:`PIXEL_OFFSET`).
"""

from __future__ import annotations

from egocp._extras import needs

needs("cv2", extra="vision", what="egocp.predictors.two_view")   # one line naming the extra, not a bare error

from dataclasses import dataclass

import cv2
import numpy as np

from egocp.data.model import Camera

__all__ = ["TwoViewGeometry", "essential_relative_pose", "lift_points", "solve_pnp", "PIXEL_OFFSET"]

#: Added to OpenCV/kornia keypoints (top-left pixel centre at 0) to reach the camera
#: convention of the renderer and COLMAP (centre of the top-left pixel at 0.5).
PIXEL_OFFSET = 0.5


@dataclass(frozen=True)
class TwoViewGeometry:
    """Relative pose of view ``b`` in view ``a`` (egocp convention) from matches.

    ``R`` (3, 3) is ``R_a^T R_b``; ``t`` (3,) the unit direction of ``R_a^T (c_b - c_a)``;
    ``n_inliers`` the matches consistent with the essential matrix (RANSAC inliers).
    """

    R: np.ndarray
    t: np.ndarray
    n_inliers: int


def _undistort_to_pixels(pts: np.ndarray, K: np.ndarray, dist: np.ndarray | None) -> np.ndarray:
    import cv2

    if dist is None or not np.any(dist):
        return pts
    return cv2.undistortPoints(pts.reshape(-1, 1, 2), K, np.asarray(dist, np.float64), P=K).reshape(-1, 2)


def essential_relative_pose(pts_a, pts_b, camera: Camera | None = None, K=None, dist=None,
                            threshold: float = 1.0, confidence: float = 0.999,
                            max_iters: int = 10000, return_cause: bool = False):
    """Relative pose from matched pixels through the essential matrix.

    Points are undistorted with the OPENCV distortion (``cv2.undistortPoints``, mapped back
    to ideal pixels with ``P=K``), then ``cv2.findEssentialMat`` (``USAC_ACCURATE``,
    ``threshold`` in pixels) and ``cv2.recoverPose`` (chirality). The result is converted
    from OpenCV's ``x_b = R x_a + t`` to egocp's ``R_rel = R_a^T R_b`` and the direction of
    the centre of ``b`` seen from ``a`` (see the module docstring).

    Parameters
    ----------
    pts_a, pts_b : array_like, shape (M, 2)
        Matched pixel coordinates (top-left pixel centre at 0.5).
    camera : Camera, optional
        Gives ``K`` and ``dist``; or pass them directly.
    threshold : float
        RANSAC threshold in pixels.
    return_cause : bool
        Also return why no geometry was found.

    Returns
    -------
    TwoViewGeometry or None
        ``None`` when fewer than 5 matches are given or no essential matrix is found.
    cause : str
        Only with ``return_cause``: ``""`` on success, else ``"few_matches"`` (under 5
        matches), ``"degenerate"`` (OpenCV raised, no finite essential matrix, or the
        recovered translation has zero length) or ``"few_inliers"`` (under 5 RANSAC inliers).
    """
    import cv2

    if camera is not None:
        K, dist = camera.K, camera.dist
    if K is None:
        raise ValueError("essential_relative_pose: need a camera or K")
    K = np.asarray(K, np.float64)
    pa = np.ascontiguousarray(np.asarray(pts_a, np.float64).reshape(-1, 2))
    pb = np.ascontiguousarray(np.asarray(pts_b, np.float64).reshape(-1, 2))
    if len(pa) != len(pb):
        raise ValueError(f"pts_a and pts_b: {len(pa)} and {len(pb)} points")

    def fail(cause: str):
        return (None, cause) if return_cause else None

    if len(pa) < 5:
        return fail("few_matches")
    ua, ub = _undistort_to_pixels(pa, K, dist), _undistort_to_pixels(pb, K, dist)
    try:
        E, mask = cv2.findEssentialMat(ua, ub, K, method=cv2.USAC_ACCURATE, prob=confidence,
                                       threshold=threshold, maxIters=int(max_iters))
    except cv2.error:
        return fail("degenerate")
    if E is None or E.shape[0] < 3 or mask is None or not np.all(np.isfinite(E[:3])):
        return fail("degenerate")
    inliers = mask.reshape(-1).astype(bool)
    n_inl = int(inliers.sum())
    if n_inl < 5:
        return fail("few_inliers")
    # chirality: of the four decompositions, the one with the most points in front of both
    # cameras. distanceThresh is in units of the (unit) baseline; OpenCV's default of 50
    # would reject every point of a short-baseline pair (a still head: 5 mm at 1 m) as
    # "at infinity" and leave the choice to chance.
    _, R_cv, t_cv, _, _ = cv2.recoverPose(E[:3], ua[inliers], ub[inliers], K, distanceThresh=1e9)
    t = -(R_cv.T @ t_cv.reshape(3))
    norm = np.linalg.norm(t)
    if not np.isfinite(norm) or norm == 0:
        return fail("degenerate")
    geometry = TwoViewGeometry(np.ascontiguousarray(R_cv.T), t / norm, n_inl)
    return (geometry, "") if return_cause else geometry


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of a (H, W) map at (x, y) in array coordinates; NaN outside."""
    H, W = img.shape
    x, y = pts[:, 0], pts[:, 1]
    ok = (x >= 0) & (y >= 0) & (x <= W - 1) & (y <= H - 1)
    xs, ys = np.clip(x, 0, W - 1), np.clip(y, 0, H - 1)
    x0, y0 = np.minimum(np.floor(xs).astype(int), W - 2), np.minimum(np.floor(ys).astype(int), H - 2)
    fx, fy = xs - x0, ys - y0
    v = (img[y0, x0] * (1 - fx) * (1 - fy) + img[y0, x0 + 1] * fx * (1 - fy)
         + img[y0 + 1, x0] * (1 - fx) * fy + img[y0 + 1, x0 + 1] * fx * fy)
    return np.where(ok, v, np.nan)


def _edge_strength(depth: np.ndarray) -> np.ndarray:
    """Occlusion-edge strength (H, W): relative second differences of inverse depth.

    Inverse depth is affine in the pixel coordinates on a plane, so
    ``(|Δ²_x ρ| + |Δ²_y ρ|) / ρ`` (``ρ = 1 / z``, after a 5x5 median filter against per-pixel
    noise) is 0 on planar surfaces however slanted, and about the relative depth jump at an
    occlusion edge or a crease; dilated by 3x3 so both sides of an edge are marked.
    Invalid depth (non-finite or <= 0) is infinite.
    """
    ok = np.isfinite(depth) & (depth > 0)
    inv = np.where(ok, 1.0 / np.where(ok, depth, 1.0), 0.0).astype(np.float32)
    inv = cv2.medianBlur(inv, 5)
    p = np.pad(inv, 1, mode="edge")
    dxx = np.abs(p[1:-1, :-2] - 2 * p[1:-1, 1:-1] + p[1:-1, 2:])
    dyy = np.abs(p[:-2, 1:-1] - 2 * p[1:-1, 1:-1] + p[2:, 1:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(inv > 0, (dxx + dyy) / inv, np.inf).astype(np.float32)
    e = cv2.dilate(np.where(ok, e, np.inf).astype(np.float32), np.ones((3, 3), np.uint8))
    return e


def lift_points(pts: np.ndarray, depth: np.ndarray, K: np.ndarray, dist=None, edge_tol: float = 0.05,
                edge_map: np.ndarray | None = None):
    """Back-project pixels to 3-D camera coordinates with a z-depth map.

    Parameters
    ----------
    pts : (M, 2) float
        Pixel positions in the intrinsics' convention (top-left pixel centre at (0.5, 0.5));
        depth is sampled bilinearly at ``pts - 0.5`` (array coordinates).
    depth : (H, W) float
        z-depth along the optical axis.
    K : (3, 3), dist : (4,) or None
        Intrinsics and OPENCV distortion (rays through undistorted points).
    edge_tol : float
        Points whose 3x3 depth neighbourhood varies by more than this fraction are dropped
        (bilinear depth across an occlusion edge is wrong).
    edge_map : (H, W), optional
        Precomputed :func:`_edge_strength` of ``depth``.

    Returns
    -------
    X : (M', 3) float64
        Points in the camera frame, in the depth's units.
    keep : (M,) bool
        Which input points were lifted.
    """
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 3)), np.zeros(0, bool)
    arr = pts - PIXEL_OFFSET
    depth = np.asarray(depth, np.float64)
    ok = np.isfinite(depth) & (depth > 0)
    # interpolate inverse depth: exact on planes (depth itself is not affine in pixels)
    inv = _bilinear(np.where(ok, 1.0 / np.where(ok, depth, 1.0), np.nan), arr)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = 1.0 / inv
    er = _edge_strength(depth) if edge_map is None else edge_map
    edge = _bilinear(np.where(np.isfinite(er), er, 1e9).astype(np.float64), arr)
    keep = np.isfinite(z) & (z > 0) & np.isfinite(edge) & (edge <= edge_tol)
    q = pts[keep]
    if dist is not None and np.any(np.asarray(dist) != 0):
        xn = cv2.undistortPoints(q.reshape(-1, 1, 2), K, np.asarray(dist, np.float64)).reshape(-1, 2)
    else:
        Kinv = np.linalg.inv(K)
        xn = q @ Kinv[:2, :2].T + Kinv[:2, 2]
    X = np.column_stack([xn * z[keep, None], z[keep]])
    return X, keep


def solve_pnp(X: np.ndarray, pts_b: np.ndarray, K: np.ndarray, dist=None, threshold: float = 1.5,
              confidence: float = 0.999, max_iters: int = 2000, seed: int = 0, refine: bool = True):
    """Robust PnP with OpenCV's USAC: the transform from the points' frame into camera ``b``.

    ``pts_b`` are pixels in ``K``'s convention. Uses the overload
    ``cv2.solvePnPRansac(objectPoints, imagePoints, cameraMatrix, distCoeffs, params=UsacParams())``
    (OpenCV >= 4.5; it has no ``flags`` argument), with a fixed random state for
    reproducibility, then ``cv2.solvePnPRefineLM`` on the inliers.

    Returns
    -------
    (R_ba (3, 3), t_ba (3,), inliers (I,) int) or None when PnP fails or has < 4 points.
    """
    if len(X) < 4:
        return None
    obj = np.ascontiguousarray(X, np.float64).reshape(-1, 1, 3)
    img = np.ascontiguousarray(pts_b, np.float64).reshape(-1, 1, 2)
    dist = np.zeros(4) if dist is None else np.asarray(dist, np.float64)
    params = cv2.UsacParams()
    params.threshold = float(threshold)
    params.confidence = float(confidence)
    params.maxIterations = int(max_iters)
    params.randomGeneratorState = int(seed)
    try:
        ok, _, rvec, tvec, inliers = cv2.solvePnPRansac(obj, img, K.astype(np.float64), dist, params=params)
    except cv2.error:
        return None
    if not ok or inliers is None or len(inliers) < 4:
        return None
    inl = np.asarray(inliers).ravel().astype(int)
    if refine and len(inl) >= 6:
        try:
            rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], K.astype(np.float64), dist, rvec, tvec)
        except cv2.error:
            pass
    R, _ = cv2.Rodrigues(rvec)
    return R, np.asarray(tvec, np.float64).ravel(), inl
