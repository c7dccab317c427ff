"""Pose-level split conformal prediction: :class:`PoseCP`.

:class:`egocp.conformal.SplitCP` works on scores; :class:`PoseCP` works on poses. It
remembers the score kind and its weights (as MAPIE's and crepes' estimators remember their
non-conformity function), so a user calibrates on ``(true, pred)`` pose pairs and then asks
whether poses are covered, whether candidate poses lie in a predicted pose's region, and how
large the region is in degrees and scene units, without restating how the score was built.

The region around a predicted pose ``T_hat`` is ``{T : score(T, T_hat) <= radius}`` with the
radius from split CP (``q_hat``; ``q_hat * sigma`` for normalized CP; the bin's ``q_hat``
for Mondrian CP). For exchangeable calibration and test pairs and fixed weights, at least
``1 - alpha`` of test true poses lie in their regions on average.

============  =============================================================  ================
score         ``score(T, T_hat)``                                            region extents
============  =============================================================  ================
geodesic      ``sqrt(w_rot theta^2 + w_trans ||c - c_hat||^2)``              degrees, units
chordal       ``sqrt(w_rot ||R - R_hat||_F^2 + w_trans ||c - c_hat||^2)``    degrees, units
vector        ``sqrt(w_rot ||q - q_hat||^2 + w_trans ||t - t_hat||^2)``      none (refused)
============  =============================================================  ================

``theta`` is the rotation angle in radians, ``c`` the camera centre (scene units), ``q, t``
the stored world-to-camera quaternion and translation (see :mod:`egocp.geometry.scores`).

The balanced weight (``w_rot="balanced"``) is fitted in :meth:`PoseCP.calibrate` on the
calibration pairs only; test pairs never choose the score.

A ball bounds one mixed score, so its extents in :meth:`PoseCP.region_size` are each for an
exact other part ("this rotation with an exact centre, or this centre error with an exact
rotation"). For two bounds that hold together, "rotation <= X deg and centre <= Y units", as
``evo_ape`` users read errors, use :class:`egocp.BoxCP` (:mod:`egocp.conformal.box`): one
threshold on ``max(theta / m_rot, ||c - c_hat|| / m_trans)`` with the calibration medians.

Adaptive regions: ``PoseCP(difficulty=...)`` takes a difficulty object of
:mod:`egocp.difficulty.adaptive` (as crepes' ``WrapRegressor.calibrate`` takes a
``DifficultyEstimator`` or a ``MondrianCategorizer``), fits it on the first ``fit_fraction`` of
the calibration pairs in time and calibrates on the rest, so that a user passes the frames'
difficulty inputs instead of sigma or bins.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

import copy

from egocp.conformal import RegionSize, SplitCP, min_calibration_size
from egocp.geometry import SCORE_KINDS, Poses, balanced_rotation_weight, rotation_angle, score
from egocp.geometry.validation import check_alpha

__all__ = ["PoseCP", "balanced_weight"]


def balanced_weight(true: Poses, pred: Poses, kind: str = "geodesic", w_trans: float = 1.0) -> tuple[float, float]:
    """The balanced rotation weight of a score, fitted on calibration pose pairs.

    ``w_rot = w_trans * l^2`` with ``l`` = median translation part / median rotation part
    of the pairs' errors (:func:`egocp.geometry.balanced_rotation_weight`): for ``geodesic``
    the centre distance and the rotation angle (radians), for ``chordal`` and ``vector`` the
    score's own two parts. Give it the calibration pairs only: test pairs must not choose the
    score.

    Parameters
    ----------
    true, pred : Poses, length N
        Calibration pairs (ground truth, estimate).
    kind : {"geodesic", "chordal", "vector"}
    w_trans : float
        The translation weight the score uses (> 0).

    Returns
    -------
    w_rot, length_scale : float, float
        The weight and ``l`` (translation units per radian for ``geodesic``).

    Raises
    ------
    ValueError
        ``w_rot='balanced': cannot fit ...`` where a median part is 0 or an input is bad.
    """
    if kind == "geodesic":
        rot = rotation_angle(true.R, pred.R, check=False)
        trans = np.linalg.norm(true.c - pred.c, axis=1)
    else:  # the score's own parts: ||R - R_hat||_F or ||q - q_hat||, and its translation part
        rot = score(true, pred, kind, w_rot=1.0, w_trans=0.0)
        trans = score(true, pred, kind, w_rot=0.0, w_trans=1.0)
    try:
        l2 = balanced_rotation_weight(rot, trans)
    except ValueError as exc:
        raise ValueError(f"w_rot='balanced': cannot fit the weight on the calibration pairs: {exc}") from None
    return w_trans * l2, math.sqrt(l2)


def _check_weight(w, name: str) -> float:
    if isinstance(w, (bool, np.bool_)):
        raise ValueError(f"{name}: expected a non-negative number, got {w!r}")
    try:
        v = float(w)
    except (TypeError, ValueError):
        extra = " or 'balanced'" if name == "w_rot" else ""
        raise ValueError(f"{name}: expected a finite number >= 0{extra}, got {w!r}") from None
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name}: must be finite and >= 0, got {w!r}")
    return v


def _as_poses(x, name: str) -> Poses:
    if isinstance(x, Poses):
        return x
    if hasattr(x, "poses") and hasattr(x, "timestamps"):
        raise ValueError(
            f"{name}: got a {type(x).__name__} (timestamped poses); PoseCP takes "
            "egocp.geometry.Poses pairs: pair the two trajectories by timestamp first, "
            "ia, ib = egocp.data.associate(est.timestamps, gt.timestamps, 0.02), and pass "
            "gt.poses[ib], est.poses[ia]")
    raise ValueError(f"{name}: expected egocp.geometry.Poses (camera-to-world R (N, 3, 3), "
                     f"c (N, 3)), got {type(x).__name__}")


class PoseCP:
    """Split conformal prediction regions for camera poses on SE(3).

    Parameters
    ----------
    alpha : float, default 0.1
        Target miscoverage in the open interval (0, 1): at least ``1 - alpha`` of
        exchangeable test poses are covered. Read exactly from the decimal written.
    score : {"geodesic", "chordal", "vector"}, default "geodesic"
        The non-conformity score (see the module table and :func:`egocp.geometry.score`).
    w_rot : float >= 0 or "balanced", default 1.0
        Weight of the squared rotation part (``theta^2`` in rad^2 for ``geodesic``,
        ``||R - R_hat||_F^2`` for ``chordal``, ``||q - q_hat||^2`` for ``vector``).
        ``"balanced"``: fitted in :meth:`calibrate` on the calibration pairs only as
        ``w_trans * l^2`` with ``l`` = median translation part / median rotation part of
        those pairs, so that a median rotation error adds as much to the score as a median
        translation error. For ``geodesic`` with the default ``w_trans = 1`` this is
        :func:`egocp.geometry.balanced_rotation_weight` of the calibration rotation angles
        (radians) and centre errors: ``l^2`` in scene units^2 per rad^2.
    w_trans : float >= 0, default 1.0
        Weight of the squared translation part (camera centres, scene units^2; for
        ``vector`` the world-to-camera translations).
    difficulty : difficulty object, optional
        An adaptive region (:mod:`egocp.difficulty.adaptive`): :class:`AffineSpeedSigma`
        (normalized CP, sigma affine in the causal speed), :class:`KinematicModelSigma`
        (sigma from a regression on causal kinematic features; scikit-learn) or
        :class:`MondrianBins` (Mondrian CP on speed bins), or any object with ``fit(inputs,
        scores)``, ``apply(inputs)`` and ``output`` ``"sigma"`` or ``"bins"``. A copy is fitted
        in :meth:`calibrate` on the fitting part of the calibration pairs (``difficulty_``);
        then every method takes ``difficulty_inputs=`` (the frames' inputs,
        ``difficulty.inputs(est_times, est_poses, at=pair_times)``) in place of ``sigma`` or
        ``bins``. None: standard CP (or ``sigma=`` / ``bins=`` given by hand).
    fit_fraction : float in (0, 1), default 0.5
        With ``difficulty``: the share of the calibration pairs, the first in time, that fits
        it; only the rest (the calibrating part) sets the threshold, so it stays exchangeable
        with the test pairs (:func:`egocp.difficulty.adaptive.fitting_split`).

    Attributes
    ----------
    w_rot_ : float
        The rotation weight used (``w_rot`` itself or the fitted balanced weight).
    w_trans_ : float
        The translation weight used.
    length_scale_ : float or None
        ``l`` of the balanced weight (scene units per radian for ``geodesic``); None for a
        fixed ``w_rot``.
    n_cal_ : int
        Number of calibration pairs that set the threshold (with ``difficulty``: the
        calibrating part only).
    calibration_scores_ : numpy.ndarray, shape (n_cal,)
        Their scores in score units (before any division by ``sigma``).
    difficulty_ : difficulty object or None
        The fitted copy of ``difficulty``.
    fit_index_, cal_index_ : numpy.ndarray of int
        With ``difficulty``: which calibration pairs (indices into ``true, pred``) fitted it
        and which calibrated; ``n_fit_`` how many fitted. Without: ``fit_index_`` is empty.
    mode_ : str
        ``"standard"``, ``"normalized"``, ``"mondrian"`` or ``"mondrian-normalized"``.
    threshold_ : float or dict
        ``q_hat``: the radius in score units (standard CP), in units of ``score / sigma``
        (normalized CP; the radius of a frame is ``q_hat * sigma``), or a dict
        ``{bin label: q_hat}`` (Mondrian CP). ``inf`` where the calibration set (or bin)
        is too small for ``alpha``.
    split_cp_ : egocp.conformal.SplitCP
        The score-level conformal predictor underneath.

    See Also
    --------
    egocp.BoxCP : rotation and centre bounds that hold jointly (the box region).

    Notes
    -----
    With a fixed ``w_rot`` the guarantee is exact: mean coverage over exchangeable splits
    lies in ``[1 - alpha, 1 - alpha + 1 / (n_cal + 1))``. The balanced weight is itself a
    function of the calibration pairs (not of the test pair), which makes the calibration
    scores very slightly non-exchangeable with the test score; it is a median, so one pair
    moves it little, and the coverage stays at ``1 - alpha`` up to that small effect
    (checked by the tests). Fit it on a separate split and pass the number for an exact
    guarantee.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> rng = np.random.default_rng(0)
    >>> true = Poses(Rotation.random(1000, random_state=1).as_matrix(), rng.normal(size=(1000, 3)))
    >>> noise = Rotation.from_rotvec(rng.normal(scale=0.05, size=(1000, 3))).as_matrix()
    >>> pred = Poses(true.R @ noise, true.c + rng.normal(scale=0.1, size=(1000, 3)))
    >>> pcp = PoseCP(alpha=0.1, w_rot="balanced").calibrate(true[:500], pred[:500])
    >>> pcp
    PoseCP(alpha=0.1, score='geodesic', w_rot='balanced', w_trans=1.0; standard, n_cal=500, w_rot_=3.76, threshold_=0.32)
    >>> region = pcp.region_size()           # degrees; scene units
    >>> round(float(region.rotation_deg), 1), round(float(region.translation), 2)
    (9.4, 0.32)
    >>> float(pcp.covers(true[500:], pred[500:]).mean())
    0.916

    An adaptive region: the difficulty inputs are the estimate's causal speed at each pair's
    time (from the estimate's poses and timestamps only); the first half of the calibration
    pairs in time fits sigma, the second half calibrates.

    >>> from egocp.difficulty.adaptive import AffineSpeedSigma
    >>> times = np.arange(1000) / 30.0
    >>> d = AffineSpeedSigma()
    >>> speed = d.inputs(times, pred)                       # (1000,) rad/s, NaN at the first pose
    >>> acp = PoseCP(alpha=0.1, difficulty=d).calibrate(true[:500], pred[:500], difficulty_inputs=speed[:500])
    >>> acp.n_fit_, acp.n_cal_
    (250, 250)
    >>> acp.region_size(difficulty_inputs=speed[500:]).rotation_deg.shape   # one region per frame
    (500,)
    """

    def __init__(self, alpha=0.1, score: str = "geodesic", w_rot=1.0, w_trans=1.0, difficulty=None,
                 fit_fraction=0.5):
        self.alpha = alpha
        self.score = score
        self.w_rot = w_rot
        self.w_trans = w_trans
        self.difficulty = difficulty
        self.fit_fraction = fit_fraction
        self._check_params()

    # parameters ---------------------------------------------------------------------
    def _check_params(self) -> tuple[float | None, float]:
        """Validate the constructor arguments; return (fixed w_rot or None, w_trans)."""
        check_alpha(self.alpha)
        if not isinstance(self.score, str) or self.score not in SCORE_KINDS:
            raise ValueError(f"score: expected one of {SCORE_KINDS}, got {self.score!r}")
        if isinstance(self.w_rot, str):
            if self.w_rot != "balanced":
                raise ValueError(f"w_rot: expected a finite number >= 0 or 'balanced', got {self.w_rot!r}")
            w_rot = None
        else:
            w_rot = _check_weight(self.w_rot, "w_rot")
        w_trans = _check_weight(self.w_trans, "w_trans")
        if w_trans == 0 and (w_rot is None or w_rot == 0):
            why = ("w_rot='balanced' balances rotation against the translation weight, which is 0"
                   if w_rot is None else "both are 0, so every score would be 0")
            raise ValueError(f"w_rot, w_trans: need a positive weight ({why})")
        if self.difficulty is not None:
            d = self.difficulty
            if not (callable(getattr(d, "fit", None)) and callable(getattr(d, "apply", None))
                    and getattr(d, "output", None) in ("sigma", "bins")):
                raise ValueError(f"difficulty: expected a difficulty object (fit, apply, output 'sigma' or "
                                 f"'bins'; egocp.difficulty.adaptive), got {type(d).__name__}")
            from egocp.difficulty.adaptive import _fraction

            _fraction(self.fit_fraction)
        return w_rot, w_trans

    def __repr__(self) -> str:
        params = (f"alpha={self.alpha!r}, score={self.score!r}, w_rot={self.w_rot!r}, "
                  f"w_trans={self.w_trans!r}")
        if self.difficulty is not None:
            params += f", difficulty={type(self.difficulty).__name__}, fit_fraction={self.fit_fraction!r}"
        if not self._fitted():
            return f"PoseCP({params}; not calibrated)"
        if isinstance(self.threshold_, dict):
            q = f"{len(self.threshold_)} bins"
        else:
            q = f"threshold_={self.threshold_:.3g}"
        return f"PoseCP({params}; {self.mode_}, n_cal={self.n_cal_}, w_rot_={self.w_rot_:.3g}, {q})"

    def _fitted(self) -> bool:
        return hasattr(self, "split_cp_")

    def _check_fitted(self, method: str) -> None:
        if not self._fitted():
            raise RuntimeError(f"PoseCP.{method}: this PoseCP is not calibrated yet; "
                               "call calibrate(true, pred) first")

    # calibration --------------------------------------------------------------------
    def _balanced_weight(self, true: Poses, pred: Poses, w_trans: float) -> tuple[float, float]:
        return balanced_weight(true, pred, self.score, w_trans)

    def _resolve(self, sigma, bins, difficulty_inputs, fitted: bool = True):
        """``(sigma, bins)`` from the arguments, or from the difficulty object and its inputs
        (``fitted`` False: only check the arguments against the unfitted ``difficulty``)."""
        difficulty = self.difficulty_ if fitted else self.difficulty
        if difficulty is None:
            if difficulty_inputs is not None:
                raise ValueError("difficulty_inputs: given, but this PoseCP has no difficulty object "
                                 "(PoseCP(difficulty=...))")
            return sigma, bins
        if sigma is not None or bins is not None:
            raise ValueError("sigma, bins: this PoseCP computes them from its difficulty object; pass "
                             "difficulty_inputs= instead")
        if difficulty_inputs is None:
            raise ValueError("difficulty_inputs: required: this PoseCP has a difficulty object "
                             f"({type(difficulty).__name__}); pass the frames' inputs, "
                             "difficulty.inputs(est_times, est_poses, at=pair_times)")
        if not fitted:
            return None, None
        out = difficulty.apply(difficulty_inputs)
        return (out, None) if difficulty.output == "sigma" else (None, out)

    def calibrate(self, true, pred, sigma=None, bins=None, difficulty_inputs=None, times=None) -> "PoseCP":
        """Fit the weights (if balanced) and the threshold(s) on calibration pose pairs.

        Parameters
        ----------
        true : Poses, length N
            Ground-truth camera-to-world poses of the calibration frames.
        pred : Poses, length N
            The estimator's poses of the same frames, in the same order.
        sigma : array_like, shape (N,), optional
            Per-pair difficulty scale (finite, > 0), for normalized CP: calibrate on
            ``score / sigma``; a frame's radius is then ``q_hat * sigma``.
        bins : array_like, shape (N,), optional
            Per-pair bin labels (for example difficulty quartiles), for Mondrian CP: one
            threshold per label, each with the ``1 - alpha`` guarantee inside its bin.
        difficulty_inputs : array_like, shape (N,) or (N, F), optional
            With ``PoseCP(difficulty=...)`` (required then, and ``sigma``, ``bins`` not
            given): the pairs' difficulty inputs, ``difficulty.inputs(est_times, est_poses,
            at=pair_times)``. A copy of the difficulty object is fitted on the first
            ``fit_fraction`` of the pairs in time (their inputs and scores); the threshold
            comes from the others only.
        times : array_like, shape (N,), optional
            The pairs' times, which order them for the fitting part; default: the pairs are
            in time order.

        Returns
        -------
        PoseCP
            ``self``, calibrated.

        Raises
        ------
        ValueError
            For inputs that are not :class:`~egocp.geometry.Poses` (a ``Trajectory`` gets
            a note on pairing by timestamp), mismatched or zero lengths, and bad ``sigma``
            or ``bins``.

        Warns
        -----
        UserWarning
            Where ``N`` (or a Mondrian bin's count) is below ``ceil(1 / alpha) - 1``: the
            threshold is infinite and the region is the whole space. The warning says how
            many pairs are needed.
        """
        w_rot, w_trans = self._check_params()
        true, pred = _as_poses(true, "true"), _as_poses(pred, "pred")
        if len(true) != len(pred):
            raise ValueError(f"true, pred: mismatched lengths: true={len(true)}, pred={len(pred)}")
        if len(true) == 0:
            raise ValueError("true, pred: empty: calibration needs at least one pose pair")
        length_scale = None
        if w_rot is None:
            w_rot, length_scale = self._balanced_weight(true, pred, w_trans)
        s = score(true, pred, self.score, w_rot=w_rot, w_trans=w_trans)
        self.difficulty_ = None
        fit_idx, cal_idx = np.arange(0), np.arange(len(s))
        if self.difficulty is not None:
            self._resolve(sigma, bins, difficulty_inputs, fitted=False)   # checks the arguments
            from egocp.difficulty.adaptive import fitting_split

            x = np.asarray(difficulty_inputs)
            if len(x) != len(s):
                raise ValueError(f"difficulty_inputs: {len(x)} rows for {len(s)} calibration pairs")
            fit_idx, cal_idx = fitting_split(len(s), self.fit_fraction, times)
            self.difficulty_ = copy.deepcopy(self.difficulty).fit(x[fit_idx], s[fit_idx])
            sigma, bins = self._resolve(None, None, x[cal_idx])
        cp = SplitCP(self.alpha)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            cp.calibrate(s[cal_idx], sigma=sigma, bins=bins)
        for w in caught:  # the infinite-threshold notes are re-issued below, at the caller
            if "infinite" not in str(w.message):
                warnings.warn(w.message, w.category, stacklevel=2)

        self.w_rot_, self.w_trans_, self.length_scale_ = float(w_rot), float(w_trans), length_scale
        self.n_cal_ = len(cal_idx)
        self.calibration_scores_ = s[cal_idx]
        self.fit_index_, self.cal_index_, self.n_fit_ = fit_idx, cal_idx, len(fit_idx)
        self.mode_ = cp.mode_
        self.threshold_ = dict(cp.q_by_bin_) if cp.q_by_bin_ is not None else float(cp.q_hat_)
        self.split_cp_ = cp

        need = min_calibration_size(self.alpha)
        if isinstance(self.threshold_, dict):
            small = {b: cp.n_by_bin_[b] for b, q in self.threshold_.items() if math.isinf(q)}
            if small:
                listed = ", ".join(f"{b!r} ({m})" for b, m in small.items())
                warnings.warn(
                    f"PoseCP.calibrate: {len(small)} Mondrian bin(s) have too few calibration pairs "
                    f"for alpha={self.alpha}: {listed}; their threshold is infinite (the region is "
                    f"the whole space). Each bin needs at least {need} pairs (ceil(1/alpha) - 1).",
                    UserWarning, stacklevel=2)
        elif math.isinf(self.threshold_):
            warnings.warn(
                f"PoseCP.calibrate: n_cal={self.n_cal_} calibration pairs are too few for "
                f"alpha={self.alpha}; the threshold is infinite (the region is the whole space: "
                f"180 degrees, infinite translation). Need at least {need} pairs (ceil(1/alpha) - 1).",
                UserWarning, stacklevel=2)
        return self

    # scores and regions -------------------------------------------------------------
    def scores(self, true, pred) -> np.ndarray:
        """Scores of pose pairs with the fitted score kind and weights.

        Parameters
        ----------
        true, pred : Poses, length N
            Camera-to-world poses: the pose tested and the region's centre.

        Returns
        -------
        numpy.ndarray, shape (N,)
            Scores in score units (``w_rot_`` and ``w_trans_`` applied; not divided by
            ``sigma``).
        """
        self._check_fitted("scores")
        true, pred = _as_poses(true, "true"), _as_poses(pred, "pred")
        if len(true) != len(pred):
            raise ValueError(f"true, pred: mismatched lengths: true={len(true)}, pred={len(pred)}")
        return score(true, pred, self.score, w_rot=self.w_rot_, w_trans=self.w_trans_)

    def threshold(self, sigma=None, bins=None, difficulty_inputs=None) -> np.ndarray:
        """Region radius in score units, per frame.

        Parameters
        ----------
        sigma : array_like, shape (N,), optional
            Required exactly when calibrated with ``sigma``.
        bins : array_like, shape (N,), optional
            Required exactly when calibrated with ``bins`` (labels seen in calibration).
        difficulty_inputs : array_like, shape (N,) or (N, F), optional
            With a difficulty object: the frames' inputs (in place of ``sigma``, ``bins``).

        Returns
        -------
        numpy.ndarray, shape () for standard CP, else (N,)
            ``q_hat``, ``q_hat * sigma`` or the bins' ``q_hat``; ``inf`` where the
            calibration set (or bin) was too small for ``alpha``.
        """
        self._check_fitted("threshold")
        sigma, bins = self._resolve(sigma, bins, difficulty_inputs)
        return self.split_cp_.threshold(sigma=sigma, bins=bins)

    def covers(self, true, pred, sigma=None, bins=None, difficulty_inputs=None) -> np.ndarray:
        """Whether each true pose lies in the region around its predicted pose.

        Parameters
        ----------
        true, pred : Poses, length N
            Test ground-truth and predicted camera-to-world poses, paired by index.
        sigma, bins : array_like, shape (N,), optional
            The test frames' difficulty scales / bin labels, as in :meth:`calibrate`.
        difficulty_inputs : array_like, shape (N,) or (N, F), optional
            With a difficulty object: the test frames' inputs (in place of ``sigma``, ``bins``).

        Returns
        -------
        numpy.ndarray of bool, shape (N,)
            ``score(true[i], pred[i]) <= radius[i]``.
        """
        self._check_fitted("covers")
        sigma, bins = self._resolve(sigma, bins, difficulty_inputs)
        return self.split_cp_.covers(self.scores(true, pred), sigma=sigma, bins=bins)

    def contains(self, pred, candidates, sigma=None, bins=None, difficulty_inputs=None) -> np.ndarray:
        """Whether candidate poses lie in the region(s) centred at predicted pose(s).

        Shape rules (``N = len(pred)``, ``M = len(candidates)``):

        * ``N == 1``: one region, ``M`` candidates tested against it -> (M,);
          ``sigma``/``bins`` belong to the one prediction: a scalar or shape (1,).
        * ``N == M``: paired, candidate ``i`` against the region of ``pred[i]`` -> (N,);
          ``sigma``/``bins`` of shape (N,). ``contains(pred, true)`` equals
          ``covers(true, pred)``.
        * anything else is refused with a ValueError.

        Parameters
        ----------
        pred : Poses, length N
            Region centres (predicted camera-to-world poses).
        candidates : Poses, length M
            Camera-to-world poses to test.
        sigma : float or array_like, shape (N,), optional
            Difficulty scale of each prediction (normalized CP).
        bins : label or array_like, shape (N,), optional
            Bin label of each prediction (Mondrian CP).
        difficulty_inputs : array_like, shape (N,) or (N, F), optional
            With a difficulty object: each prediction's inputs (in place of ``sigma``, ``bins``).

        Returns
        -------
        numpy.ndarray of bool, shape (M,)
        """
        self._check_fitted("contains")
        sigma, bins = self._resolve(sigma, bins, difficulty_inputs)
        pred, candidates = _as_poses(pred, "pred"), _as_poses(candidates, "candidates")
        n, m = len(pred), len(candidates)
        if n != 1:
            if n != m:
                raise ValueError(
                    f"pred, candidates: expected one predicted pose (len(pred) == 1, tested against "
                    f"every candidate) or paired poses (len(pred) == len(candidates)); got "
                    f"len(pred)={n}, len(candidates)={m}")
            return self.split_cp_.covers(self.scores(candidates, pred), sigma=sigma, bins=bins)

        def one(x, name):
            if x is None:
                return None
            a = np.asarray(x)
            if a.shape not in ((), (1,)):
                raise ValueError(f"{name}: one predicted pose takes one {name} (a scalar or shape (1,)), "
                                 f"got shape {a.shape}")
            return np.repeat(a.reshape(1), m)

        centre = Poses(np.repeat(pred.R, m, axis=0), np.repeat(pred.c, m, axis=0), validate=False)
        return self.split_cp_.covers(self.scores(candidates, centre), sigma=one(sigma, "sigma"),
                                     bins=one(bins, "bins"))

    def region_size(self, sigma=None, bins=None, difficulty_inputs=None) -> RegionSize:
        """The region's extents in degrees and scene units, with the fitted score and weights.

        Parameters
        ----------
        sigma, bins : array_like, shape (N,), optional
            As in :meth:`threshold`.
        difficulty_inputs : array_like, shape (N,) or (N, F), optional
            As in :meth:`threshold`.

        Returns
        -------
        RegionSize
            ``rotation_deg``: the largest rotation error (degrees, at most 180) of a pose
            with an exact centre that is still inside; ``translation``: the largest centre
            error (scene units) of a pose with an exact rotation. Shape () for standard CP,
            else (N,). An infinite threshold gives 180 degrees and ``inf``; ``w_rot_ = 0``
            gives 180 degrees, ``w_trans_ = 0`` an infinite translation.

        Raises
        ------
        ValueError
            For the ``vector`` score: its translation part compares world-to-camera
            translations ``t = -R^T c``, which change with the rotation, so a radius bounds
            neither the rotation alone nor the centre alone. :meth:`covers` and
            :meth:`contains` still work.
        """
        self._check_fitted("region_size")
        if self.score == "vector":
            raise ValueError(
                "score='vector': the region has no rotation or translation extent: the vector score "
                "compares world-to-camera translations t = -R^T c, which change with the rotation, so "
                "its radius bounds neither part alone (use score='geodesic' or 'chordal' for extents; "
                "covers() and contains() work for every score)")
        sigma, bins = self._resolve(sigma, bins, difficulty_inputs)
        return self.split_cp_.region_size(kind=self.score, sigma=sigma, bins=bins,
                                          w_rot=self.w_rot_, w_trans=self.w_trans_)
