"""What ``egocp calibrate`` writes: strict JSON, the per-pair CSV and the figure.

The JSON and the CSV need the standard library only; the figure needs ``egocp[plot]``
(matplotlib), imported when it is drawn.
"""

from __future__ import annotations

import json
import math

import numpy as np

from egocp._extras import require
from egocp.calibrate.frames import FrameTable
from egocp.calibrate.steps import PER_FRAME_COLUMNS, TRANSLATION_UNITS, CalibrationResult

__all__ = ["per_frame_table", "summary_json", "calibration_figure", "trailing_mean"]


def trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of each full window of ``window`` values ending at a position; NaN before the first.

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
    window : int
        Window length (>= 1).

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``out[i] = mean(values[i - window + 1 : i + 1])`` for ``i >= window - 1``, else NaN.

    Examples
    --------
    >>> trailing_mean(np.array([1.0, 0.0, 1.0, 1.0]), 2).tolist()
    [nan, 0.5, 0.5, 1.0]
    """
    v = np.asarray(values, dtype=np.float64)
    out = np.full(v.shape, np.nan)
    if window <= len(v):
        c = np.concatenate([[0.0], np.cumsum(v)])
        out[window - 1:] = (c[window:] - c[:-window]) / window
    return out


def per_frame_table(result: CalibrationResult) -> FrameTable:
    """The ``--per-frame`` CSV's columns (:data:`PER_FRAME_COLUMNS`) of ``result.frames``."""
    return result.frames.select(PER_FRAME_COLUMNS)


def summary_json(summary: dict) -> str:
    """The summary as strict JSON: an infinite number becomes ``null`` plus ``"<key>_infinite": true``.

    ``json.dumps(..., allow_nan=False)`` guarantees that no ``Infinity``/``NaN`` (not JSON)
    is ever written.
    """
    out = {}
    for key, value in summary.items():
        if isinstance(value, float) and math.isinf(value):
            out[key] = None
            out[f"{key}_infinite"] = True
        elif key not in out:
            out[key] = value
    return json.dumps(out, indent=2, allow_nan=False) + "\n"


# --- figure -----------------------------------------------------------------------------


def calibration_figure(result: CalibrationResult, window: int = 50):
    """Three panels: scores with the threshold, the trajectory by coverage, rolling coverage.

    Parameters
    ----------
    result : CalibrationResult
    window : int
        Test frames per rolling-coverage window (fewer where the test set is smaller).

    Returns
    -------
    matplotlib.figure.Figure
        Drawn without pyplot (no global state; saved through the Agg canvas).
    """
    Figure = require("matplotlib.figure", "plot", "the calibration figure (--plot)").Figure

    s, f = result.summary, result.frames
    alpha, radius = float(s["alpha"]), float(s["threshold"])
    unit = TRANSLATION_UNITS.get(s["format"], ("file units",))[0]
    cal, test = f.rows(f["set"] == "cal"), f.rows(f["set"] == "test")
    fig = Figure(figsize=(15, 4.5), layout="constrained")
    ax_h, ax_t, ax_c = fig.subplots(1, 3)

    finite = f["score"]
    bins = np.histogram_bin_edges(finite, bins=min(50, max(5, len(finite) // 10)))
    ax_h.hist(cal["score"], bins=bins, alpha=0.6, label=f"calibration ({len(cal)})", color="tab:blue")
    if len(test):
        ax_h.hist(test["score"], bins=bins, alpha=0.6, label=f"test ({len(test)})", color="tab:orange")
    if math.isfinite(radius):
        ax_h.axvline(radius, color="k", ls="--", label=f"threshold {radius:.4g}")
    else:
        ax_h.set_title("threshold infinite (too few calibration pairs)", fontsize=9)
    ax_h.set_xlabel(f"{s['score']} score (score units)")
    ax_h.set_ylabel("pairs")
    ax_h.legend(fontsize=8)

    # the plane of the two axes along which the camera moved most (x-z for a KITTI car)
    spread = np.stack([f["gt_x"], f["gt_y"], f["gt_z"]], axis=1).astype(float).std(axis=0)
    a, b = (f"gt_{'xyz'[i]}" for i in sorted(np.argsort(-spread, kind="stable")[:2]))
    in_time = np.argsort(f["timestamp"], kind="stable")
    ax_t.plot(f[a][in_time], f[b][in_time], color="0.8", lw=0.8, zorder=0)
    ax_t.scatter(cal[a], cal[b], s=6, color="0.6", label="calibration")
    if len(test):
        hit, miss = test.rows(test["covered"] == 1), test.rows(test["covered"] == 0)
        ax_t.scatter(hit[a], hit[b], s=8, color="tab:green", label=f"test covered ({len(hit)})")
        ax_t.scatter(miss[a], miss[b], s=14, color="tab:red", label=f"test missed ({len(miss)})")
    ax_t.set_xlabel(f"{a[-1]} ({unit})")
    ax_t.set_ylabel(f"{b[-1]} ({unit})")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_t.set_title("ground-truth camera centres", fontsize=9)
    ax_t.legend(fontsize=8)

    if len(test):
        w = max(1, min(int(window), len(test)))
        cov = trailing_mean(test["covered"].astype(float), w)
        few = int(np.isfinite(cov).sum()) < 10
        ax_c.plot(np.arange(len(test)), cov, color="tab:orange", marker="o" if few else None,
                  label=f"rolling coverage ({w} test frames)")
        ax_c.axhline(1 - alpha, color="k", ls="--", label=f"1 - alpha = {1 - alpha:g}")
        ax_c.axhline(float(s["test_coverage"]), color="tab:orange", ls=":",
                     label=f"test coverage {float(s['test_coverage']):.3f}")
        ax_c.set_ylim(min(0.5, float(np.nanmin(cov)) - 0.05) if np.isfinite(cov).any() else 0.5, 1.02)
        ax_c.set_xlabel("test frame (time order)")
        ax_c.legend(fontsize=8, loc="lower left")
    else:
        ax_c.text(0.5, 0.5, "no test set (--split none)", ha="center", va="center", transform=ax_c.transAxes)
    ax_c.set_ylabel("coverage")
    fig.suptitle(f"egocp calibrate: {s['score']} score, alpha = {alpha:g}, split {s['split']['method']}")
    return fig
