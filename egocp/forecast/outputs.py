"""What ``egocp forecast`` writes: the per-forecast CSV's columns and the figure.

The JSON goes through :func:`egocp.calibrate.outputs.summary_json` (strict JSON, as
``egocp calibrate``); the figure needs ``egocp[plot]`` (matplotlib), imported when drawn.
"""

from __future__ import annotations

import numpy as np

from egocp._extras import require
from egocp.calibrate.frames import FrameTable
from egocp.calibrate.outputs import trailing_mean
from egocp.forecast.result import ForecastResult

__all__ = ["FORECAST_COLUMNS", "ONLINE_COLUMNS", "forecast_table", "forecast_figure"]

#: Columns of ``--per-frame``: the set, the anchor frame, its time and its target's (s), the
#: score, the rotation (deg) and centre errors, split CP's radius and coverage, the causal
#: difficulty and its calibration-edged quartile (0: undefined).
FORECAST_COLUMNS = ("set", "frame", "timestamp", "target_timestamp", "score", "rotation_error_deg", "centre_error",
                    "radius", "covered", "difficulty", "quartile")
#: Added with ``--online`` (calibration rows: NaN, and -1 for ``online_covered``).
ONLINE_COLUMNS = ("online_radius", "online_rotation_deg", "online_translation", "online_covered")


def forecast_table(result: ForecastResult) -> FrameTable:
    """The ``--per-frame`` CSV's columns of ``result.frames`` (with ``adaptive``, also the adaptive
    region's: :data:`~egocp.calibrate.adaptive.ADAPTIVE_FRAME_COLUMNS`)."""
    names = FORECAST_COLUMNS + (ONLINE_COLUMNS if result.online is not None else ())
    if result.adaptive is not None:
        from egocp.calibrate.adaptive import ADAPTIVE_FRAME_COLUMNS

        names += tuple(c for c in ADAPTIVE_FRAME_COLUMNS if c in result.frames.columns)
    return result.frames.select(names)


def forecast_figure(result: ForecastResult, window: int = 100):
    """Three panels: the test scores in time with split CP's radius (and the online one), the
    rolling coverage of each, and the coverage per quartile of the causal difficulty.

    Returns
    -------
    matplotlib.figure.Figure
        Drawn without pyplot.
    """
    Figure = require("matplotlib.figure", "plot", "the forecast figure (--plot)").Figure

    r, f = result, result.frames
    test = f.rows(f["set"] == "test")
    fig = Figure(figsize=(13, 8.5), layout="constrained")
    ax_s, ax_c, ax_q = fig.subplot_mosaic([["s", "s"], ["c", "q"]]).values()
    t = test["timestamp"].astype(float) - float(np.min(f["timestamp"]))
    ax_s.plot(t, test["score"], lw=0.6, color="0.4", label="test score")
    ax_s.axhline(r.threshold, color="tab:blue", ls="--", label=f"split CP radius {r.threshold:.3g}")
    if r.online is not None:
        rad = test["online_radius"].astype(float)
        ax_s.plot(t, np.where(np.isfinite(rad), rad, np.nan), color="tab:orange", lw=0.9,
                  label=f"online ({r.online.method}) radius")
    ax_s.set_xlabel("anchor time since the trajectory's first forecast (s)")
    ax_s.set_ylabel("geodesic score")
    ax_s.legend(fontsize=8, loc="upper right")
    w = max(1, min(int(window), len(test)))
    ax_c.plot(trailing_mean(test["covered"].astype(float), w), color="tab:blue", label="split CP")
    if r.online is not None:
        ax_c.plot(trailing_mean(test["online_covered"].astype(float), w), color="tab:orange",
                  label=f"online ({r.online.method})")
    ax_c.axhline(1 - r.alpha, color="k", ls="--", label=f"1 - alpha = {1 - r.alpha:g}")
    ax_c.set_xlabel("test forecast (time order)")
    ax_c.set_ylabel(f"rolling coverage ({w})")
    ax_c.legend(fontsize=8)
    sets = [("split CP", r.conditional, "tab:blue")]
    if r.online is not None:
        sets.append((f"online ({r.online.method})", r.online.conditional, "tab:orange"))
    width = 0.8 / len(sets)
    for j, (label, cond, colour) in enumerate(sets):
        x = np.arange(len(cond.strata)) + j * width
        cov = np.array([s.coverage for s in cond.strata])
        lo = np.array([s.interval[0] for s in cond.strata])
        hi = np.array([s.interval[1] for s in cond.strata])
        ax_q.bar(x, cov, width, color=colour, label=label, yerr=np.vstack([cov - lo, hi - cov]), capsize=3)
    ax_q.axhline(1 - r.alpha, color="k", ls="--")
    ax_q.set_xticks(np.arange(len(r.conditional.strata)) + 0.4 - width / 2,
                    [f"Q{s.stratum}" for s in r.conditional.strata])
    ax_q.set_ylim(0.5, 1.02)
    ax_q.set_ylabel("test coverage")
    ax_q.set_xlabel(f"quartile of {r.conditional.definition.get('name', 'difficulty')} (calibration edges)")
    ax_q.legend(fontsize=8)
    fig.suptitle(f"egocp forecast: const-vel at k = {r.horizon} ({r.horizon / r.fps:.3g} s), alpha = {r.alpha:g}, "
                 f"split {r.split.method}")
    return fig
