"""What :func:`~egocp.forecast.run.run_forecast` is asked to do: one frozen record, checked once.

Each field's check raises ``ValueError`` naming it (``horizon: must be an integer >= 1, got 0``),
so that a bad value is refused before the trajectory is read; ``egocp forecast`` shows the flags
instead (:data:`egocp.cli.forecast.FLAGS`). Checks that need the data (a horizon longer than the
trajectory, a KITTI file without ``fps``) come from the run, naming the same fields.

>>> ForecastOptions(traj="gt.txt", horizon=10).split
'random'
>>> ForecastOptions(traj="gt.txt", horizon=0)
Traceback (most recent call last):
...
ValueError: horizon: must be an integer >= 1 (frames ahead), got 0

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from egocp.calibrate.options import (ReadOptions, _check_adaptive, _check_alpha, _check_split_fields, _check_weights,
                                     _choice, _integer, _path)
from egocp.difficulty.causal import DEFAULT_WINDOW_S

__all__ = ["ForecastOptions", "FIELDS", "ONLINE_METHODS", "FORECAST_SPLITS", "DEFAULT_GAMMA", "untimed_message"]

#: ``online`` choices (None: standard split CP only).
ONLINE_METHODS = ("aci", "pid")
#: ``split`` choices (a forecast needs a test set, so no ``none``).
FORECAST_SPLITS = ("random", "time", "sequence")
#: ACI's default step size: adapts within a few hundred frames at video rates.
DEFAULT_GAMMA = 0.005


def untimed_message(fmt: str) -> str:
    """The refusal of a file without times when no ``fps`` is given."""
    what = "KITTI files" if fmt == "kitti" else "CSV files without a t column"
    return f"read.fps: {what} have no timestamps (their times are frame indices): give read.fps"


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ForecastOptions:
    """One forecasting run: the trajectory, the horizon, the score, the split and the online mode.

    Parameters
    ----------
    traj : str or Path
        The trajectory (any format :func:`~egocp.calibrate.steps.read_input` reads).
    horizon : int
        Frames ahead (>= 1) at the trajectory's rate.
    max_gap : float, optional
        Longest hole (seconds, > 0) between source poses that the resampling bridges; default 3
        frame intervals.
    alpha : float
        Miscoverage in (0, 1).
    w_rot : float or "balanced"
        Rotation weight (per rad^2), or fitted on the calibration pairs.
    w_trans : float
        Translation weight (per squared metre for the metric formats).
    split : {"random", "time", "sequence"}
        How the forecasts are split into calibration and test (as ``egocp calibrate``).
    cal_fraction, seed, segments
        As :class:`~egocp.calibrate.CalibrateOptions`.
    online : {"aci", "pid"}, optional
        Also run a delayed-feedback online region over the test forecasts in time order,
        started from the calibration scores; each truth arrives ``horizon`` frames after its
        forecast.
    gamma : float
        ACI's step size (> 0).
    lr : float
        PID's step size relative to the recent range of the scores (> 0).
    difficulty : {"angular", "linear"}
        The causal speed of the trajectory up to each anchor, whose calibration-edged
        quartiles stratify coverage.
    difficulty_window : float
        Seconds (> 0) of that speed's window (default
        :data:`~egocp.difficulty.causal.DEFAULT_WINDOW_S`, 0.1 s).
    adaptive : {"none", "speed", "model", "mondrian"}
        Also an adaptive region beside the standard one, as ``egocp calibrate --adaptive``
        (:mod:`egocp.calibrate.adaptive`): fitted on ``fit_fraction`` of the calibration
        forecasts (the first in time; drawn at random where ``split`` is random, so that the
        calibrating part stays exchangeable with the test), calibrated on the rest; its inputs are the trajectory's own causal
        motion up to each anchor frame. ``model`` needs scikit-learn (``egocp[learn]``).
    fit_fraction : float, optional
        The fitting part's share of the calibration forecasts, in (0, 1) (default 0.5); only
        with ``adaptive``.
    read : ReadOptions
        How the file is read (format, CSV columns, time unit, Aria graph) and its frame rate
        ``read.fps`` (> 0): required for a file without times (KITTI, a CSV without ``t``),
        whose times become ``row / fps``; for a timed file the rate of the resampling (default
        there: the inverse of the median interval of its timestamps).
    """

    traj: object
    horizon: int
    max_gap: float | None = None
    alpha: float = 0.1
    w_rot: object = 1.0
    w_trans: float = 1.0
    split: str = "random"
    cal_fraction: float = 0.5
    seed: int = 0
    segments: int = 10
    online: str | None = None
    gamma: float = DEFAULT_GAMMA
    lr: float = 0.1
    difficulty: str = "angular"
    difficulty_window: float = DEFAULT_WINDOW_S
    adaptive: str = "none"
    fit_fraction: float | None = None
    read: ReadOptions = field(default_factory=ReadOptions)

    def __post_init__(self):
        from egocp.difficulty.causal import DIFFICULTY_KINDS

        if not isinstance(self.read, ReadOptions):
            raise ValueError(f"read: expected a ReadOptions, got {type(self.read).__name__}")
        _path("traj", self.traj, True)
        _integer("horizon", self.horizon, 1, "an integer >= 1 (frames ahead)")
        if self.max_gap is not None:
            _positive("max_gap", self.max_gap)
        if self.read.fps is None and self.read.fmt == "kitti":
            raise ValueError(untimed_message("kitti"))
        _check_alpha(self.alpha)
        _check_weights(self.w_rot, self.w_trans)
        _choice("split", self.split, FORECAST_SPLITS)
        _check_split_fields(self.cal_fraction, self.seed, self.segments)
        if self.online is not None:
            _choice("online", self.online, ONLINE_METHODS)
        for name in ("gamma", "lr", "difficulty_window"):
            _positive(name, getattr(self, name))
        _choice("difficulty", self.difficulty, DIFFICULTY_KINDS)
        _check_adaptive(self.adaptive, self.fit_fraction, "forecasts")


#: Every field a message may name (``read.<name>`` for the reading options).
FIELDS = tuple(f.name for f in fields(ForecastOptions) if f.name != "read") + tuple(
    f"read.{f.name}" for f in fields(ReadOptions))
