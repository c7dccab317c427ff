"""The methods that set a threshold without a sigma of their own: standard split CP, Mondrian
CP on the Bridge's sigma quartiles and on the camera displacement's quartiles, and the oracle
calibration (a reference)."""

from __future__ import annotations

import numpy as np

from egocp.conformal import SplitCP
from egocp.study.methods.registry import AdaptiveMethod, Region, calibrate_quietly, register
from egocp.study.protocol import guard_after

__all__ = ["StandardCP", "MondrianCP", "MondrianDisplacementCP", "OracleCalibrationCP", "first_halves"]

_calibrate = calibrate_quietly


@register
class StandardCP(AdaptiveMethod):
    """Split CP: one threshold for every frame."""

    name, inputs = "std-cp", "none (one threshold)"
    label = ('standard split CP (one threshold)')
    tex = 'Std CP'
    order = 10
    learned = False

    def calibrate(self, cal):
        self.cp, self.n_cal = _calibrate(SplitCP(self.alpha), cal.score), len(cal.score)
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        n = len(test.score)
        return Region(np.arange(n), self.cp.threshold(n=n), None, self.cp, self.n_cal)


@register
class MondrianCP(AdaptiveMethod):
    """One threshold per quartile of the Bridge's sigma (edges from the calibration frames);
    a test frame in a quartile that no calibration frame fills joins the nearest one below."""

    name, inputs = "mondrian", "quartiles of the Bridge's sigma"
    label = ('Mondrian CP on Bridge-sigma quartiles (per-quartile coverage guaranteed only where calibration and test frames are exchangeable, not across participants)')
    tex = 'Mondrian on Bridge $\\sigma$'
    order = 130

    def stratifier(self, rows) -> np.ndarray:
        """The value (N,) whose calibration quartiles make the bins: the Bridge's sigma."""
        return self.models.bridge.sigma(rows.feat)

    def calibrate(self, cal):
        from egocp.conformal import assign_bins, fit_bin_edges

        values = self.stratifier(cal)
        self.edges = fit_bin_edges(values, 4)
        b_cal = assign_bins(values, self.edges)
        self.present = np.unique(b_cal)
        self.cp = _calibrate(SplitCP(self.alpha), cal.score, sigma=None, bins=b_cal)
        self.n_cal = len(cal.score)
        self.calibration_positions = np.arange(self.n_cal)
        return self

    def predict(self, test):
        from egocp.conformal.metrics import assign_bins, merge_empty_bins

        # tied values (many sigmas at the floor) leave calibration bins empty: merged, never dropped
        b_test = merge_empty_bins(assign_bins(self.stratifier(test), self.edges), self.present)
        return Region(np.arange(len(test.score)), self.cp.threshold(bins=b_test), None, self.cp, self.n_cal,
                      {"mondrian_bins": int(len(self.present))})




@register
class MondrianDisplacementCP(MondrianCP):
    """One threshold per quartile of the camera displacement ``||c_i - c_{i-1}||`` (known at the
    anchor, before the outcome: the stratifier of the study's conditional coverage), the
    quartile edges fitted on the calibration frames only
    (:func:`egocp.conformal.fit_bin_edges`); a test frame in a quartile that no calibration
    frame fills (tied displacements) joins the nearest filled one below. No training, no sigma."""

    name, inputs = "mondrian-displacement", "quartiles of the camera displacement (calibration edges)"
    label = ('Mondrian CP on camera-displacement quartiles, edges from the calibration frames (one threshold per quartile; no training; per-quartile coverage guaranteed only where calibration and test frames are exchangeable)')
    tex = 'Mondrian on displacement'
    order = 135
    causal = True
    learned = False

    def stratifier(self, rows) -> np.ndarray:
        """The rows' camera displacement (N,)."""
        if rows.disp is None:
            raise ValueError("the mondrian-displacement method needs the rows' displacement (disp)")
        return rows.disp


def first_halves(rows, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Split each participant's rows in time into a first half and a guarded second half.

    Parameters
    ----------
    rows : pandas.DataFrame, shape (N, ...)
        Anchor rows with ``participant``, ``video`` and ``anchor``, in time order within each
        video (the order of the anchor table).
    k : int
        Horizon in frames: second-half rows of the video where the first half ends, up to
        the first half's last target frame (its last anchor + ``k``), are left out, as the
        anchor table's within-participant guard does (no first-half target frame is a
        second-half anchor).

    Returns
    -------
    first, second : numpy.ndarray of int
        Positions into ``rows``: the first ``n // 2`` rows of each participant, and the rows
        after them beyond the guard.
    """
    participant = rows["participant"].to_numpy()
    video = rows["video"].to_numpy()
    anchor = rows["anchor"].to_numpy(np.int64)
    first, second = [], []
    for pid in dict.fromkeys(participant):
        pos = np.flatnonzero(participant == pid)
        if len(pos) < 2:
            continue
        head, tail = pos[: len(pos) // 2], pos[len(pos) // 2:]
        last = head[-1]
        guard = guard_after(anchor[tail], anchor[last], k, where=video[tail] == video[last])
        first.append(head)
        second.append(tail[~guard])
    empty = np.zeros(0, np.int64)
    return (np.concatenate(first) if first else empty), (np.concatenate(second) if second else empty)


@register
class OracleCalibrationCP(AdaptiveMethod):
    """A reference, not a method: standard split CP calibrated on the first half (in time) of
    each test participant's own frames, one threshold per participant, with regions for the
    guarded second halves only (:func:`first_halves`).

    It shows what one threshold would do without the shift between participants: the
    calibration participant is replaced by earlier frames of the same person. Every method
    is compared with it on the same second halves
    (:func:`egocp.study.halves.second_half_table`). The split's calibration participant is
    not used; its calibration rows are the first halves, which are test frames, so it stores
    no calibration rows.
    """

    name, inputs = "oracle-calibration", "none (one threshold per test participant, from its first half)"
    label = ("REFERENCE: standard CP calibrated on the first half of each test participant's own frames, evaluated on the second halves (no shift between participants)")
    tex = 'Oracle calibration (own first half; reference)'
    order = 150
    kind = 'reference'
    learned = False

    def calibrate(self, cal):
        self.n_cal = 0
        self.calibration_positions = np.zeros(0, np.int64)
        return self

    def predict(self, test):
        first, second = first_halves(test.rows, self.k)
        participant = test.rows["participant"].to_numpy()
        radius = np.empty(len(second))
        cps = []
        for pid in dict.fromkeys(participant[second]):
            cp = _calibrate(SplitCP(self.alpha), test.score[first[participant[first] == pid]])
            at = participant[second] == pid
            radius[at] = cp.threshold(n=int(at.sum()))
            cps.append(cp)
        self.n_cal = len(first)
        # the notes report an infinite threshold (a participant with too short a first half)
        shown = next((c for c in cps if np.isinf(c.q_hat_)), cps[0] if cps else SplitCP(self.alpha))
        return Region(second, radius, None, shown, self.n_cal)
