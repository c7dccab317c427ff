"""The sigma methods on real camera trajectories: the real-data row of the rank table.

Do the difficulty signals the study finds on synthetic kitchens exist on real motion? This
module runs the sigma methods that need no images on real ground-truth trajectories (TUM
fr1/xyz, TUM fr2/desk, KITTI 00; :data:`egocp.study.world.REAL_TRAJECTORIES`), with the
study's own code paths: :func:`egocp.study.world.real_trajectories` resamples them to 30
frames/s, the ``const-vel`` predictor (:func:`egocp.predictors.get_predictor`) forecasts
frame ``i + k`` from frames ``i - 1`` and ``i``, :func:`egocp.study.anchors.anchor_table`
scores every anchor and :func:`egocp.study.anchors.anchor_features` gives the causal
kinematic features (and the leaky ablation's), the method objects of
:mod:`egocp.study.methods` fit, calibrate and predict, and
:func:`egocp.study.uncertainty.sigma_rank_table` ranks their sigma against the held-out
scores with block-bootstrap intervals.

Units
-----
Lengths are metres everywhere (the real trajectories are; the synthetic source participant is
converted with its metadata's ``score_unit_mm``, :func:`in_metres`, before anything is
predicted or featurised, so that its features and scores are the same functions of motion in
the same unit). The geodesic score is ``sqrt(theta^2 + ||c - c_hat||^2)`` with ``theta`` in
radians and centres in metres (``w_rot = w_trans = 1``): at these horizons the rotation part
is of the same size as the centre part or larger (TUM k = 10: about 0.05 rad against 0.02 m),
unlike the synthetic study's scene units, where the centre distance dominates.

Protocol (per sequence and horizon ``k``)
-----------------------------------------
The sequence's anchors in time order are cut into three parts at :data:`PARTS` (fractions of
the anchors): the first quarter trains, the second quarter calibrates, the second half tests.
A part starts only after the previous part's last target frame (anchors up to the previous
part's last anchor ``+ k`` are dropped: the k-frame guard of the anchor table), so that no
target frame of one part is an anchor of the next. Two trainings share the same calibration
and test frames:

- ``trained-P01``: the learned methods fit on every anchor of the synthetic source
  participant (``P01``, in metres) at the same predictor and horizon;
- ``trained-first-quarter``: they fit on the sequence's own first quarter.

Untrained methods (``std-cp``, ``speed``, ``conditional``) give the same regions in both;
they are listed under both splits so that each split is a complete cell of the table.
Split names are ``real:<sequence>/<training>`` (``real:tum_fr1_xyz/trained-P01``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from egocp.study.protocol import guard_after

__all__ = ["REAL_METHODS", "PARTS", "PREDICTOR", "HORIZONS", "TRAININGS", "SOURCE", "sequence_id",
           "real_sequences", "in_metres", "anchor_rows", "time_parts", "real_regions", "real_rank_tables",
           "REGION_COLUMNS", "RANK_EXTRA_COLUMNS", "RANKS_CSV", "QUARTILES_CSV"]

#: The sigma methods that need no images, in table order.
REAL_METHODS = ("std-cp", "speed", "knn", "loglinear", "leaky-loglinear", "conditional")
#: Where the training part ends and the calibration part ends (fractions of a sequence's anchors).
PARTS = (0.25, 0.5)
#: The predictor (the only one that needs no images).
PREDICTOR = "const-vel"
#: Horizons (frames at 30 frames/s).
HORIZONS = (10, 20, 30)
#: The synthetic participant the ``trained-P01`` models learn from.
SOURCE = "P01"
#: The two trainings: split suffix -> what the learned methods fit on.
TRAININGS = {f"trained-{SOURCE}": f"every anchor of synthetic {SOURCE} (in metres)",
             "trained-first-quarter": "the sequence's own first quarter"}

#: File names of the two tables under a run's ``results/``.
RANKS_CSV = "adaptive_sigma_ranks_real.csv"
QUARTILES_CSV = "adaptive_sigma_quartiles_real.csv"

#: Columns of :func:`real_regions` (a subset of ``results/regions.parquet``'s, plus ``sequence``).
REGION_COLUMNS = ["split", "sequence", "training", "predictor", "k", "score", "participant", "video", "anchor",
                  "role", "method", "sigma", "radius", "covered", "score_value", "displacement", "trained_on",
                  "training_rows"]
#: Columns :func:`real_rank_tables` adds to :data:`egocp.study.uncertainty.SIGMA_RANK_COLUMNS`.
RANK_EXTRA_COLUMNS = ["sequence", "training", "trained_on", "training_rows", "n_cal", "leader", "vs_leader",
                      "vs_leader_lo", "vs_leader_hi"]

_SUFFIX = "_groundtruth.txt"

#: The files of :data:`egocp.study.world.REAL_TRAJECTORIES` this table ranks on (the head-worn
#: reference there is the real-motion arm's, :mod:`egocp.study.real_motion`).
SIGMA_RANK_FILES = ("tum_fr1_xyz_groundtruth.txt", "tum_fr2_desk_groundtruth.txt", "kitti_00_groundtruth.txt")

#: Fewest training anchors a learned method is fitted on (:data:`egocp.difficulty.simple.MIN_ROWS`).
MIN_TRAIN_ROWS = 10


def sequence_id(file_name: str) -> str:
    """The short id of a real trajectory file (``tum_fr1_xyz_groundtruth.txt`` -> ``tum_fr1_xyz``)."""
    name = Path(file_name).name
    return name[: -len(_SUFFIX)] if name.endswith(_SUFFIX) else Path(name).stem


def real_sequences(folder, fps: float = 30.0) -> dict:
    """The real ground-truth trajectories found in ``folder``, resampled, by short id.

    Parameters
    ----------
    folder : str or Path
        Folder of the files of :data:`egocp.study.world.REAL_TRAJECTORIES` (``shared/data/real``).
    fps : float
        Frame rate they are resampled to (frames/s).

    Returns
    -------
    dict of str to Video
        ``{sequence id: Video}`` (the video's id is the sequence id; centres in metres), in the
        order of :data:`~egocp.study.world.REAL_TRAJECTORIES`; empty where none is there.
    """
    from egocp.data import Video
    from egocp.study.world import REAL_TRAJECTORIES, real_trajectories

    ids = {label: sequence_id(name) for name, (label, _, _) in REAL_TRAJECTORIES.items()}
    return {ids[label]: Video(ids[label], v.frames, v.poses)
            for label, v in real_trajectories(folder, fps, files=SIGMA_RANK_FILES).items()}


def in_metres(participant, unit_mm: float):
    """A participant with its camera centres converted from scene units to metres.

    Parameters
    ----------
    participant : Participant
    unit_mm : float
        Millimetres per scene unit (the synthetic metadata's ``score_unit_mm``), > 0.

    Returns
    -------
    Participant
        Same ids, frames and rotations; centres ``c * unit_mm / 1000`` (no images: nothing
        here reads them).
    """
    from egocp.data import Participant, Video
    from egocp.geometry import Poses

    unit = float(unit_mm)
    if not np.isfinite(unit) or unit <= 0:
        raise ValueError(f"unit_mm: expected a positive number of millimetres per scene unit, got {unit_mm!r}")
    scale = unit / 1000.0
    return Participant(participant.id, [Video(v.id, v.frames, Poses(v.poses.R, v.poses.c * scale, validate=False))
                                        for v in participant.videos])


def anchor_rows(participants: dict, horizons=HORIZONS, predictor: str = PREDICTOR) -> pd.DataFrame:
    """Every anchor of the participants' videos: the predictor's forecasts scored by
    :func:`egocp.study.anchors.anchor_table` (no within-participant roles: ``guard=False``;
    :func:`time_parts` cuts the parts).

    Parameters
    ----------
    participants : dict of str to Participant
    horizons : iterable of int
        Horizons k in frames.
    predictor : str
        A name for :func:`egocp.predictors.get_predictor`.

    Returns
    -------
    pandas.DataFrame
        Rows of :data:`egocp.study.anchors.ANCHOR_COLUMNS` (scores and displacement in the
        participants' length unit).
    """
    from egocp.predictors import get_predictor
    from egocp.study.anchors import anchor_table

    model = get_predictor(predictor)
    ks = [int(k) for k in horizons]
    preds = {predictor: {(v.id, k): model.predict(v, k) for p in participants.values() for v in p.videos
                         for k in ks}}
    return anchor_table(participants, preds, ks=ks, guard=False)


def time_parts(anchors, k: int, bounds=PARTS) -> tuple[np.ndarray, ...]:
    """Cut one video's anchors in time into consecutive parts with a k-frame guard.

    Parameters
    ----------
    anchors : array_like of int, shape (N,)
        Anchor frame numbers of one video, increasing.
    k : int
        Horizon in frames: a part's anchors up to the previous part's last anchor ``+ k`` (its
        last target frame) are dropped.
    bounds : sequence of float
        Increasing fractions in (0, 1) of the N anchors where one part ends and the next
        begins (:data:`PARTS`: train | calibration | test).

    Returns
    -------
    tuple of numpy.ndarray of int
        ``len(bounds) + 1`` arrays of positions into ``anchors``.

    Examples
    --------
    >>> [p.tolist() for p in time_parts(np.arange(1, 13), 2, (0.25, 0.5))]
    [[0, 1, 2], [5], [8, 9, 10, 11]]
    """
    a = np.asarray(anchors, dtype=np.int64)
    if a.ndim != 1 or (len(a) > 1 and (np.diff(a) <= 0).any()):
        raise ValueError("anchors: expected increasing frame numbers of one video")
    b = [float(x) for x in bounds]
    if not b or any(not 0 < x < 1 for x in b) or any(y <= x for x, y in zip(b, b[1:])):
        raise ValueError(f"bounds: expected increasing fractions in (0, 1), got {bounds!r}")
    cuts = [0, *(int(round(x * len(a))) for x in b), len(a)]
    parts = [np.arange(lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:])]
    out = [parts[0]]
    for prev, part in zip(parts[:-1], parts[1:]):
        if len(prev):
            part = part[~guard_after(a[part], a[prev[-1]], k)]
        out.append(part)
    return tuple(out)


def _arrays(participants: dict, rows: pd.DataFrame):
    """The method objects' rows: a :class:`egocp.study.methods.SplitRows` of ``rows``
    (renumbered from 0), with ``feat`` (N, 20) and ``leaky`` (N, 18)."""
    from egocp.study.methods import SplitRows

    return SplitRows.from_anchors(participants, rows.reset_index(drop=True))


def _method_rows(method, region, cal, test) -> list[pd.DataFrame]:
    """One method's test rows (with their regions) and calibration rows (with their sigma)."""
    pos = region.positions
    t = test.rows.iloc[pos]
    sigma = np.full(len(pos), np.nan) if region.sigma is None else np.asarray(region.sigma, float)
    radius = np.asarray(region.radius, float)
    out = [pd.DataFrame({"participant": t["participant"].to_numpy(), "video": t["video"].to_numpy(),
                         "anchor": t["anchor"].to_numpy(), "role": "test", "method": method.name, "sigma": sigma,
                         "radius": radius, "covered": test.score[pos] <= radius,
                         "score_value": test.score[pos], "displacement": test.disp[pos]})]
    ci = method.calibration_positions
    if ci is not None and len(ci):
        c = cal.rows.iloc[ci]
        cs = method.calibration_sigma
        out.append(pd.DataFrame({"participant": c["participant"].to_numpy(), "video": c["video"].to_numpy(),
                                 "anchor": c["anchor"].to_numpy(), "role": "calibration", "method": method.name,
                                 "sigma": np.full(len(ci), np.nan) if cs is None else np.asarray(cs, float),
                                 "radius": np.nan, "covered": pd.NA, "score_value": cal.score[ci],
                                 "displacement": cal.disp[ci]}))
    return out


def _cell(methods, alpha: float, k: int, train: dict | None, cal, test, learned: bool) -> pd.DataFrame:
    """The rows of the methods for one sequence and horizon: with ``learned`` the methods that
    fit a sigma model on ``train`` (:class:`egocp.study.methods.TrainedOnSourceCP`), else the
    untrained ones (``train`` unused)."""
    from egocp.study.methods import TrainedOnSourceCP, get_method

    parts = []
    for name in methods:
        obj = get_method(name, alpha)
        if isinstance(obj, TrainedOnSourceCP) != learned:
            continue
        obj.fit(None, k=k, train=train if learned else None)
        region = obj.calibrate(cal).predict(test)
        block = pd.concat(_method_rows(obj, region, cal, test), ignore_index=True)
        prov = obj.provenance
        block["trained_on"] = "+".join(prov["trained_on"]) if learned else ""
        block["training_rows"] = int(prov["training_rows"]) if learned else 0
        parts.append(block)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def real_regions(real: dict, source=None, source_unit_mm: float | None = None, horizons=HORIZONS,
                 methods=REAL_METHODS, alpha: float = 0.1, bounds=PARTS, predictor: str = PREDICTOR) -> pd.DataFrame:
    """Every method's per-frame regions on the real sequences, in both trainings.

    Parameters
    ----------
    real : dict of str to Video
        :func:`real_sequences` (centres in metres).
    source : Participant, optional
        The synthetic source participant (``P01``) in its scene unit; without it only the
        ``trained-first-quarter`` splits are computed.
    source_unit_mm : float, optional
        Its millimetres per scene unit (``score_unit_mm``); required with ``source``.
    horizons, methods, alpha, bounds, predictor
        Horizons in frames, method names (:data:`egocp.study.methods.METHODS`), the
        miscoverage level, the parts of :func:`time_parts`, the predictor.

    Returns
    -------
    pandas.DataFrame
        :data:`REGION_COLUMNS`, one row per (split, k, method, anchor, role): ``role``
        ``"test"`` rows carry ``radius`` (metres-radians score units, ``inf`` unbounded) and
        ``covered``; ``"calibration"`` rows the sigma the method gave them (what a choice
        between methods may use); ``sigma`` is NaN for ``std-cp``; ``score_value`` the
        geodesic score and ``displacement`` the true ``||c_i - c_{i-1}||`` (metres).
    """
    from egocp.data import Participant

    if not real:
        raise ValueError("real: no real sequences given (is the real-data folder empty?)")
    if source is not None and source_unit_mm is None:
        raise ValueError("source_unit_mm: needed with source (the synthetic metadata's score_unit_mm)")
    ks = [int(x) for x in horizons]
    seqs = {sid: Participant(sid, [video]) for sid, video in real.items()}
    rows = anchor_rows(seqs, ks, predictor)
    source_rows = {}
    if source is not None:
        src = {source.id: in_metres(source, source_unit_mm)}
        src_rows = anchor_rows(src, ks, predictor)
        source_rows = {k: _arrays(src, src_rows[src_rows["k"] == k]) for k in ks}
    blocks = []
    for sid in seqs:
        for k in ks:
            cell = rows[(rows["participant"] == sid) & (rows["k"] == k)].reset_index(drop=True)
            trainings = {f"trained-{source.id}": source_rows[k]} if source is not None else {}
            blocks += _sequence_cell(seqs, sid, cell, k, trainings, methods, alpha, bounds, predictor)
    out = pd.concat(blocks, ignore_index=True)
    out["covered"] = out["covered"].astype("boolean")
    return out[REGION_COLUMNS]


def _sequence_cell(seqs: dict, sid: str, cell: pd.DataFrame, k: int, trainings: dict, methods, alpha: float,
                   bounds, predictor: str) -> list[pd.DataFrame]:
    """The regions of one sequence and horizon: its anchors ``cell`` cut by :func:`time_parts`,
    the untrained methods once, the learned ones per training (``trainings``: the source's
    rows by split suffix; the sequence's own first part is added)."""
    if len(cell) < 8:
        raise ValueError(f"real sequence {sid}: {len(cell)} anchors at k={k}, too few to split")
    own, cal_pos, test_pos = time_parts(cell["anchor"].to_numpy(), k, bounds)
    if len(cal_pos) < 2 or len(test_pos) < 2:
        raise ValueError(f"real sequence {sid}: {len(cell)} anchors at k={k} leave {len(cal_pos)} calibration "
                         f"and {len(test_pos)} test anchors after the {k}-frame guards: too short to split")
    cal, test = _arrays(seqs, cell.iloc[cal_pos]), _arrays(seqs, cell.iloc[test_pos])
    trainings = {**trainings, "trained-first-quarter": _arrays(seqs, cell.iloc[own])}
    untrained = _cell(methods, alpha, k, None, cal, test, learned=False)   # the same in both trainings
    order = {m: i for i, m in enumerate(methods)}
    out = []
    for training, train in trainings.items():
        if len(train.score) < MIN_TRAIN_ROWS:
            raise ValueError(f"real sequence {sid}, {training}: {len(train['score'])} training anchors at "
                             f"k={k}, at least {MIN_TRAIN_ROWS} are needed")
        block = pd.concat([untrained, _cell(methods, alpha, k, train, cal, test, learned=True)], ignore_index=True)
        block = block.sort_values("method", key=lambda m: m.map(order), kind="stable", ignore_index=True)
        block.insert(0, "split", f"real:{sid}/{training}")
        block["sequence"], block["training"], block["predictor"], block["k"] = sid, training, predictor, k
        block["score"] = "geodesic"
        out.append(block)
    return out


def real_rank_tables(regions: pd.DataFrame, block_frames: int | None = None, n_resamples: int | None = None,
                     seed: int = 0, alpha: float = 0.1) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The rank table and the sigma-quartile coverages of :func:`real_regions`.

    Parameters
    ----------
    regions : pandas.DataFrame
        :func:`real_regions`.
    block_frames, n_resamples, seed
        The block bootstrap of the rank table (default
        :data:`egocp.study.uncertainty.BLOCK_FRAMES` frames,
        :data:`~egocp.study.uncertainty.RESAMPLES` resamples); the quartile table chooses its
        block on each method's calibration rows.
    alpha : float
        The level ``regions`` were calibrated at (the quartile table recalibrates).

    Returns
    -------
    ranks : pandas.DataFrame
        :data:`egocp.study.uncertainty.SIGMA_RANK_COLUMNS` (every sigma method's Spearman with
        the held-out scores, its interval, its paired difference from ``speed``, the best
        learned causal sigma chosen on the calibration rows) and :data:`RANK_EXTRA_COLUMNS`
        (``n_cal``: calibration rows).
    quartiles : pandas.DataFrame
        :func:`egocp.study.quartiles.sigma_quartile_table` (coverage per
        calibration-edged quartile of each method's sigma, and standard CP's on the same
        quartiles, with intervals).
    """
    from egocp.study.quartiles import sigma_quartile_table
    from egocp.study.uncertainty import BLOCK_FRAMES, RESAMPLES, SIGMA_RANK_COLUMNS, sigma_rank_table

    bf = BLOCK_FRAMES if block_frames is None else int(block_frames)
    nr = RESAMPLES if n_resamples is None else int(n_resamples)
    ranks = sigma_rank_table(regions, block_frames=bf, n_resamples=nr, seed=seed)
    keys = ["split", "k", "method"]
    facts = (regions.groupby(keys, sort=False)
             .agg(sequence=("sequence", "first"), training=("training", "first"), trained_on=("trained_on", "first"),
                  training_rows=("training_rows", "first"), n_cal=("role", lambda r: int((r == "calibration").sum())))
             .reset_index())
    ranks = ranks.merge(facts, on=keys, how="left")
    ranks = _with_leader(regions, ranks, bf, nr, seed)[SIGMA_RANK_COLUMNS + RANK_EXTRA_COLUMNS]
    quartiles = sigma_quartile_table(regions, alpha=alpha, n_resamples=nr, seed=seed)
    return ranks, quartiles


def _with_leader(regions: pd.DataFrame, ranks: pd.DataFrame, block_frames: int, n_resamples: int,
                 seed: int) -> pd.DataFrame:
    """``ranks`` with each cell's ``leader`` (the causal ranked sigma, ``method_names(causal=True,
    ranked=True)`` of :mod:`egocp.study.methods`, with the highest test Spearman; the leaky
    ablation sees the future and is never a leader: a description of the test outcome, never used to choose a method)
    and each method's paired difference from it, ``vs_leader`` with its interval, on the
    resamples :func:`egocp.study.uncertainty.sigma_rank_table` used (the same seed, rows
    and blocks), so that a sentence can say whether the leader ranks above the others."""
    from egocp.conformal.intervals import pearson_rows
    from egocp.study.methods import method_names
    from egocp.study.uncertainty import cell_resamples, interval_of, resampled_ranks

    ranks = ranks.copy()
    for col in ("vs_leader", "vs_leader_lo", "vs_leader_hi"):
        ranks[col] = np.nan
    ranks["leader"] = ""
    test = regions[(regions["role"] == "test") & regions["sigma"].notna()]
    for (split, k), at in ranks.groupby(["split", "k"], sort=False).groups.items():
        cell = ranks.loc[at]
        causal = cell[cell["method"].isin(method_names(causal=True, ranked=True)) & np.isfinite(cell["spearman"])]
        if causal.empty:
            continue
        leader = str(causal.loc[causal["spearman"].idxmax(), "method"])
        rows = test[(test["split"] == split) & (test["k"] == k)]
        reps, base = {}, None
        for method, g in rows.groupby("method", sort=False):
            g = g.sort_values(["video", "anchor"], kind="stable")
            if base is None:
                idx, _ = cell_resamples(g["anchor"].to_numpy(), g["video"].to_numpy(), block_frames, n_resamples,
                                        seed)
                base = (g[["video", "anchor"]].to_numpy(), resampled_ranks(g["score_value"].to_numpy(float), idx))
            if not np.array_equal(g[["video", "anchor"]].to_numpy(), base[0]):
                continue                        # another set of rows: no paired difference
            reps[method] = pearson_rows(resampled_ranks(g["sigma"].to_numpy(float), idx), base[1])
        lead_rho = float(causal["spearman"].max())
        for i in at:
            m = ranks.at[i, "method"]
            ranks.at[i, "leader"] = leader
            if m in reps and leader in reps:
                ranks.at[i, "vs_leader"] = ranks.at[i, "spearman"] - lead_rho
                ranks.at[i, "vs_leader_lo"], ranks.at[i, "vs_leader_hi"] = interval_of(reps[m] - reps[leader])
    return ranks
