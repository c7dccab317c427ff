"""Does an image backbone see which station a frame shows? A linear probe for the activity.

Stage 1 can only rank frames by difficulty through what its embedding encodes. The synthetic
world labels every frame with its activity (chopping at the counter, washing at the sink,
walking, a glance, ...; the metadata's label, never a model input), and the activity sets the
head motion: an embedding that cannot tell the activities apart cannot carry the difficulty
that comes with them. The probe measures that directly:

1. a multinomial logistic regression (scikit-learn's ``LogisticRegression``, L2 penalty with
   ``C`` fixed in advance, on features standardised with the training rows' mean and standard
   deviation) is fitted on the source participant's embeddings (P01's Stage-1 rows, the frames
   Stage 1 trains on) and their activity labels;
2. it predicts the activity of held-out participants' frames (the frames
   :func:`egocp.study.backbone_quality.stage1_quality` evaluates, so every embedding is
   computed once a run); test frames of an activity the source never shows cannot be
   predicted and are left out (counted in ``n_unseen``);
3. accuracy and balanced accuracy (the mean of the per-activity recalls) against two chance
   levels, with a block-bootstrap 95% interval of the accuracy
   (:func:`egocp.conformal.intervals.coverage_interval` over blocks of
   :data:`egocp.study.uncertainty.BLOCK_FRAMES` video frames, within each video).

Columns of :func:`probe_table` (:data:`PROBE_COLUMNS`):

=====================  ====================================================================
``backbone``           the embedding probed
``source``             the training participant
``n_train``            training rows (source frames)
``n_test``             held-out frames scored (of an activity the source shows)
``n_unseen``           held-out frames left out: their activity never occurs in the source
``n_classes``          activities in the training rows
``classes``            their names, ``;``-separated
``accuracy``           fraction of the ``n_test`` frames whose activity is predicted right
``accuracy_lo/_hi``    its block-bootstrap 95% interval
``balanced_accuracy``  mean recall over the activities present in the test frames
``chance_majority``    accuracy of always predicting the source's most frequent activity
                       (``majority_class``): that activity's share of the test frames
``chance_uniform``     ``1 / n_classes``, guessing uniformly; also balanced accuracy's chance
``majority_class``     the source's most frequent activity
``above_chance``       ``accuracy_lo`` exceeds both chance levels
``block_rows``         rows per bootstrap block; ``n_resamples`` resamples
``rho_activity_sigma`` Spearman's rho of the held-out scores with the source's median score
                       (its training rows) of each frame's *predicted* activity, over all
                       ``n_sigma`` held-out frames (unseen activities included: they get the
                       activity the probe picks), with ``_lo``/``_hi``, its block-bootstrap 95%
                       interval
=====================  ====================================================================

``rho_activity_sigma`` is a diagnostic, never a sigma method: it needs the activity labels of
the source to train the probe, and the labels are for analysis only (docs/data.md). It says how
well the held-out frames would be ranked by a difficulty read off the image through the
activity alone; beside Stage 1's ``rho_score``
(:func:`egocp.study.backbone_quality.stage1_quality`) on the same frames it separates "the
image does not show it" from "Stage 1's regression does not extract it".
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["linear_probe", "probe_scores", "probe_table", "probe_backbones", "PROBE_COLUMNS", "PROBE_C"]

#: Columns of :func:`probe_table`.
PROBE_COLUMNS = ("backbone", "source", "n_train", "n_test", "n_unseen", "n_classes", "classes", "accuracy",
                 "accuracy_lo", "accuracy_hi", "balanced_accuracy", "chance_majority", "chance_uniform",
                 "majority_class", "above_chance", "block_rows", "n_resamples", "rho_activity_sigma",
                 "rho_activity_sigma_lo", "rho_activity_sigma_hi", "n_sigma")

#: Inverse L2 strength of the probe (scikit-learn's default), fixed before any evaluation.
PROBE_C = 1.0


def linear_probe(X_train, y_train, X_test, C: float = PROBE_C, max_iter: int = 2000, seed: int = 0) -> np.ndarray:
    """Fit the probe on training embeddings and predict the test rows' labels.

    Parameters
    ----------
    X_train : array_like, shape (N, D)
        Training embeddings.
    y_train : array_like of str, shape (N,)
        Their labels (at least two distinct).
    X_test : array_like, shape (M, D)
    C : float
        Inverse L2 penalty of ``LogisticRegression``.
    max_iter : int
        L-BFGS iterations.
    seed : int

    Returns
    -------
    numpy.ndarray, shape (M,)
        Predicted labels (of ``y_train``'s classes).

    Notes
    -----
    With more dimensions than training rows (raw thumbnails: 5376 values, a few hundred
    rows) the standardised features are first projected onto the span of the standardised
    training rows (their right singular vectors). The L2-penalised solution lies in that span
    (representer theorem) and the intercept is not penalised, so the fit and its predictions
    are the same as on all ``D`` columns, at the cost of an ``N``-column problem (on the quick
    profile's 133 x 5376 thumbnails: 0.3 s instead of 5.5 s).
    """
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    X_train, X_test = np.asarray(X_train, float), np.asarray(X_test, float)
    y_train = np.asarray(y_train)
    if X_train.ndim != 2 or X_test.ndim != 2 or X_train.shape[1] != X_test.shape[1]:
        raise ValueError(f"X_train, X_test: expected (N, D) and (M, D), got {X_train.shape} and {X_test.shape}")
    if y_train.shape != (len(X_train),):
        raise ValueError(f"y_train: expected shape ({len(X_train)},), got {y_train.shape}")
    for name, X in (("X_train", X_train), ("X_test", X_test)):
        if not np.isfinite(X).all():
            raise ValueError(f"{name}: non-finite value at row {int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])}")
    if len(np.unique(y_train)) < 2:
        raise ValueError(f"y_train: a probe needs at least two classes, got {np.unique(y_train).tolist()}")
    if not len(X_test):
        return np.empty(0, dtype=y_train.dtype)
    scaler = StandardScaler().fit(X_train)
    Z_train, Z_test = scaler.transform(X_train), scaler.transform(X_test)
    if Z_train.shape[1] > len(Z_train):
        _, sv, vt = np.linalg.svd(Z_train, full_matrices=False)
        keep = sv > sv[0] * max(Z_train.shape) * np.finfo(float).eps if sv.size and sv[0] > 0 else sv > 0
        Z_train, Z_test = Z_train @ vt[keep].T, Z_test @ vt[keep].T
    model = LogisticRegression(C=float(C), max_iter=int(max_iter), random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)   # separable classes: the weights keep growing
        model.fit(Z_train, y_train)
    return model.predict(Z_test)


def probe_scores(y_true, y_pred, y_train, anchors=None, videos=None, n_resamples: int | None = None,
                 seed: int = 0) -> dict:
    """Accuracy, balanced accuracy, chance levels and the accuracy's block-bootstrap interval.

    Parameters
    ----------
    y_true, y_pred : array_like of str, shape (M,)
        Test labels and predictions, in time order within each video.
    y_train : array_like of str, shape (N,)
        The training labels (for the chance levels).
    anchors : array_like of int, shape (M,), optional
        Frame numbers of the test rows (for the block length); default consecutive rows.
    videos : array_like, shape (M,), optional
        Video of each test row (blocks never span two).
    n_resamples : int, optional
        Default :data:`egocp.study.uncertainty.RESAMPLES`.
    seed : int

    Returns
    -------
    dict
        The numeric columns of :data:`PROBE_COLUMNS` from ``n_test`` on (``n_unseen``,
        ``backbone`` and ``source`` excepted).
    """
    from sklearn.metrics import balanced_accuracy_score

    from egocp.conformal.intervals import coverage_interval
    from egocp.study.uncertainty import RESAMPLES, block_rows

    y_true, y_pred, y_train = np.asarray(y_true), np.asarray(y_pred), np.asarray(y_train)
    if y_pred.shape != y_true.shape or y_true.ndim != 1:
        raise ValueError(f"y_true, y_pred: expected two arrays of one shape (M,), got {y_true.shape}, {y_pred.shape}")
    n_resamples = RESAMPLES if n_resamples is None else int(n_resamples)
    classes, counts = np.unique(y_train, return_counts=True)
    majority = str(classes[np.argmax(counts)])
    out = {"n_test": int(len(y_true)), "n_classes": int(len(classes)), "classes": ";".join(map(str, classes)),
           "chance_uniform": 1.0 / len(classes) if len(classes) else float("nan"), "majority_class": majority,
           "n_resamples": n_resamples}
    if not len(y_true):
        return {**out, "accuracy": float("nan"), "accuracy_lo": float("nan"), "accuracy_hi": float("nan"),
                "balanced_accuracy": float("nan"), "chance_majority": float("nan"), "above_chance": False,
                "block_rows": 0}
    frames = np.arange(len(y_true)) if anchors is None else np.asarray(anchors)
    rows = block_rows(frames, videos)
    ci = coverage_interval(y_true == y_pred, block=rows, n_resamples=n_resamples,
                           groups=None if videos is None else np.asarray(videos), seed=seed)
    chance_majority = float(np.mean(y_true == majority))
    return {**out, "accuracy": ci.estimate, "accuracy_lo": ci.lo, "accuracy_hi": ci.hi,
            "balanced_accuracy": float(balanced_accuracy_score(y_true, y_pred)),
            "chance_majority": chance_majority,
            "above_chance": bool(ci.lo > max(chance_majority, out["chance_uniform"])), "block_rows": int(rows)}


def probe_table(participants: dict, anchors: pd.DataFrame, backbones: dict, source: str, test_participants,
                train_stride: int = 1, test_stride: int = 8, predictor: str = "const-vel", k: int = 10,
                C: float = PROBE_C, seed: int = 0) -> pd.DataFrame:
    """The linear probe of every backbone: train on the source's frames, test on held-out ones.

    Parameters
    ----------
    participants : dict of str to Participant
        Where the frames come from (images rendered or read by each backbone).
    anchors : pandas.DataFrame
        The per-anchor table with its ``activity`` labels (synthetic data).
    backbones : dict of str to Backbone
        ``{label: backbone}``; raw embeddings go through
        :func:`egocp.difficulty.pipeline.prepare_embeddings` as Stage 1's do.
    source : str
        The training participant.
    test_participants : iterable of str
        Held-out participants.
    train_stride : int
        Every ``train_stride``-th source anchor of ``predictor`` at ``k``, in time order: the
        rows Stage 1 trains on with the same stride
        (:func:`egocp.difficulty.pipeline.stage1_targets`).
    test_stride : int
        The held-out anchors of :func:`egocp.study.backbone_quality.held_out_rows`.
    predictor, k : str, int
        Whose anchors (frames) are used.
    C : float
        The probe's inverse L2 penalty.
    seed : int
        Of the bootstrap.

    Returns
    -------
    pandas.DataFrame
        One row per backbone, columns :data:`PROBE_COLUMNS` (module docstring); no rows where
        the anchors carry no activity labels (real data).

    Raises
    ------
    ValueError
        Where the source has no anchors of ``predictor`` at ``k``, or fewer than two activities.
    """
    from egocp.difficulty.pipeline import embed_shared, prepare_embeddings
    from egocp.study.anchors import anchor_refs
    from egocp.study.backbone_quality import held_out_rows

    if int(train_stride) != train_stride or train_stride < 1:
        raise ValueError(f"train_stride: must be a positive integer, got {train_stride!r}")
    empty = pd.DataFrame(columns=list(PROBE_COLUMNS))
    if "activity" not in anchors or not (anchors["activity"].astype(str) != "").any():
        return empty
    train = anchors[(anchors.participant == source) & (anchors.predictor == predictor) & (anchors.k == int(k))]
    if not len(train):
        raise ValueError(f"source: no anchors of {predictor} at k={k} for participant {source!r}")
    train = train.iloc[:: int(train_stride)]
    test = held_out_rows(anchors, test_participants, predictor, k, test_stride)
    y_train = train["activity"].astype(str).to_numpy()
    y_all = test["activity"].astype(str).to_numpy()
    seen = np.isin(y_all, np.unique(y_train)) & (y_all != "")
    refs_train, refs_test = anchor_refs(participants, train), anchor_refs(participants, test)
    # the source's typical difficulty of each activity (median score of its training rows)
    typical = train.groupby(train["activity"].astype(str))["score_geodesic"].median()
    score = test["score_geodesic"].to_numpy(float)
    anchor, video = test["anchor"].to_numpy(), test["video"].to_numpy()
    train_emb, test_emb = embed_shared(backbones, refs_train), embed_shared(backbones, refs_test)
    out = []
    for label, backbone in backbones.items():
        X_train = prepare_embeddings(train_emb[label], backbone.name)
        X_test = prepare_embeddings(test_emb[label], backbone.name)
        pred = linear_probe(X_train, y_train, X_test, C=C, seed=seed)
        scores = probe_scores(y_all[seen], pred[seen], y_train, anchor[seen], video[seen], seed=seed)
        out.append({"backbone": label, "source": source, "n_train": len(train), "n_unseen": int((~seen).sum()),
                    **scores, **_activity_sigma_rank(typical, pred, score, anchor, video, seed)})
    return pd.DataFrame(out, columns=list(PROBE_COLUMNS))


def _activity_sigma_rank(typical: pd.Series, pred: np.ndarray, score: np.ndarray, anchor, video, seed: int) -> dict:
    """Spearman's rho (with its block-bootstrap interval) of the held-out scores with the
    source's typical score of each frame's predicted activity (``rho_activity_sigma`` columns)."""
    from egocp.conformal.intervals import spearman_interval
    from egocp.study.uncertainty import RESAMPLES, block_rows

    sigma = typical.reindex(pred).to_numpy(float)
    ci = spearman_interval(sigma, score, block=block_rows(anchor, video), n_resamples=RESAMPLES, groups=video,
                           seed=seed)
    return {"rho_activity_sigma": ci.estimate, "rho_activity_sigma_lo": ci.lo, "rho_activity_sigma_hi": ci.hi,
            "n_sigma": int(len(score))}


def probe_backbones(fitted: dict, cache_dir=None) -> dict:
    """The backbones to probe: every one Stage 1 was trained with, and the raw thumbnails.

    Parameters
    ----------
    fitted : dict
        ``{label: (DifficultyModels, Backbone)}`` (:func:`egocp.study.backbone_quality.fit_other_backbones`).
    cache_dir : Path, optional
        The embedding cache (for the thumbnails where no small CNN brought its own).

    Returns
    -------
    dict of str to Backbone
        ``fitted``'s backbones by label, then ``"thumbnail"``: the frame at 56 x 32 pixels
        (:class:`egocp.difficulty.ThumbnailBackbone`), the raw-pixel baseline; the small CNN's
        own thumbnails where it is there (already in memory).
    """
    from egocp.difficulty import get_backbone

    out = {label: backbone for label, (_, backbone) in fitted.items()}
    if "thumbnail" not in out:
        cnn = next((b for b in out.values() if getattr(b, "name", "") == "small-cnn"), None)
        out["thumbnail"] = (cnn.thumbnail if cnn is not None else
                            get_backbone("thumbnail", cache_dir=cache_dir, progress=False))
    return out
