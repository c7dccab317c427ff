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
from egocp.calibrate.result import CalibrationResult
from egocp.calibrate.steps import PER_FRAME_COLUMNS, TRANSLATION_UNITS

__all__ = ["per_frame_table", "aligned_estimate_tum", "results_archive", "ARCHIVE_MEMBERS", "summary_json", "calibration_figure", "trailing_mean", "marker_size"]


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


#: Per-frame CSV columns written after :data:`PER_FRAME_COLUMNS` where the run has them
#: (``group``: the ``--groups`` column of each pair).
OPTIONAL_PER_FRAME_COLUMNS = ("group",)


def per_frame_table(result: CalibrationResult) -> FrameTable:
    """The ``--per-frame`` CSV's columns (:data:`PER_FRAME_COLUMNS`, then those of
    :data:`OPTIONAL_PER_FRAME_COLUMNS` the run has, then the box's (``box_score``, ``box_covered``)
    where ``result.region`` is ``box``, then with an adaptive region those of
    :data:`~egocp.calibrate.adaptive.ADAPTIVE_FRAME_COLUMNS` it has) of ``result.frames``;
    ``radius`` and ``covered`` are the standard ball's in every run."""
    from egocp.calibrate.adaptive import ADAPTIVE_FRAME_COLUMNS
    from egocp.calibrate.box_region import BOX_COLUMNS

    optional = OPTIONAL_PER_FRAME_COLUMNS + tuple(BOX_COLUMNS) + tuple(ADAPTIVE_FRAME_COLUMNS)
    extra = tuple(c for c in optional if c in result.frames.columns)
    return result.frames.select(PER_FRAME_COLUMNS + extra)


def aligned_estimate_tum(result: CalibrationResult) -> str:
    """The paired estimate poses after the alignment, as TUM text (``timestamp tx ty tz qx qy qz qw``).

    One line per pair (calibration and test), in time order; the timestamps are the estimate's
    (seconds for timed formats, the frame index for KITTI and one-file CSVs, the frame number for
    EPIC-Fields); centres in the ground truth's units, camera-to-world as TUM stores them.
    """
    f = result.frames
    order = np.argsort(f["timestamp"], kind="stable")
    cols = [f[c][order].astype(float) for c in ("timestamp", "est_x", "est_y", "est_z", "est_qx", "est_qy", "est_qz",
                                                "est_qw")]
    lines = ["# timestamp tx ty tz qx qy qz qw (egocp calibrate: the paired estimate poses after the alignment)"]
    lines += [" ".join(repr(float(v)) for v in row) for row in zip(*cols)]
    return "\n".join(lines) + "\n"


#: The members of ``--save_results``'s zip archive, in order.
ARCHIVE_MEMBERS = ("summary.json", "per_frame.csv", "estimate_aligned.txt")


def results_archive(path, summary_text: str, result: CalibrationResult) -> None:
    """Write egocp's results archive (``--save_results FILE.zip``) to ``path``.

    A zip (deflated, with fixed member dates, so one run's archive has the same bytes every
    time) of :data:`ARCHIVE_MEMBERS`: the JSON summary (``summary_text``, as ``--json``
    writes it), the per-frame CSV (:func:`per_frame_table`) and the paired estimate poses after
    the alignment in TUM format (:func:`aligned_estimate_tum`).
    """
    import io
    import zipfile

    csv_text = io.StringIO()
    per_frame_table(result).write_csv(csv_text)
    texts = dict(zip(ARCHIVE_MEMBERS, (summary_text, csv_text.getvalue(), aligned_estimate_tum(result))))
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, text in texts.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, text.encode("utf-8"))


def summary_json(summary: dict) -> str:
    """The summary (:meth:`CalibrationResult.to_json`) as strict JSON: an infinite number becomes
    ``null`` plus ``"<key>_infinite": true``.

    ``json.dumps(..., allow_nan=False)`` guarantees that no ``Infinity``/``NaN`` (not JSON)
    is ever written.
    """
    return json.dumps(_strict(summary), indent=2, allow_nan=False) + "\n"


def _strict(value):
    """``value`` with every infinite float of every object, at any depth, replaced as
    :func:`summary_json` says (``-inf`` too, with ``"<key>_infinite": "-inf"``); in a list an
    infinite or NaN entry becomes ``null``, and so does a NaN member of an object."""
    if isinstance(value, dict):
        out = {}
        for key, v in value.items():
            if isinstance(v, float) and math.isinf(v):
                out[key] = None
                out[f"{key}_infinite"] = True if v > 0 else "-inf"
            elif key not in out:
                out[key] = None if isinstance(v, float) and math.isnan(v) else _strict(v)
        return out
    if isinstance(value, (list, tuple)):
        return [None if isinstance(v, float) and not math.isfinite(v) else _strict(v) for v in value]
    return value


# --- figure -----------------------------------------------------------------------------


def marker_size(n: int) -> float:
    """Scatter marker area (points^2) for ``n`` points: 12 for a few hundred, shrinking as ``1/n``
    to 0.5 at tens of thousands, so that a dense trajectory shows its points, not their outlines.

    >>> marker_size(100), marker_size(6000), marker_size(10**6)
    (12.0, 2.0, 0.5)
    """
    return float(np.clip(12000.0 / max(int(n), 1), 0.5, 12.0))


def _alignment_title(result: CalibrationResult) -> str:
    a = result.alignment
    if a["method"] == "none":
        return "no alignment"
    return f"aligned {a['method']} (scale {a['scale']:.4g}, fitted on {a['fitted_on']})"


def _legend_below(ax, ncol: int = 2, markerscale: float = 1.0) -> None:
    """A legend under the axes (outside them), so that it never hides the data."""
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, frameon=False,
              markerscale=markerscale)


def _error_histogram(ax, cal, test, column: str, bound, xlabel: str, bound_label: str) -> None:
    values = np.concatenate([cal[column], test[column]]).astype(float)
    top = float(np.max(values)) if len(values) else 1.0
    if bound is not None and math.isfinite(bound):
        top = max(top, float(bound))
    bins = np.linspace(0.0, top * 1.02 if top > 0 else 1.0, min(50, max(5, len(values) // 10)) + 1)
    ax.hist(cal[column], bins=bins, alpha=0.6, label=f"calibration ({len(cal)})", color="tab:blue")
    if len(test):
        ax.hist(test[column], bins=bins, alpha=0.6, label=f"test ({len(test)})", color="tab:orange")
    if bound is not None and math.isfinite(bound):
        ax.axvline(bound, color="k", ls="--", label=bound_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("pairs")
    _legend_below(ax, ncol=3)


def _conditional_panel(ax, result: CalibrationResult) -> None:
    """Test coverage per quartile of the causal difficulty, each region's with its interval bar,
    the ``1 - alpha`` line, and the pairs per quartile under its label."""
    target = 1.0 - float(result.alpha)
    reports = result.conditional_coverage
    d = result.difficulty
    ax.set_ylabel("test coverage")
    if not reports:
        note = result.conditional_note or "no conditional coverage"
        ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, fontsize=9, wrap=True)
        ax.set_xticks([])
        return
    first = next(iter(reports.values()))
    rows = list(first.strata) + ([first.undefined] if first.undefined is not None else [])
    x = np.arange(len(rows), dtype=float)
    width = 0.6 / len(reports)
    low = target
    for k, (name, rep) in enumerate(reports.items()):
        strata = list(rep.strata) + ([rep.undefined] if rep.undefined is not None else [])
        cov = np.array([s.coverage for s in strata], dtype=float)
        lo = np.array([s.interval[0] for s in strata], dtype=float)
        hi = np.array([s.interval[1] for s in strata], dtype=float)
        err = np.vstack([np.where(np.isfinite(lo), cov - lo, 0.0), np.where(np.isfinite(hi), hi - cov, 0.0)])
        xs = x + (k - (len(reports) - 1) / 2) * width
        ax.errorbar(xs, cov, yerr=err, fmt="o", capsize=4, ms=6, label=f"{name} ({rep.coverage:.3f} overall)")
        low = min(low, float(np.nanmin(np.where(np.isfinite(lo), lo, cov))))
    ax.axhline(target, color="k", ls="--", label=f"1 - alpha = {target:g}")
    labels = []
    for s in rows:
        if s.stratum == 0:
            labels.append(f"no speed\n(n={s.n})")
        else:
            lo_s = "" if not math.isfinite(s.lo) else f"{s.lo:.3g}"
            hi_s = "" if not math.isfinite(s.hi) else f"{s.hi:.3g}"
            rng = f"<= {hi_s}" if not lo_s else f"> {lo_s}" if not hi_s else f"{lo_s} .. {hi_s}"
            labels.append(f"Q{s.stratum}: {rng}\n(n={s.n})")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_xlim(-0.6, len(rows) - 0.4)
    ax.set_ylim(max(0.0, min(0.5, low - 0.05)), 1.02)
    ax.set_xlabel(f"quartile of the causal {d.get('kind', '')} speed ({d.get('unit', '')}), edges from the "
                  f"calibration pairs; bars: {first.level:.0%} block-bootstrap intervals (block {first.block})")
    ax.set_title("test coverage by difficulty (known before the outcome)", fontsize=9)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=len(reports) + 1, frameon=False)


def calibration_figure(result: CalibrationResult, window: int = 50):
    """Five panels: the rotation and centre errors with the region's bounds, the trajectory by
    coverage, the rolling test coverage, and the test coverage per quartile of the causal
    difficulty (one marker and interval bar per region, the ``1 - alpha`` line).

    Made to read at any frame rate: the error histograms are in degrees and the files'
    translation unit (with the region's bound on each: the largest rotation error covered
    with an exact centre, the largest centre error covered with an exact rotation); the
    trajectory's markers shrink with the number of frames and covered and missed test frames
    are drawn at one size, missed on top, so that each colour's share of the ink is its share
    of the frames (a 90%-covered run does not look red); every legend sits below its panel; the
    title names the score, the split and the alignment.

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

    r, f = result, result.frames
    alpha = float(r.alpha)
    unit = TRANSLATION_UNITS.get(r.format, ("file units",))[0]
    cal, test = f.rows(f["set"] == "cal"), f.rows(f["set"] == "test")
    fig = Figure(figsize=(13, 13), layout="constrained")
    axes = fig.subplot_mosaic([["rot", "dist"], ["traj", "roll"], ["cond", "cond"]],
                              height_ratios=[1.0, 1.1, 0.8])
    ax_r, ax_d, ax_t, ax_c = axes["rot"], axes["dist"], axes["traj"], axes["roll"]

    rot_bound, trans_bound = r.region_rotation_deg, r.region_translation
    _error_histogram(ax_r, cal, test, "rotation_error_deg", rot_bound, "rotation error (deg)",
                     f"region: {rot_bound:.3g} deg with an exact centre" if rot_bound is not None else "")
    _error_histogram(ax_d, cal, test, "centre_error", trans_bound, f"camera-centre error ({unit})",
                     f"region: {trans_bound:.3g} {unit} with an exact rotation" if trans_bound is not None else "")
    if r.threshold_infinite:
        ax_r.set_title("threshold infinite (too few calibration pairs)", fontsize=9)

    # the plane of the two axes along which the camera moved most (x-z for a KITTI car)
    spread = np.stack([f["gt_x"], f["gt_y"], f["gt_z"]], axis=1).astype(float).std(axis=0)
    a, b = (f"gt_{'xyz'[i]}" for i in sorted(np.argsort(-spread, kind="stable")[:2]))
    in_time = np.argsort(f["timestamp"], kind="stable")
    size = marker_size(len(f))
    ax_t.plot(f[a][in_time], f[b][in_time], color="0.85", lw=0.6, zorder=0)
    ax_t.scatter(cal[a], cal[b], s=size, color="0.6", lw=0, label=f"calibration ({len(cal)})", zorder=1,
                 rasterized=True)
    if len(test):
        hit, miss = test.rows(test["covered"] == 1), test.rows(test["covered"] == 0)
        share = 100.0 * len(miss) / len(test)
        ax_t.scatter(hit[a], hit[b], s=size, color="tab:green", lw=0, zorder=2, rasterized=True,
                     label=f"test covered ({len(hit)}, {100 - share:.1f}%)")
        ax_t.scatter(miss[a], miss[b], s=size, color="tab:red", lw=0, zorder=3, rasterized=True,
                     label=f"test missed ({len(miss)}, {share:.1f}%)")
    ax_t.set_xlabel(f"{a[-1]} ({unit})")
    ax_t.set_ylabel(f"{b[-1]} ({unit})")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_t.set_title("ground-truth camera centres", fontsize=9)
    _legend_below(ax_t, ncol=3, markerscale=max(1.0, math.sqrt(30.0 / size)))

    if len(test):
        w = max(1, min(int(window), len(test)))
        cov = trailing_mean(test["covered"].astype(float), w)
        few = int(np.isfinite(cov).sum()) < 10
        ax_c.plot(np.arange(len(test)), cov, color="tab:orange", marker="o" if few else None,
                  label=f"rolling coverage ({w} test frames)")
        ax_c.axhline(1 - alpha, color="k", ls="--", label=f"1 - alpha = {1 - alpha:g}")
        ax_c.axhline(float(r.test_coverage), color="tab:orange", ls=":",
                     label=f"test coverage {float(r.test_coverage):.3f}")
        ax_c.set_ylim(min(0.5, float(np.nanmin(cov)) - 0.05) if np.isfinite(cov).any() else 0.5, 1.02)
        ax_c.set_xlabel("test frame (time order)")
        _legend_below(ax_c, ncol=3)
    else:
        ax_c.text(0.5, 0.5, "no test set (--split none)", ha="center", va="center", transform=ax_c.transAxes)
    ax_c.set_ylabel("coverage")
    _conditional_panel(axes["cond"], r)
    fig.suptitle(f"egocp calibrate: {r.kind} score, alpha = {alpha:g}, split {r.split.method}, "
                 f"{_alignment_title(r)}")
    return fig
