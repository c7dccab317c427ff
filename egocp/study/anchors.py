"""The per-anchor table: one row per (participant, video, predictor, k, anchor).

Every result of the study is a summary of prediction errors at anchors. This module computes
them once, as a tidy :class:`pandas.DataFrame`, and the tables of :mod:`egocp.study.tables`,
the notebooks and ``results/anchors.parquet`` are group-bys and filters over it:

>>> anchors = anchor_table(dataset, predictions)                       # doctest: +SKIP
>>> anchors[(anchors.predictor == "lightglue") & anchors.fallback]     # doctest: +SKIP

Row order is the study's chronological order (docs/protocol.md): participants as given, then
predictor, horizon, videos in id order and anchors in frame order, so that within one
(participant, predictor, k) the first half of the rows is the within-participant calibration
set. Features of a model join on ``(video, anchor)`` (:func:`anchor_features`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.geometry import SCORE_KINDS, rotation_angle
from egocp.geometry import score as score_fn
from egocp.study.protocol import guard_after

__all__ = ["anchor_table", "ANCHOR_COLUMNS", "anchor_cell", "anchor_cells", "anchor_features",
           "anchor_refs", "score_column", "score_values", "anchor_errors", "prediction_digest", "write_anchor_table", "read_anchor_table",
           "fallback_overview", "prediction_overview"]

#: The columns of :func:`anchor_table`, in order (``activity`` only where labels are known).
ANCHOR_COLUMNS = ("participant", "video", "predictor", "backend", "k", "anchor", "order", "role",
                  "score_geodesic", "score_chordal", "score_vector", "rot_err_deg", "centre_err",
                  "displacement", "fallback", "fallback_cause", "activity",
                  "true_cx", "true_cy", "true_cz", "pred_cx", "pred_cy", "pred_cz")


def score_column(kind: str) -> str:
    """The anchor-table column of a score kind (``"geodesic"`` -> ``"score_geodesic"``)."""
    if kind not in SCORE_KINDS:
        raise ValueError(f"kind: expected one of {SCORE_KINDS}, got {kind!r}")
    return f"score_{kind}"


def anchor_errors(rows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Rotation error (radians) and camera-centre error (scene units) of ``rows``, each of shape
    (len(rows),): the two parts of the geodesic score, and what
    :func:`egocp.geometry.balanced_rotation_weight` balances (fit it on calibration rows only)."""
    return np.radians(rows["rot_err_deg"].to_numpy(float)), rows["centre_err"].to_numpy(float)


def score_values(rows: pd.DataFrame, kind: str, w_rot: float = 1.0) -> np.ndarray:
    """Scores of ``rows`` by kind: a stored column, or the geodesic score with weight ``w_rot``.

    Parameters
    ----------
    rows : pandas.DataFrame
        Rows of :func:`anchor_table`.
    kind : str
        One of :data:`~egocp.geometry.SCORE_KINDS` (the stored scores, ``w_rot = w_trans = 1``)
        or ``"balanced"``: ``sqrt(w_rot theta^2 + ||c - c_hat||^2)`` from ``rot_err_deg`` and
        ``centre_err`` (``w_rot`` from :func:`egocp.geometry.balanced_rotation_weight` of the
        calibration rows' :func:`anchor_errors`).
    w_rot : float
        The rotation weight of ``"balanced"`` (for the stored kinds it must be 1).

    Returns
    -------
    numpy.ndarray, shape (len(rows),)
    """
    if kind == "balanced":
        theta, centre = anchor_errors(rows)
        return np.sqrt(float(w_rot) * theta ** 2 + centre ** 2)
    if w_rot != 1.0:
        raise ValueError(f"w_rot: the stored {kind!r} scores have w_rot = 1; use kind='balanced' for another weight")
    return rows[score_column(kind)].to_numpy(float)


def _video_rows(participant_id, video, pred, name, activity) -> dict:
    i = np.searchsorted(video.frames, pred.anchors)
    prev = np.maximum(i - 1, 0)
    rows = {
        "participant": participant_id, "video": video.id, "predictor": name, "backend": pred.backend,
        "k": int(pred.k), "anchor": np.asarray(pred.anchors, dtype=np.int64),
        **{score_column(kind): score_fn(pred.true, pred.pred, kind) for kind in SCORE_KINDS},
        "rot_err_deg": np.degrees(rotation_angle(pred.true.R, pred.pred.R, check=False)),
        "centre_err": np.linalg.norm(pred.pred.c - pred.true.c, axis=1),
        "displacement": np.linalg.norm(video.poses.c[i] - video.poses.c[prev], axis=1),
        "fallback": np.asarray(pred.fallback, dtype=bool),
        "fallback_cause": np.asarray(pred.fallback_cause, dtype=str),
        **{f"true_c{a}": pred.true.c[:, j] for j, a in enumerate("xyz")},
        **{f"pred_c{a}": pred.pred.c[:, j] for j, a in enumerate("xyz")},
    }
    if activity is not None:
        rows["activity"] = activity(video.id, pred.anchors)
    return rows


def _activity_labeller(meta: dict | None):
    """``labels(video_id, frames)`` from a synthetic set's metadata, or None without labels."""
    if meta is None or not any("activity_runs" in v for p in meta.get("participants", {}).values()
                               for v in p.get("videos", {}).values()):
        return None
    from egocp.data.synthetic import activity_labels

    return lambda video_id, frames: activity_labels(meta, video_id, frames)


def anchor_table(participants: dict, predictions: dict, ks=None, meta: dict | None = None,
                 guard: bool = True) -> pd.DataFrame:
    """Every anchor of every predictor and horizon with its scores, errors and flags.

    Parameters
    ----------
    participants : dict of str to Participant
        The study's participants; their videos in id order.
    predictions : dict of str to dict
        ``{predictor name: {(video id, k): Prediction}}`` (:func:`egocp.predictors.predict_dataset`).
    ks : iterable of int, optional
        Horizons to include; default every horizon in ``predictions``.
    meta : dict, optional
        The synthetic set's metadata (``egocp_synthetic.json``): adds each anchor's activity
        label (for analysis only, never a model input).
    guard : bool
        Keep the within-participant test half ``k`` frames away from the calibration half:
        test anchors of the video where the halves meet, up to the last calibration anchor's
        target frame ``i + k``, get the role ``"guard"`` (kept and counted, in neither half),
        so that no calibration target frame is a test anchor. ``False`` gives the plain split
        of the paper (and of egocp before this option).

    Returns
    -------
    pandas.DataFrame
        One row per anchor, columns :data:`ANCHOR_COLUMNS`:

        - ``participant, video, predictor, backend, k`` (k in frames), ``anchor`` (frame
          number ``i``; the target is frame ``i + k``);
        - ``order``: position in the chronological order of its (participant, predictor, k),
          ``role``: ``"calibration"`` for the first half (``order < n // 2``), ``"guard"``
          for second-half anchors within ``k`` frames after the last calibration anchor in the
          same video (with ``guard``), else ``"test"`` (the within-participant protocol);
        - ``score_geodesic, score_chordal, score_vector``: the scores with ``w_rot = w_trans =
          1`` (scene units); ``rot_err_deg``: rotation error (degrees); ``centre_err``: camera
          centre error (scene units); ``displacement``: true ``||c_i - c_{i-1}||`` (0 at a
          video's first frame);
        - ``fallback`` (bool) and ``fallback_cause`` (``""`` where it did not fall back);
        - ``activity``: the synthetic world's label at the anchor, ``""`` without ``meta``;
        - ``true_cx, true_cy, true_cz, pred_cx, pred_cy, pred_cz``: true and predicted camera
          centre of the target frame ``i + k`` (scene units, the video's world frame).

    Raises
    ------
    KeyError
        Where a video of ``participants`` has no prediction at a requested horizon.
    """
    labels = _activity_labeller(meta)
    blocks = []
    for name, preds in predictions.items():
        horizons = sorted({int(k) for _, k in preds}) if ks is None else [int(k) for k in ks]
        for pid, participant in participants.items():
            for k in horizons:
                for video in participant.videos:
                    pred = preds.get((video.id, k))
                    if pred is None:
                        raise KeyError(f"predictor {name}: no predictions for video {video.id} at k={k}")
                    if len(pred):
                        blocks.append(pd.DataFrame(_video_rows(pid, video, pred, name, labels)))
    if not blocks:
        return _empty()
    table = pd.concat(blocks, ignore_index=True)
    if "activity" not in table:
        table["activity"] = ""
    cell = table.groupby(["participant", "predictor", "k"], sort=False)
    table["order"] = cell.cumcount().astype(np.int64)
    n = cell["anchor"].transform("size")
    table["role"] = np.where(table["order"] < n // 2, "calibration", "test")
    if guard:
        table["role"] = _guard_roles(table)
    return _in_table_order(table, predictions, participants)


def _in_table_order(table: pd.DataFrame, predictions, participants) -> pd.DataFrame:
    """Rows grouped by predictor first, then participant and k (the tables' job order), each
    cell in chronological order; columns :data:`ANCHOR_COLUMNS`."""
    table = table.copy()
    table["_p"] = table["predictor"].map({p: j for j, p in enumerate(predictions)})
    table["_q"] = table["participant"].map({p: j for j, p in enumerate(participants)})
    table = table.sort_values(["_p", "_q", "k", "order"], kind="stable").drop(columns=["_p", "_q"])
    return table[list(ANCHOR_COLUMNS)].reset_index(drop=True)


def _guard_roles(table: pd.DataFrame) -> np.ndarray:
    """Roles with ``"guard"`` for test anchors up to ``k`` frames after the last calibration
    anchor of their (participant, predictor, k) in the same video."""
    role = table["role"].to_numpy(object).copy()
    cal = table[table["role"] == "calibration"]
    last = cal.groupby(["participant", "predictor", "k"], sort=False).tail(1)
    for r in last.itertuples():
        same = ((table["participant"] == r.participant) & (table["predictor"] == r.predictor) & (table["k"] == r.k)
                & (table["video"] == r.video) & (table["role"] == "test")).to_numpy()
        role[guard_after(table["anchor"].to_numpy(), r.anchor, r.k, where=same)] = "guard"
    return role


def _empty() -> pd.DataFrame:
    dtypes = {"k": np.int64, "anchor": np.int64, "order": np.int64, "fallback": bool}
    return pd.DataFrame({c: pd.Series(dtype=dtypes.get(c, float if c.startswith(("score", "rot", "centre", "disp", "true_c", "pred_c"))
                                                      else object)) for c in ANCHOR_COLUMNS})


def anchor_cells(anchors: pd.DataFrame) -> dict:
    """``{(participant, predictor, k): rows}`` of an anchor table, each in chronological order."""
    return {key: rows for key, rows in anchors.groupby(["participant", "predictor", "k"], sort=False)}


def anchor_cell(cells: dict, participants, predictor: str, k: int, columns=None) -> pd.DataFrame:
    """The rows of one or more participants for one predictor and horizon, in the given order.

    Parameters
    ----------
    cells : dict
        From :func:`anchor_cells`.
    participants : str or iterable of str
    predictor : str
    k : int
    columns : list of str, optional
        The columns of an empty result (default :data:`ANCHOR_COLUMNS`).
    """
    pids = [participants] if isinstance(participants, str) else list(participants)
    parts = [cells[(p, predictor, int(k))] for p in pids if (p, predictor, int(k)) in cells]
    if not parts:
        return pd.DataFrame(columns=list(columns or ANCHOR_COLUMNS))
    return pd.concat(parts) if len(parts) > 1 else parts[0]


def _by_video(rows: pd.DataFrame):
    """Contiguous (video id, positions, anchors) blocks of ``rows`` in row order."""
    vids = rows["video"].to_numpy()
    anchors = rows["anchor"].to_numpy()
    if len(vids) == 0:
        return
    cuts = np.flatnonzero(vids[1:] != vids[:-1]) + 1
    for start, stop in zip(np.r_[0, cuts], np.r_[cuts, len(vids)]):
        yield vids[start], np.arange(start, stop), anchors[start:stop]


def _videos_of(participants: dict) -> dict:
    return {v.id: v for p in participants.values() for v in p.videos}


def anchor_features(participants: dict, rows: pd.DataFrame, leaky: bool = False) -> np.ndarray:
    """The 20 kinematic features of the anchors in ``rows`` (row order).

    Parameters
    ----------
    participants : dict of str to Participant
        Where the rows' videos come from.
    rows : pandas.DataFrame
        Rows of :func:`anchor_table` (``video, anchor`` and, for ``leaky``, ``k``).
    leaky : bool
        The leakage ablation's 18 features of the target frame's local motion, poses up to
        ``i + k`` (:func:`egocp.difficulty.leaky_features`; they read the poses only, never
        the rows' predictions or scores).

    Returns
    -------
    numpy.ndarray, shape (len(rows), 20), or (len(rows), 18) with ``leaky``
    """
    from egocp.difficulty import FEATURE_NAMES, LEAKY_FEATURE_NAMES, kinematic_features, leaky_features

    videos = _videos_of(participants)
    out = np.zeros((len(rows), len(LEAKY_FEATURE_NAMES) if leaky else len(FEATURE_NAMES)))
    ks = rows["k"].to_numpy() if leaky else None
    for vid, pos, anchors in _by_video(rows):
        if leaky:
            for k in np.unique(ks[pos]):
                m = ks[pos] == k
                out[pos[m]] = leaky_features(videos[vid], anchors[m], int(k))
        else:
            out[pos] = kinematic_features(videos[vid], anchors)
    return out


def anchor_refs(participants: dict, rows: pd.DataFrame) -> list:
    """``(Video, frame)`` of every row, for an image backbone (:meth:`Backbone.embed`)."""
    videos = _videos_of(participants)
    return [(videos[v], int(a)) for v, a in zip(rows["video"], rows["anchor"])]


# --- the table on disk -------------------------------------------------------------------------

#: Key of the Parquet schema metadata that records what a stored table was computed from.
PROVENANCE_KEY = b"egocp.anchor_table"


def prediction_digest(pred) -> str:
    """SHA-256 (hex, 16 characters) of one :class:`~egocp.predictors.Prediction`'s content:
    anchors, true and predicted poses, fallback flags and causes, backend."""
    import hashlib

    h = hashlib.sha256()
    for arr in (pred.anchors, pred.true.R, pred.true.c, pred.pred.R, pred.pred.c, pred.fallback):
        a = np.ascontiguousarray(arr)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    h.update("|".join(map(str, pred.fallback_cause)).encode())
    h.update(str(pred.backend).encode())
    return h.hexdigest()[:16]


def _provenance(predictions: dict, guard: bool, activity: bool) -> dict:
    return {"guard": bool(guard), "activity": bool(activity),
            "digests": {name: {f"{vid}|{int(k)}": prediction_digest(p) for (vid, k), p in preds.items()}
                        for name, preds in predictions.items()}}


def write_anchor_table(table: pd.DataFrame, path, predictions: dict, guard: bool = True):
    """Write an anchor table as Parquet (pyarrow), atomically, with what it was computed from.

    The file's schema metadata records a digest of every prediction the rows summarise
    (:func:`prediction_digest`) and the ``guard`` option, so that :func:`read_anchor_table`
    can tell whether the file still describes a given set of predictions.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`anchor_table`.
    path : str or Path
        Destination (``.parquet``).
    predictions : dict
        The ``{predictor: {(video id, k): Prediction}}`` the table was computed from.
    guard : bool
        The ``guard`` the table was computed with.
    """
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    from egocp._io import atomic_write

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    info = _provenance(predictions, guard, bool((table["activity"] != "").any()) if len(table) else False)
    arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), PROVENANCE_KEY: json.dumps(info, sort_keys=True).encode()})
    return atomic_write(path, lambda tmp: pq.write_table(arrow, tmp), suffix=".parquet.tmp")


def read_anchor_table(path, participants: dict, predictions: dict, ks=None, meta: dict | None = None,
                      guard: bool = True) -> pd.DataFrame | None:
    """The rows of a stored anchor table that :func:`anchor_table` would compute, or None.

    The stored table is used only where it describes exactly the given predictions: every
    ``(video, k)`` of ``participants``' videos and ``ks`` has a stored digest equal to the
    prediction's (:func:`prediction_digest`), with the same ``guard``, and with activity labels
    where ``meta`` has them. Rows are then filtered to ``participants``, ``predictions`` and
    ``ks`` and put in :func:`anchor_table`'s order, so the result equals a fresh computation.

    Returns
    -------
    pandas.DataFrame or None
        None where the file is missing, unreadable or describes other predictions.
    """
    import json
    from pathlib import Path

    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        return None
    try:
        schema = pq.read_schema(path)
        info = json.loads((schema.metadata or {})[PROVENANCE_KEY])
    except Exception:  # not our file, or written before provenance was recorded
        return None
    if info.get("guard") != bool(guard) or (_activity_labeller(meta) is not None and not info.get("activity")):
        return None
    wanted_ks = None if ks is None else {int(k) for k in ks}
    videos = {v.id for p in participants.values() for v in p.videos}
    for name, preds in predictions.items():
        stored = info.get("digests", {}).get(name, {})
        for (vid, k), pred in preds.items():
            if vid in videos and (wanted_ks is None or int(k) in wanted_ks):
                if stored.get(f"{vid}|{int(k)}") != prediction_digest(pred):
                    return None
    table = pd.read_parquet(path, engine="pyarrow")
    keep = (table["participant"].isin(list(participants)) & table["predictor"].isin(list(predictions))
            & (table["k"].isin(sorted(wanted_ks)) if wanted_ks is not None else True))
    return _in_table_order(table[keep], predictions, participants)


def fallback_overview(anchors: pd.DataFrame, ks=None, by_participant: bool = False) -> pd.DataFrame:
    """What ran, from the per-anchor table: one row per (predictor, k), or per (predictor,
    participant, k), with the fallback rate in all and by cause.

    Parameters
    ----------
    anchors : pandas.DataFrame
        :func:`anchor_table` (``results/anchors.parquet``).
    ks : iterable of int, optional
        The horizons to show (default every one the table holds); one without anchors gets a
        row of zeros.
    by_participant : bool

    Returns
    -------
    pandas.DataFrame
        ``predictor, backend, [participant,] k, anchors, fallback`` and one column per cause of
        :data:`~egocp.predictors.FALLBACK_CAUSES`: fractions of ``anchors`` (the causes add up
        to ``fallback``), as :func:`prediction_overview` gives them from
        the predictions.
    """
    from egocp.predictors import FALLBACK_CAUSES

    ks = sorted(int(k) for k in pd.unique(anchors["k"])) if ks is None else [int(k) for k in ks]
    rows = anchors[anchors["k"].isin(ks)]
    causes = pd.get_dummies(rows["fallback_cause"].where(rows["fallback"], "")).reindex(
        columns=list(FALLBACK_CAUSES), fill_value=False).astype(np.int64)
    counted = pd.concat([rows[["predictor", "participant", "k"]], causes], axis=1).assign(
        anchors=1, fallback=rows["fallback"].to_numpy(np.int64))
    keys = ["predictor", "participant", "k"] if by_participant else ["predictor", "k"]
    rates = ["fallback", *FALLBACK_CAUSES]
    table = counted.groupby(keys, sort=False)[["anchors", *rates]].sum()
    names = [str(p) for p in pd.unique(anchors["predictor"])]
    if not by_participant:   # every (predictor, k) asked for, with 0 anchors where none
        table = table.reindex(pd.MultiIndex.from_product([names, ks], names=keys), fill_value=0)
    table = table.reset_index()
    backends = {n: ", ".join(sorted(set(g))) for n, g in anchors.groupby("predictor", sort=False)["backend"]}
    table.insert(1, "backend", table["predictor"].map(backends))
    table[rates] = table[rates].astype(float).div(table["anchors"].clip(lower=1), axis=0)
    if by_participant:
        table = table.sort_values(["predictor", "participant", "k"], key=lambda c: c.map(
            {n: i for i, n in enumerate(names)}) if c.name == "predictor" else c, kind="stable")
    return table.reset_index(drop=True)


def prediction_overview(predictions: dict, horizons, participants=None, by_participant: bool = False) -> pd.DataFrame:
    """What ran: one row per (predictor, k), or per (predictor, participant, k).

    Parameters
    ----------
    predictions : dict of str to dict
        ``{name: {(video id, k): Prediction}}`` (:func:`egocp.predictors.predict_dataset` per predictor).
    horizons : list of int
    participants : list of str, optional
        Restrict the counts to those participants' videos.
    by_participant : bool
        One row per participant too (:func:`egocp.predictors.fallback_table`).

    Returns
    -------
    pandas.DataFrame
        ``predictor, backend, [participant,] k, anchors, fallback`` and one column per
        fallback cause (:data:`~egocp.predictors.FALLBACK_CAUSES`); ``fallback`` and the
        causes are fractions of ``anchors`` and the causes add up to ``fallback``.
    """
    from egocp.predictors import FALLBACK_CAUSES, fallback_table

    rates = ["fallback", *FALLBACK_CAUSES]
    ks = [int(k) for k in horizons]
    table = fallback_table(predictions, participants=participants, fractions=False)
    table = table[table.k.isin(ks)]
    if not by_participant:  # every (predictor, k) asked for, with 0 anchors where none
        cells = pd.MultiIndex.from_product([list(predictions), ks], names=["predictor", "k"])
        table = table.groupby(["predictor", "k"])[["anchors", *rates]].sum().reindex(cells, fill_value=0).reset_index()
    backends = {name: ", ".join(sorted({p.backend for p in preds.values()})) for name, preds in predictions.items()}
    table = table.assign(backend=table.predictor.map(backends)).astype({"anchors": np.int64})
    table[rates] = table[rates].astype(float).div(table.anchors.clip(lower=1), axis=0)
    keys = ["predictor", "backend", "participant", "k"] if by_participant else ["predictor", "backend", "k"]
    return table[keys + ["anchors", *rates]].reset_index(drop=True)
