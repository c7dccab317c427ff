"""``egocp calibrate --adaptive``: an adaptive region beside the standard one.

The standard region (one threshold from every calibration pair) is always computed. With
``adaptive`` ``speed``, ``model`` or ``mondrian`` a difficulty object of
:mod:`egocp.difficulty.adaptive` is fitted on the first ``fit_fraction`` of the calibration
pairs in time (the *fitting part*), the adaptive threshold is calibrated on the rest (the
*calibrating part*), and both regions' test coverage is reported per calibration-edged
quartile of the run's causal difficulty, side by side (:mod:`egocp.calibrate.conditional`,
the adaptive region under its method's name beside ``standard``).

The difficulty inputs come from the estimate's own poses and timestamps up to each pair's time
(the whole estimate file, paired or not), never the ground truth; :func:`attach_inputs` puts
them on the pairs as per-pair columns before the split, so the split carries them along.
``speed`` and ``mondrian`` use the run's difficulty (``--difficulty``, ``--difficulty-window``),
``model`` its own fixed horizons of 0.25 to 2 s
(:data:`~egocp.difficulty.adaptive.KINEMATIC_WINDOW_S`).

numpy only (``model``: scikit-learn, ``egocp[learn]``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from egocp.calibrate.steps import PosePairs
from egocp.conformal.metrics import region_size

__all__ = ["ADAPTIVE_CHOICES", "AdaptiveRegion", "attach_inputs", "adaptive_region", "ADAPTIVE_FRAME_COLUMNS"]

#: ``adaptive`` choices (``--adaptive``).
ADAPTIVE_CHOICES = ("none", "speed", "model", "mondrian")

#: The per-pair CSV's further columns with ``--adaptive`` (after :data:`PER_FRAME_COLUMNS`).
ADAPTIVE_FRAME_COLUMNS = ("adaptive_role", "adaptive_radius", "radius_rotation_deg", "radius_translation",
                          "adaptive_covered")

_INPUT = "adaptive_input"


def attach_inputs(pairs: PosePairs, times, poses, at, difficulty) -> PosePairs:
    """``pairs`` with the difficulty object's inputs as per-pair columns (``adaptive_input...``).

    Parameters
    ----------
    pairs : PosePairs, length N
    times, poses : the estimate file's timestamps (M,) and poses (all of them, paired or not; row
        indices for a file without times)
    at : array_like, shape (N,) or None
        Each pair's time on that clock (None: the pairs are the file's rows, in order)
    difficulty : a difficulty object of :mod:`egocp.difficulty.adaptive`
    """
    x = np.asarray(difficulty.inputs(times, poses, at=at), dtype=np.float64)
    if len(x) != len(pairs):
        raise ValueError(f"adaptive: {len(x)} difficulty inputs for {len(pairs)} pairs")
    cols = {_INPUT: x} if x.ndim == 1 else {f"{_INPUT}_{k}": x[:, k] for k in range(x.shape[1])}
    return pairs.with_columns(**cols)


def _inputs(pairs: PosePairs) -> np.ndarray:
    if _INPUT in pairs.columns:
        return np.asarray(pairs.columns[_INPUT], dtype=np.float64)
    keys = sorted((k for k in pairs.columns if k.startswith(_INPUT + "_")), key=lambda k: int(k.rsplit("_", 1)[1]))
    return np.column_stack([pairs.columns[k] for k in keys])


@dataclass(frozen=True)
class AdaptiveRegion:
    """The adaptive region of one run and its comparison with the standard one.

    Attributes
    ----------
    method : {"speed", "model", "mondrian"}
    fit_fraction : float
    n_fit, n_calibrating : int
        Calibration pairs that fitted the difficulty object, and that calibrated the threshold.
    fit_times, calibrating_times : tuple of float
        ``(first, last)`` time of each part.
    difficulty : dict
        What was fitted (:meth:`~egocp.difficulty.adaptive.AffineSpeedSigma.description`).
    threshold : float or dict
        ``q_hat`` in units of ``score / sigma`` (``speed``, ``model``) or per bin (``mondrian``).
    radius_cal, radius_test : numpy.ndarray
        Each calibration / test pair's radius in score units.
    rotation_deg, translation : numpy.ndarray or None
        The test pairs' region extents (None for the ``vector`` score).
    standard_radius : float
    test_coverage : float or None
    test_covered : numpy.ndarray of bool or None
        Whether each test pair lies in its adaptive region.
    frame_columns : dict
        The per-pair CSV's further columns (:data:`ADAPTIVE_FRAME_COLUMNS`), calibration rows
        first.
    """

    method: str
    fit_fraction: float
    n_fit: int
    n_calibrating: int
    fit_times: tuple
    calibrating_times: tuple
    difficulty: dict
    threshold: object
    radius_cal: np.ndarray
    radius_test: np.ndarray | None
    rotation_deg: np.ndarray | None
    translation: np.ndarray | None
    standard_radius: float
    test_coverage: float | None
    test_covered: np.ndarray | None
    frame_columns: dict
    fit_drawn: str = "first in time"

    def radius_summary(self) -> dict:
        """The test radii's median, 10th and 90th percentile (degrees, length unit, score units)
        and their mean relative to the standard radius."""
        if self.radius_test is None or not len(self.radius_test):
            return {}
        out = {}
        for name, v in (("score", self.radius_test), ("rotation_deg", self.rotation_deg),
                        ("translation", self.translation)):
            if v is not None:
                p10, med, p90 = np.percentile(v, [10, 50, 90])
                out[name] = {k: _finite(x) for k, x in (("p10", p10), ("median", med), ("p90", p90),
                                                          ("mean", np.mean(v)))}
        s = self.standard_radius
        out["mean_relative_to_standard"] = (_finite(np.mean(self.radius_test) / s) if s > 0 and math.isfinite(s)
                                            else None)
        return out

    def to_json(self) -> dict:
        """The JSON summary's ``"adaptive"`` block."""
        def num(x):
            return None if isinstance(x, float) and math.isinf(x) else x

        thr = ({str(k): num(float(v)) for k, v in self.threshold.items()} if isinstance(self.threshold, dict)
               else num(float(self.threshold)))
        return {
            "method": self.method, "fit_fraction": self.fit_fraction,
            "fitting_part": {"pairs": f"fit_fraction of the calibration pairs ({self.fit_drawn}); they fit the "
                                      "difficulty object and never calibrate", "drawn": self.fit_drawn,
                             "n": self.n_fit,
                             "first_time": self.fit_times[0], "last_time": self.fit_times[1]},
            "calibrating_part": {"pairs": "the other calibration pairs; they set the threshold",
                                 "n": self.n_calibrating, "first_time": self.calibrating_times[0],
                                 "last_time": self.calibrating_times[1]},
            "difficulty": self.difficulty, "threshold": thr,
            "threshold_units": "score" if self.method == "mondrian" else "score / sigma",
            "radius": self.radius_summary(), "test_coverage": self.test_coverage,
            "conditional_coverage": f"conditional_coverage.regions.{self.method}, beside standard",
        }


def _finite(x) -> float | None:
    """``x`` as a float, None where it is not finite (an infinite threshold: JSON has no inf)."""
    x = float(x)
    return x if math.isfinite(x) else None


def adaptive_region(method: str, difficulty, fit_fraction: float, alpha, kind: str, w_rot: float, w_trans: float,
                    cal: PosePairs, test: PosePairs | None, cal_scores: np.ndarray, test_scores: np.ndarray | None,
                    standard_radius: float, random_seed: int | None = None) -> AdaptiveRegion:
    """Fit ``difficulty`` on the fitting part, calibrate on the rest, compare with the standard region.

    ``cal`` and ``test`` carry the columns of :func:`attach_inputs`; ``cal`` is in time order.
    The fitting part is the first ``fit_fraction`` of ``cal`` in time, or, with ``random_seed``
    (a random split: the test pairs span the whole trajectory), a seeded random subset of that
    size (:func:`~egocp.difficulty.adaptive.fitting_split`), so that the calibrating part stays
    exchangeable with the test pairs.

    Raises
    ------
    ValueError
        Naming ``fit_fraction`` where the fitting part is too small for the difficulty object
        (or a part would be empty).
    """
    import copy

    from egocp.conformal import SplitCP
    from egocp.difficulty.adaptive import fitting_split

    x_cal = _inputs(cal)
    fit, part = fitting_split(len(cal), fit_fraction, cal.timestamps, random_seed)
    d = copy.deepcopy(difficulty).fit(x_cal[fit], cal_scores[fit])
    cp = SplitCP(alpha)
    key = d.output
    with warnings.catch_warnings():                      # an infinite threshold is said by the caller
        warnings.simplefilter("ignore")
        cp.calibrate(cal_scores[part], **{key: d.apply(x_cal[part])})
    radius_cal = cp.threshold(**{key: d.apply(x_cal)})
    role = np.full(len(cal), "calibrate", dtype=object)
    role[fit] = "fit"
    radius_test = rot = trans = cov = covered = None
    cols = {"adaptive_role": list(role), "adaptive_radius": list(radius_cal),
            "adaptive_covered": list((cal_scores <= radius_cal).astype(int))}
    extents = kind in ("geodesic", "chordal")
    if extents:
        size = region_size(radius_cal, kind, w_rot, w_trans)
        cols["radius_rotation_deg"], cols["radius_translation"] = list(size.rotation_deg), list(size.translation)
    if test is not None:
        x_test = _inputs(test)
        radius_test = cp.threshold(**{key: d.apply(x_test)})
        covered = test_scores <= radius_test
        cov = float(covered.mean())
        cols["adaptive_role"] += ["test"] * len(test)
        cols["adaptive_radius"] += list(radius_test)
        cols["adaptive_covered"] += list(covered.astype(int))
        if extents:
            size = region_size(radius_test, kind, w_rot, w_trans)
            rot, trans = np.asarray(size.rotation_deg), np.asarray(size.translation)
            cols["radius_rotation_deg"] += list(rot)
            cols["radius_translation"] += list(trans)
    t = cal.timestamps
    threshold = dict(cp.q_by_bin_) if cp.q_by_bin_ is not None else float(cp.q_hat_)
    return AdaptiveRegion(
        method=method, fit_fraction=float(fit_fraction), n_fit=len(fit), n_calibrating=len(part),
        fit_times=(float(t[fit].min()), float(t[fit].max())), calibrating_times=(float(t[part].min()),
                                                                                float(t[part].max())),
        difficulty=d.description(), threshold=threshold, radius_cal=radius_cal, radius_test=radius_test,
        rotation_deg=rot, translation=trans, standard_radius=float(standard_radius), test_coverage=cov,
        test_covered=covered, frame_columns={k: np.asarray(v) for k, v in cols.items()},
        fit_drawn="first in time" if random_seed is None else f"at random, seed {random_seed}")
