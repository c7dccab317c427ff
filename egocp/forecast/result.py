"""What :func:`~egocp.forecast.run.run_forecast` computed, as named fields, and its JSON summary.

Shaped as :class:`egocp.calibrate.CalibrationResult`: the numbers and one row per forecast in
one record (a :class:`~egocp.calibrate.frames.FrameTable`), written by
:mod:`egocp.forecast.outputs`. Standard library only (the per-forecast table holds numpy columns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from egocp.calibrate.frames import FrameTable
from egocp.calibrate.steps import Split, units

__all__ = ["ForecastResult", "OnlineSummary", "SCHEMA_VERSION"]

#: Version of the forecast JSON's layout.
SCHEMA_VERSION = 1


@dataclass(eq=False)
class OnlineSummary:
    """The delayed-feedback online region over the test forecasts in time order.

    Attributes
    ----------
    method : {"aci", "pid"}
    delay : int
        Steps a truth arrives late (``horizon - 1``: the truth of the forecast made at frame
        ``i`` is frame ``i + horizon``, first used by the region of the forecast made there).
    parameters : dict
        ``gamma`` (ACI) or ``lr`` and ``c_sat`` (PID).
    n_stream : int
    coverage : float
        Long-run coverage over the stream.
    bound : float or None
        The deterministic bound on ``|miss rate - alpha|`` for this stream length and delay
        (:func:`~egocp.conformal.online_delayed.delayed_aci_error_bound`,
        :func:`~egocp.conformal.online_delayed.delayed_pid_error_bound`).
    radius : dict
        Median and 10/90 % quantiles of the finite regions (rotation degrees, translation
        units) and the count of infinite or empty ones.
    conditional : ConditionalCoverage
        Coverage per calibration-edged quartile of the causal difficulty.
    """

    method: str
    delay: int
    parameters: dict
    n_stream: int
    coverage: float
    bound: float | None
    radius: dict
    conditional: object

    def to_json(self) -> dict:
        return {"method": self.method, "delay_steps": self.delay, **self.parameters, "n_stream": self.n_stream,
                "coverage": self.coverage, "miscoverage_bound": self.bound,
                "bound_description": "deterministic bound on |long-run miss rate - alpha| for this stream length and "
                                     "delay, on any sequence of scores",
                "radius": self.radius, "conditional_coverage": self.conditional.to_json()}


@dataclass(eq=False)
class ForecastResult:
    """Const-vel forecasts of a lone trajectory, their split-CP region and (optionally) an online one.

    Attributes
    ----------
    alpha, horizon : float, int
    fps : float
        The rate of the resampled trajectory (frames per second).
    fps_source : str
        ``"fps"`` (given) or ``"median frame interval"``.
    max_gap : float
        Longest source hole (s) that the resampling bridged.
    w_rot, w_trans, w_rot_method, balanced_length_scale
        The geodesic score's weights, as :class:`~egocp.calibrate.CalibrationResult`.
    format : str
    file : str
    resampling : dict
        ``n_source_poses``, ``n_frames`` (registered frames of the resampled trajectory) and
        ``n_grid`` (frames of the grid, holes included).
    n_forecasts, n_cal, n_test : int
    split : Split
    threshold : float
        Split CP's radius (score units; ``inf`` with too few calibration forecasts).
    region_rotation_deg, region_translation : float
    cal_coverage, test_coverage : float
    conditional : ConditionalCoverage
        Standard CP's test coverage per calibration-edged quartile of the causal difficulty.
    online : OnlineSummary or None
    frames : FrameTable
        One row per forecast, calibration rows first (each set in time order).
    warnings : list of str
    adaptive : AdaptiveRegion or None
        The adaptive region beside the standard one (``adaptive``;
        :class:`egocp.calibrate.adaptive.AdaptiveRegion`), its per-forecast columns in
        :attr:`frames`.
    regions : dict of str to ConditionalCoverage
        Every region's coverage per quartile (``"standard"`` first = :attr:`conditional`, the
        adaptive method's name, ``"online aci"`` / ``"online pid"``), on the same edges and
        bootstrap block.
    """

    alpha: float
    horizon: int
    fps: float
    fps_source: str
    max_gap: float
    w_rot: float
    w_trans: float
    w_rot_method: str
    format: str
    file: str
    resampling: dict
    n_forecasts: int
    n_cal: int
    n_test: int
    split: Split
    threshold: float
    region_rotation_deg: float
    region_translation: float
    cal_coverage: float
    test_coverage: float
    conditional: object
    frames: FrameTable
    egocp_version: str
    balanced_length_scale: float | None = None
    online: OnlineSummary | None = None
    warnings: list = field(default_factory=list)
    adaptive: object = None
    regions: dict = field(default_factory=dict)

    @property
    def threshold_infinite(self) -> bool:
        return math.isinf(self.threshold)

    @property
    def units(self) -> dict:
        return units(self.format, "geodesic")

    def to_json(self, outputs: dict | None = None) -> dict:
        """The JSON summary (``egocp forecast --json``); infinite numbers as in ``egocp calibrate``."""
        weights = {"w_rot": self.w_rot, "w_trans": self.w_trans, "w_rot_method": self.w_rot_method}
        if self.balanced_length_scale is not None:
            weights["balanced_length_scale"] = self.balanced_length_scale
        out = {
            "schema_version": SCHEMA_VERSION, "command": "forecast", "egocp_version": self.egocp_version,
            "alpha": self.alpha, "horizon": self.horizon, "horizon_s": self.horizon / self.fps,
            "predictor": "const-vel: T_i exp(k log(T_{i-1}^-1 T_i)), from the poses up to the anchor",
            "fps": self.fps, "fps_source": self.fps_source, "max_gap_s": self.max_gap,
            "score": "geodesic", **weights, "format": self.format, "units": self.units, "file": self.file,
            "resampling": self.resampling, "n_forecasts": self.n_forecasts, "split": self.split.to_json(),
            "n_cal": self.n_cal, "n_test": self.n_test, "threshold": self.threshold,
            "threshold_infinite": self.threshold_infinite, "region_rotation_deg": self.region_rotation_deg,
            "region_translation": self.region_translation, "cal_coverage": self.cal_coverage,
            "test_coverage": self.test_coverage, "conditional_coverage": self.conditional.to_json(),
            "adaptive": None if self.adaptive is None else self.adaptive.to_json(),
            "conditional_coverage_regions": {k: v.to_json() for k, v in self.regions.items()},
            "online": None if self.online is None else self.online.to_json(),
            "warnings": list(self.warnings),
        }
        if outputs is not None:
            out["outputs"] = outputs
        return out
