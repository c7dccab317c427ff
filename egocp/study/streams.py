"""The online methods of the study's streaming section as objects, one class each, registered
by name: what :mod:`egocp.study.methods` is for the split methods of Table 3.

Every method has the same two steps:

1. ``calibrate(scores, sigma)``: the calibration participant's scores and their sigma (a
   method without a sigma ignores it);
2. ``run(scores, sigma)``: the stream in time order, one frame at a time; each frame's radius
   is fixed before its score is seen. Returns a :class:`StreamRun`.

``label`` is the name a table or legend shows (with the step size where there is one).
:data:`STREAM_METHODS` maps names to classes; :func:`get_stream_method` builds one; a new
online method is one class with :func:`register_stream`.

=====================  =========================================================
name                   radius of frame t
=====================  =========================================================
``fixed``              split CP's threshold, the same for every frame
``fixed-normalized``   normalized split CP: ``q * sigma_t``
``aci``                adaptive conformal inference (Gibbs and Candes 2021) on the scores
``aci-normalized``     ACI on ``score / sigma``: ``q_t * sigma_t``
``pid``                conformal PID control (Angelopoulos, Candes and Tibshirani 2023):
                       a quantile tracker plus a saturated error integrator
=====================  =========================================================

Page 03's stream: :func:`stored_streams` reads the calibration participant's anchors and one
test participant's, in time order, with the Bridge's sigma from the stored regions (nothing
recomputed); :func:`online_stream` runs every registered method over that stream and returns
an :class:`OnlineStream` (per-frame coverage and radii, the rolling-coverage window, the
Gibbs-Candes bound, and the table and lines the page prints). Scores, sigmas and radii are in
the data's score unit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from egocp.conformal import SplitCP
from egocp.conformal.online import AdaptiveCI, ConformalPID, aci_error_bound, rolling_coverage

__all__ = ["StreamRun", "StreamMethod", "STREAM_METHODS", "register_stream", "get_stream_method",
           "stored_streams", "OnlineStream", "online_stream"]


@dataclass(frozen=True)
class StreamRun:
    """One online method's pass over a stream.

    Attributes
    ----------
    threshold : numpy.ndarray, shape (T,)
        Each frame's radius (score units; ``inf`` where the region is the whole space), set
        before the frame's score was seen.
    covered : numpy.ndarray of bool, shape (T,)
        Whether each frame's score was inside.
    """

    threshold: np.ndarray
    covered: np.ndarray


#: ``{name: class}`` of every registered online method.
STREAM_METHODS: dict[str, type] = {}


def register_stream(cls):
    """Class decorator: add ``cls`` to :data:`STREAM_METHODS` under ``cls.name``."""
    STREAM_METHODS[cls.name] = cls
    return cls


def get_stream_method(name: str, alpha: float = 0.1, gamma: float = 0.01) -> "StreamMethod":
    """A new online method by name (``ValueError`` naming the known ones otherwise)."""
    if name not in STREAM_METHODS:
        raise ValueError(f"stream methods: unknown method {name!r} (known: {', '.join(STREAM_METHODS)})")
    return STREAM_METHODS[name](alpha, gamma)


class StreamMethod:
    """The interface every online method implements (see the module docstring).

    Parameters
    ----------
    alpha : float
        Target miscoverage in (0, 1).
    gamma : float
        Step size of the adaptive methods (> 0); the fixed ones ignore it.
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: Whether the radius scales with the frame's sigma.
    normalized: ClassVar[bool] = False

    def __init__(self, alpha: float = 0.1, gamma: float = 0.01):
        self.alpha, self.gamma = alpha, gamma

    @property
    def label(self) -> str:
        """The method as a table or a legend names it."""
        raise NotImplementedError

    def calibrate(self, scores, sigma=None) -> "StreamMethod":
        """Calibrate on the calibration frames' scores (and sigma); returns ``self``."""
        raise NotImplementedError

    def run(self, scores, sigma=None) -> StreamRun:
        """Regions for the stream's frames in time order."""
        raise NotImplementedError


@register_stream
class FixedSplit(StreamMethod):
    """Split CP: one threshold from the calibration frames, never updated."""

    name = "fixed"

    @property
    def label(self):
        return "fixed split CP"

    def calibrate(self, scores, sigma=None):
        self.cp = SplitCP(self.alpha).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        s = np.asarray(scores, float)
        threshold = np.broadcast_to(np.asarray(self.cp.threshold(n=len(s)), float), s.shape).copy()
        return StreamRun(threshold, s <= threshold)


@register_stream
class FixedNormalized(StreamMethod):
    """Normalized split CP: ``q * sigma_t`` with ``q`` from the calibration frames."""

    name, normalized = "fixed-normalized", True

    @property
    def label(self):
        return "fixed normalized CP (Bridge)"

    def calibrate(self, scores, sigma=None):
        self.cp = SplitCP(self.alpha).calibrate(np.asarray(scores, float), sigma=np.asarray(sigma, float))
        return self

    def run(self, scores, sigma=None):
        s, sig = np.asarray(scores, float), np.asarray(sigma, float)
        threshold = np.asarray(self.cp.threshold(sigma=sig), float)
        return StreamRun(threshold, self.cp.covers(s, sigma=sig))


@register_stream
class ACI(StreamMethod):
    """Adaptive conformal inference on the raw scores (:class:`egocp.conformal.online.AdaptiveCI`)."""

    name = "aci"

    @property
    def label(self):
        return f"ACI (gamma={self.gamma:g})"

    def calibrate(self, scores, sigma=None):
        self.aci = AdaptiveCI(self.alpha, gamma=self.gamma).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        out = self.aci.run(np.asarray(scores, float))
        return StreamRun(out.threshold, out.covered)


@register_stream
class NormalizedACI(StreamMethod):
    """ACI on ``score / sigma``: the working quantile scales each frame's sigma."""

    name, normalized = "aci-normalized", True

    @property
    def label(self):
        return f"ACI normalized (Bridge, gamma={self.gamma:g})"

    def calibrate(self, scores, sigma=None):
        ratio = np.asarray(scores, float) / np.asarray(sigma, float)
        self.aci = AdaptiveCI(self.alpha, gamma=self.gamma).calibrate(ratio)
        return self

    def run(self, scores, sigma=None):
        out = self.aci.run(np.asarray(scores, float), sigma=np.asarray(sigma, float))
        return StreamRun(out.threshold, out.covered)


@register_stream
class PID(StreamMethod):
    """Conformal PID control on the raw scores (:class:`egocp.conformal.online.ConformalPID`:
    the quantile tracker with step 0.1 of the last 100 scores' range, plus the integrator)."""

    name = "pid"

    @property
    def label(self):
        return "conformal PID (lr=0.1)"

    def calibrate(self, scores, sigma=None):
        self.pid = ConformalPID(self.alpha).calibrate(np.asarray(scores, float))
        return self

    def run(self, scores, sigma=None):
        out = self.pid.run(np.asarray(scores, float))
        return StreamRun(out.threshold, out.covered)


# -- page 03's stream: the stored calibration and test streams, every method over them ----------

def stored_streams(regions: pd.DataFrame, anchors: pd.DataFrame, splits: dict, cell: tuple, participant: str,
                   method: str = "bridge") -> tuple:
    """The calibration participant's anchors and one test participant's, with a method's sigma,
    from the stored regions (``results/regions.parquet``): nothing is recomputed.

    Parameters
    ----------
    regions : pandas.DataFrame
        :func:`egocp.study.tables.adaptive.adaptive_study`'s regions (calibration and test rows).
    anchors : pandas.DataFrame
        The per-anchor table (the predicted and true centres of frame i + k).
    splits : dict of str to (str, sequence of str)
    cell : tuple of (str, str, int)
        ``(split, predictor, k)``.
    participant : str
        The stream's participant, one of the split's test participants.
    method : str
        Whose sigma (default the Bridge's).

    Returns
    -------
    tuple of dict
        ``(calibration, stream)``, each ``score`` (N,) geodesic scores, ``sigma`` (N,) score
        units, ``vid`` (N,), ``pred_c`` and ``true_c`` (N, 3) scene units, in time order.

    Raises
    ------
    ValueError
        Where ``participant`` is not a test participant of the split, or the regions hold no
        rows of that cell.
    """
    split, predictor, k = cell
    cal, tests = splits[split]
    if participant not in tests:
        raise ValueError(f"stream_participant: {participant} is not a test participant of {split}")
    keys = ["participant", "video", "anchor"]
    cells = anchors[(anchors.predictor == predictor) & (anchors.k == int(k))].set_index(keys)
    out = []
    for role, pid in (("calibration", cal), ("test", participant)):
        rows = regions[(regions.split == split) & (regions.predictor == predictor) & (regions.k == int(k))
                       & (regions.score == "geodesic") & (regions.method == method) & (regions.role == role)
                       & (regions.participant == pid)]
        if rows.empty:
            raise ValueError(f"regions: no {role} rows of {method} for {pid} in {split}, {predictor}, k={k}")
        at = cells.loc[pd.MultiIndex.from_frame(rows[keys])]
        out.append({"score": rows.score_geodesic.to_numpy(float), "sigma": rows.sigma.to_numpy(float),
                    "vid": rows.video.to_numpy(), "pred_c": at[["pred_cx", "pred_cy", "pred_cz"]].to_numpy(),
                    "true_c": at[["true_cx", "true_cy", "true_cz"]].to_numpy()})
    return tuple(out)


@dataclass
class OnlineStream:
    """Fixed and adaptive conformal prediction on one stream (:func:`online_stream`).

    Attributes
    ----------
    covered : dict of str to numpy.ndarray of bool, each shape (T,)
        Per frame, whether each method's region held the realised score; keys ``"fixed split
        CP"``, ``"fixed normalized CP (Bridge)"``, ``"ACI (gamma=...)"``, ``"ACI normalized
        (Bridge, gamma=...)"``.
    fixed_threshold : numpy.ndarray, shape (T,)
        Split CP's radius (score units), the same for every frame.
    aci, aci_normalized : egocp.study.streams.StreamRun
        ACI on the raw scores and on the Bridge-normalized ones (radii ``threshold``, score units;
        infinite where the working level asks for more than the buffer holds).
    runs : dict of str to egocp.study.streams.StreamRun
        Every method's run by its label (``covered`` is their covered flags).
    alpha, gamma : float
        Target miscoverage and ACI step size.
    window : int
        Frames of the rolling coverage (at most T).
    bound : float
        Gibbs-Candes bound on ``|miss rate - alpha|`` after T frames.
    """

    covered: dict
    fixed_threshold: np.ndarray
    aci: object
    aci_normalized: object
    alpha: float
    gamma: float
    window: int
    bound: float
    runs: dict = dataclasses.field(default_factory=dict)

    @property
    def T(self) -> int:
        """Frames in the stream."""
        return len(self.fixed_threshold)

    def table(self) -> pd.DataFrame:
        """``method, long-run coverage, min rolling coverage (<window> frames)``, one row per
        method, and where the runs are kept ``mean radius`` (over the bounded frames) and
        ``unbounded frames`` (regions that were the whole space)."""
        w = self.window
        rows = []
        for m, c in self.covered.items():
            row = {"method": m, "long-run coverage": float(c.mean()),
                   f"min rolling coverage ({w} frames)": float(rolling_coverage(c, w)[w - 1:].min())}
            run = self.runs.get(m)
            if run is not None:
                bounded = np.isfinite(run.threshold)
                row["mean radius"] = float(run.threshold[bounded].mean()) if bounded.any() else float("nan")
                row["unbounded frames"] = int((~bounded).sum())
            rows.append(row)
        return pd.DataFrame(rows)

    def report(self, heading: str) -> str:
        """The stream and the Gibbs-Candes bound, then one line per ACI variant: its ``|miss rate -
        alpha|`` against :attr:`bound`.

        Parameters
        ----------
        heading : str
            What the stream is (``"P07, 1200 anchors (cal P06, const-vel, k=10)"``).
        """
        out = [f"stream: {heading}; Gibbs-Candes bound on |miss rate - alpha| after T frames: {self.bound:.4f}"]
        for m in (f"ACI (gamma={self.gamma:g})", f"ACI normalized (Bridge, gamma={self.gamma:g})"):
            gap = abs(1 - self.covered[m].mean() - self.alpha)
            out.append(f"  {m}: |miss rate - alpha| = {gap:.4f} <= {self.bound:.4f}: {gap <= self.bound}")
        return "\n".join(out)


def online_stream(cal_scores, cal_sigma, scores, sigma, alpha: float, gamma: float, window: int) -> OnlineStream:
    """Run fixed split CP, fixed normalized CP and ACI (raw and normalized) over one stream.

    Parameters
    ----------
    cal_scores, cal_sigma : array_like, shape (n,)
        Calibration scores and their sigma (score units).
    scores, sigma : array_like, shape (T,)
        The stream's realised scores and sigma, in time order.
    alpha : float
        Target miscoverage.
    gamma : float
        ACI step size.
    window : int
        Frames of the rolling coverage; capped at T.

    Returns
    -------
    OnlineStream
    """
    cal_scores, cal_sigma = np.asarray(cal_scores, float), np.asarray(cal_sigma, float)
    scores, sigma = np.asarray(scores, float), np.asarray(sigma, float)
    T = len(scores)
    runs = {}
    for name in STREAM_METHODS:   # each registered online method (egocp.study.streams), one pass each
        method = get_stream_method(name, alpha, gamma).calibrate(cal_scores, cal_sigma)
        runs[name] = (method.label, method.run(scores, sigma))
    labelled = {label: run for label, run in runs.values()}
    return OnlineStream({label: run.covered for label, run in labelled.items()}, runs["fixed"][1].threshold,
                        runs["aci"][1], runs["aci-normalized"][1], alpha, gamma, int(min(window, T)),
                        aci_error_bound(alpha, gamma, T), labelled)
