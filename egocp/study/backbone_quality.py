"""How well Stage 1 predicts difficulty, per image backbone, on participants it never saw.

Stage 1 regresses the log score on an image embedding of the anchor frame; its sigma is only
as useful as its ranking of frames. :func:`stage1_quality` measures that ranking on the test
participants' anchors with two rank correlations:

* ``rho_score``: Spearman's rho of sigma with the realised score of the same anchor;
* ``rho_activity``: Spearman's rho of sigma with the median realised score of the anchor's
  activity (the synthetic world's per-frame label: chopping, walking, ...), i.e. whether Stage 1
  orders the activities as their difficulty does, whatever the frame-to-frame noise.

The Bridge (which distils Stage 1 into kinematic features) and the kinematic model are reported
beside it on the same anchors, so a row says what the images add.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from egocp.study.anchors import anchor_features, anchor_refs

__all__ = ["stage1_quality", "fit_other_backbones", "held_out_rows", "quality_sentence", "QUALITY_COLUMNS",
           "OTHER_BACKBONES"]

#: Columns of :func:`stage1_quality`.
QUALITY_COLUMNS = ("backbone", "predictor", "k", "n", "rho_score", "rho_activity", "rho_bridge", "rho_kinematic",
                   "n_activities", "rho_score_lo", "rho_score_hi", "block_rows", "rho_seen", "n_seen")

#: The backbones :func:`fit_other_backbones` adds by default: the handcrafted statistics, DISK
#: (pretrained) and the small CNN trained from scratch on the source's frames (the baseline).
OTHER_BACKBONES = ("image-stats", "disk", "small-cnn")


def _spearman(a, b) -> float:
    from scipy.stats import spearmanr

    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(spearmanr(a, b).statistic)


def held_out_rows(anchors: pd.DataFrame, test_participants, predictor: str = "const-vel", k: int = 10,
                  stride: int = 8) -> pd.DataFrame:
    """The held-out anchors :func:`stage1_quality` and the probe evaluate (``stride`` below).

    Parameters
    ----------
    anchors : pandas.DataFrame
        The per-anchor table.
    test_participants : iterable of str
    predictor : str
    k : int
    stride : int
        The anchors whose frame number is a multiple of ``stride`` (the frames the ``stage1``
        method embeds at test time, :class:`egocp.study.methods.Stage1CP`); where no anchor
        sits on that grid, every ``stride``-th anchor instead.

    Raises
    ------
    ValueError
        For a bad ``stride``, or where no anchor is left.
    """
    if int(stride) != stride or stride < 1:
        raise ValueError(f"stride: must be a positive integer, got {stride!r}")
    rows = anchors[(anchors.predictor == predictor) & (anchors.k == int(k))
                   & anchors.participant.isin(list(test_participants))]
    grid = rows[rows["anchor"].to_numpy(np.int64) % int(stride) == 0]
    rows = grid if len(grid) else rows.iloc[:: int(stride)]
    if not len(rows):
        raise ValueError(f"no anchors of {predictor} at k={k} for participants {list(test_participants)}")
    return rows


def stage1_quality(participants: dict, anchors: pd.DataFrame, fitted: dict, test_participants, predictor: str = "const-vel",
                   k: int = 10, stride: int = 8) -> pd.DataFrame:
    """Rank correlations of each backbone's Stage-1 sigma with realised difficulty.

    Parameters
    ----------
    participants : dict of str to Participant
        Where the anchors' videos (and frames) come from.
    anchors : pandas.DataFrame
        The per-anchor table (:func:`egocp.study.anchors.anchor_table`), with ``activity`` labels
        where the data has them.
    fitted : dict
        ``{label: (DifficultyModels, Backbone)}``: the models trained on the source
        participant with that backbone (:func:`egocp.difficulty.fit_difficulty_models`).
    test_participants : iterable of str
        Participants the models never saw.
    predictor : str
        Whose scores are the realised difficulty.
    k : int
        Horizon (frames).
    stride : int
        The test anchors whose frame number is a multiple of ``stride`` are embedded (images
        cost time): the frames the ``stage1`` method embeds at test time
        (:class:`egocp.study.methods.Stage1CP`), so each is rendered and embedded once a run;
        where no anchor sits on that grid, every ``stride``-th anchor instead.

    Returns
    -------
    pandas.DataFrame
        One row per backbone, columns :data:`QUALITY_COLUMNS`: ``n`` anchors evaluated,
        ``rho_score`` and ``rho_activity`` (module docstring; NaN without activity labels),
        ``rho_bridge`` and ``rho_kinematic`` (the same rank correlation with the score for the
        Bridge trained on that backbone's Stage 1 and for the kinematic model), ``n_activities``,
        and the block-bootstrap 95% interval of ``rho_score`` (``rho_score_lo``, ``rho_score_hi``;
        blocks of ``block_rows`` rows, :data:`egocp.study.uncertainty.BLOCK_FRAMES` frames, within
        each video); ``rho_seen``, ``rho_score`` on the ``n_seen`` anchors whose activity the
        source participant (``DifficultyModels.source``) shows too: Stage 1 never saw the others'
        stations, so a gap between the two says how much of its ranking fails by extrapolation.
    """
    from egocp.conformal.intervals import spearman_interval
    from egocp.difficulty.pipeline import embed_shared, prepare_embeddings
    from egocp.study.uncertainty import RESAMPLES, block_rows

    rows = held_out_rows(anchors, test_participants, predictor, k, stride)
    videos = rows["video"].to_numpy()
    block = block_rows(rows["anchor"].to_numpy(), videos)
    score = rows["score_geodesic"].to_numpy(float)
    labels = rows["activity"].astype(str).to_numpy() if "activity" in rows else np.full(len(rows), "")
    has_labels = bool((labels != "").all())
    activity_score = (rows.groupby("activity")["score_geodesic"].transform("median").to_numpy(float)
                      if has_labels else None)
    feat = anchor_features(participants, rows)
    refs = anchor_refs(participants, rows)
    # every backbone's embeddings of the held-out frames, each frame rendered once for all of them
    embedded = embed_shared({label: backbone for label, (_, backbone) in fitted.items()}, refs)
    out = []
    for label, (models, backbone) in fitted.items():
        seen = _seen_activities(anchors, getattr(models, "source", None), predictor, k, labels, has_labels)
        sigma = models.stage1.sigma(prepare_embeddings(embedded[label], backbone.name))
        ci = spearman_interval(sigma, score, block=block, n_resamples=RESAMPLES, groups=videos, seed=0)
        out.append({"backbone": label, "predictor": predictor, "k": int(k), "n": len(rows),
                    "rho_score": _spearman(sigma, score), "rho_score_lo": ci.lo, "rho_score_hi": ci.hi,
                    "block_rows": int(block),
                    "rho_activity": _spearman(sigma, activity_score) if has_labels else float("nan"),
                    "rho_bridge": _spearman(models.bridge.sigma(feat), score),
                    "rho_kinematic": _spearman(models.kinematic.sigma(feat), score),
                    "n_activities": int(len(set(labels))) if has_labels else 0,
                    "rho_seen": _spearman(sigma[seen], score[seen]) if seen is not None else float("nan"),
                    "n_seen": int(seen.sum()) if seen is not None else 0})
    return pd.DataFrame(out, columns=list(QUALITY_COLUMNS))


def _seen_activities(anchors: pd.DataFrame, source, predictor: str, k: int, labels: np.ndarray,
                     has_labels: bool) -> np.ndarray | None:
    """Which of the held-out rows (``labels``) show an activity the source's anchors show too
    (None without labels or without a known source)."""
    if not has_labels or source is None:
        return None
    src = anchors[(anchors.participant == source) & (anchors.predictor == predictor) & (anchors.k == int(k))]
    return np.isin(labels, src["activity"].astype(str).unique())


def fit_other_backbones(participant, fitted: dict, names=OTHER_BACKBONES, cache_dir=None,
                        backbone_kwargs: dict | None = None, **fit_kwargs) -> tuple[dict, dict]:
    """Difficulty models for further backbones beside the one that ran, for :func:`stage1_quality`.

    Parameters
    ----------
    participant : Participant
        The source participant.
    fitted : dict
        ``{backbone name: (DifficultyModels, Backbone)}`` already trained (the study's own).
    names : iterable of str
        Backbones to add (:func:`egocp.difficulty.get_backbone` names); one whose weights are
        not on this machine is skipped and reported. A trained backbone
        (:data:`egocp.difficulty.TRAINED_BACKBONES`: the small CNN) learns from ``participant``
        with the rows and target of Stage 1 (``k``, ``stage1_stride`` of ``fit_kwargs``).
    cache_dir : Path, optional
        The embedding cache.
    backbone_kwargs : dict, optional
        ``{name: keyword arguments}`` for :func:`egocp.difficulty.get_backbone` (the small
        CNN's ``config``, for example).
    **fit_kwargs
        Passed to :func:`egocp.difficulty.fit_difficulty_models` (``k``, ``stage1_stride``,
        configs); the leakage ablation and the quantile model (which
        :func:`stage1_quality` does not read) are not trained again.

    Returns
    -------
    fitted : dict
        ``fitted`` with the new entries.
    skipped : dict
        ``{name: why}`` for the backbones that could not be built.
    """
    from egocp.difficulty import TRAINED_BACKBONES, MissingWeightsError, fit_difficulty_models, get_backbone

    out, skipped = dict(fitted), {}
    for name in names:
        if name in out:
            continue
        trained = ({"source": participant, "k": fit_kwargs.get("k", 10),
                    "stage1_stride": fit_kwargs.get("stage1_stride", 1)} if name in TRAINED_BACKBONES else {})
        try:
            backbone = get_backbone(name, **{"cache_dir": cache_dir, "progress": False, **trained,
                                             **(backbone_kwargs or {}).get(name, {})})
        except MissingWeightsError as exc:
            skipped[name] = str(exc).split(";")[0]
            continue
        models = fit_difficulty_models(participant, backbone, **{"leaky_ks": (), "quantile_level": None,
                                                                  **fit_kwargs})
        out[name] = (models, backbone)
    return out, skipped


def quality_sentence(quality: pd.DataFrame) -> str:
    """The page's sentence on Stage 1's ranking per backbone, best first (empty without rows)."""
    q = quality.dropna(subset=["rho_score"]).sort_values("rho_score", ascending=False)
    if not len(q):
        return ""
    parts = [f"{r.backbone} rho = {r.rho_score:.2f}" + ("" if np.isnan(r.rho_activity) else
                                                          f" (activity order {r.rho_activity:.2f})")
             for r in q.itertuples()]
    best = q.iloc[0]
    verdict = ("no backbone's sigma ranks the held-out scores usefully (rho < 0.2)" if best.rho_score < 0.2 else
               f"{best.backbone} ranks them best")
    return (f"- **Stage 1 per backbone** (Spearman's rho of sigma with the realised score on {int(best.n)} anchors of "
            f"participants the models never saw): " + "; ".join(parts) + f"; {verdict}; the kinematic model reaches "
            f"{best.rho_kinematic:.2f} on the same anchors without images.")
