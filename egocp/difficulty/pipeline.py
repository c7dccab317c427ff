"""Train the difficulty models on the source participant and compute sigma for any frame.

:func:`fit_difficulty_models` follows the paper's recipe on one source participant (P01):

1. const-vel predictions at k = 10 give the target, ``log`` of the geodesic score (or, with
   ``predictions``, another predictor's: the visual predictors, where texture and blur
   matter, get difficulty models of their own);
2. Stage 1 learns it from image embeddings;
3. the Bridge learns Stage 1's output from the 20 causal kinematic features of the same
   frames, so that test-time difficulty needs poses only;
4. two comparisons: ``kinematic`` learns the log score directly from the kinematic features
   (no images anywhere), and ``leaky`` (the leakage ablation, never a method) is the same
   model class, rows and target on the local motion of the target frame ``i + k``
   (:func:`~egocp.difficulty.features.leaky_features`: no residual, score or forecast), one
   model per horizon ``k``;
5. with ``pooled_sources``, ``pooled``: the kinematic model trained on the source and further
   participants that no evaluation split uses (more kinds of head motion to learn from, so that
   sigma transfers to participants it never saw);
6. ``quantile``: quantile regression of the log score (pinball loss at ``quantile_level``, 0.9
   for the study's alpha = 0.1) on the kinematic features and the rows of ``pooled`` (of the
   source alone where no pooled sources are given): normalized CP on ``s / exp(q(x))`` is then
   the one-sided, multiplicative form of conformalized quantile regression (Romano et al.
   2019), whose scale follows the upper tail of the score rather than its typical size.

Every regressor is trained on the same rows: every ``stage1_stride``-th source anchor in time
order (images are the expensive part), with the same chronological tail as validation, so
that the rows of the adaptive table differ only by their inputs. All standardisation
statistics come from the source participant; the sigma floor is
:data:`~egocp.difficulty.models.SIGMA_FLOOR_FRACTION` of its median score at ``k``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from egocp.geometry.validation import as_real_array

from egocp.data.model import Participant, Video
from egocp.geometry import geodesic_score
from egocp.predictors import ConstantVelocity
from egocp.difficulty.features import kinematic_features, leaky_features
from egocp.difficulty.models import SIGMA_FLOOR_FRACTION, BridgeModel, DifficultyRegressor, Stage1Model, TrainConfig

__all__ = ["DifficultyModels", "fit_difficulty_models", "fit_models_by_predictor", "prepare_embeddings",
           "stage1_targets", "embed_shared"]


def prepare_embeddings(emb: np.ndarray, backbone_name: str) -> np.ndarray:
    """Model inputs from raw embeddings: handcrafted image statistics span orders of
    magnitude (sharpness), so they enter as signed ``log1p``; DINOv2 tokens as they are."""
    emb = as_real_array(emb, "emb")
    if backbone_name == "image-stats":
        return np.sign(emb) * np.log1p(np.abs(emb))
    return emb


@dataclass
class DifficultyModels:
    """The trained models of one source participant.

    Attributes
    ----------
    stage1, bridge, kinematic : DifficultyRegressor
    leaky : dict of int to DifficultyRegressor
        The leakage ablation, one per horizon: the kinematic model class on the target
        frame's local motion (:data:`~egocp.difficulty.features.LEAKY_FEATURE_NAMES`, poses
        up to ``i + k``), trained on the log score at ``k``.
    pooled : DifficultyRegressor or None
        The kinematic model trained on the source and the ``pooled_sources`` participants
        (None where none were given); ``pooled_from`` lists them, ``n_pooled`` counts its
        training rows.
    quantile : DifficultyRegressor or None
        Quantile regression (pinball loss) of the log score on the kinematic features, on the
        rows of ``pooled`` (or the source's); ``quantile_from`` lists the participants.
    backbone_name : str
        Which image backbone Stage 1 saw (``dinov2-vits14`` or ``image-stats``).
    source : str
        Source participant id.
    sigma_floor : float
        Smallest sigma (score units), shared by every model.
    k : int
        Horizon of the training target of Stage 1, the Bridge and ``kinematic`` (10).
    n_source : int
        Anchors of the source participant at ``k``; ``n_stage1`` of them (every
        ``stage1_stride``-th) train every model.
    predictor : str
        Whose scores the models learned (``const-vel`` unless trained on ``predictions``).
    """

    stage1: DifficultyRegressor
    bridge: DifficultyRegressor
    kinematic: DifficultyRegressor
    leaky: dict
    backbone_name: str
    source: str
    sigma_floor: float
    k: int
    n_source: int
    n_stage1: int
    predictor: str = "const-vel"
    pooled: DifficultyRegressor | None = None
    pooled_from: tuple = ()
    n_pooled: int = 0
    quantile: DifficultyRegressor | None = None
    quantile_from: tuple = ()


def _source_arrays(participant: Participant, k: int, predictions: dict | None = None):
    """Scores, kinematic and leaky features and (video, frame) references of the source
    participant's anchors at ``k``: const-vel's, or those of ``predictions``
    (``{(video id, k): Prediction}``)."""
    cv = ConstantVelocity()
    scores, feats, leaky, refs = [], [], [], []
    for video in participant.videos:
        if predictions is None:
            pred = cv.predict(video, k)
        else:
            pred = predictions.get((video.id, int(k)))
            if pred is None:
                raise KeyError(f"predictions: none for video {video.id} of {participant.id} at k={k}")
        if len(pred) == 0:
            continue
        scores.append(geodesic_score(pred.true, pred.pred))
        feats.append(kinematic_features(video, pred.anchors))
        leaky.append(leaky_features(video, pred.anchors, k))
        refs.extend((video, int(a)) for a in pred.anchors)
    if not scores:
        who = "const-vel" if predictions is None else "the given predictor's"
        raise ValueError(f"participant {participant.id}: no {who} anchors at k={k}")
    return np.concatenate(scores), np.concatenate(feats), np.concatenate(leaky), refs


def _log_targets(scores: np.ndarray) -> tuple[np.ndarray, float]:
    """``log`` of the scores floored at :data:`SIGMA_FLOOR_FRACTION` of their median, and that floor."""
    floor = float(SIGMA_FLOOR_FRACTION * np.median(scores))
    return np.log(np.maximum(scores, floor)), floor


def stage1_targets(participant: Participant, k: int = 10, stage1_stride: int = 1,
                   predictions: dict | None = None) -> tuple[list, np.ndarray, float]:
    """The rows and the target Stage 1 trains on (:func:`fit_difficulty_models`).

    Parameters
    ----------
    participant : Participant
        The source participant.
    k, stage1_stride, predictions
        As :func:`fit_difficulty_models`.

    Returns
    -------
    refs : list of (Video, int)
        The (video, anchor frame) of every ``stage1_stride``-th source anchor, in time order.
    log_scores : numpy.ndarray, shape (len(refs),)
        ``log`` of their scores at ``k`` (score units before the log), floored at ``floor``.
    floor : float
        :data:`SIGMA_FLOOR_FRACTION` of the median score of every source anchor at ``k``.
    """
    if int(stage1_stride) != stage1_stride or stage1_stride < 1:
        raise ValueError(f"stage1_stride: must be a positive integer, got {stage1_stride!r}")
    scores, _, _, refs = _source_arrays(participant, k, predictions)
    log_s, floor = _log_targets(scores)
    sub = np.arange(0, len(scores), int(stage1_stride))
    return [refs[i] for i in sub], log_s[sub], floor


def _embed(backbone, refs, image=None) -> np.ndarray:
    """Embeddings of (video, frame) references, grouped by video, in the given order
    (``image(video, frame) -> RGB`` for the frames a backbone has not cached; default
    ``video.image``)."""
    out = []
    by_video: dict[str, tuple[Video, list]] = {}
    order = []
    for video, frame in refs:
        by_video.setdefault(video.id, (video, []))[1].append(frame)
        order.append(video.id)
    if image is None or not _takes_image(backbone):
        blocks = {vid: backbone.embed(v, np.asarray(frames)) for vid, (v, frames) in by_video.items()}
    else:
        blocks = {vid: backbone.embed(v, np.asarray(frames), image=lambda f, v=v: image(v, f))
                  for vid, (v, frames) in by_video.items()}
    pos = {vid: 0 for vid in blocks}
    for vid in order:
        out.append(blocks[vid][pos[vid]])
        pos[vid] += 1
    return np.stack(out) if out else np.zeros((0, 0))


def _takes_image(backbone) -> bool:
    """Whether ``backbone.embed`` accepts ``image=`` (a duck-typed backbone may not)."""
    import inspect

    try:
        params = inspect.signature(backbone.embed).parameters
    except (TypeError, ValueError):
        return False
    return "image" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def embed_shared(backbones: dict, refs, chunk: int = 256) -> dict:
    """Embeddings of the same frames by several backbones, each frame rendered (or read) once.

    Every backbone embeds the frames it has not cached from one shared image per frame, held
    only while a chunk of ``chunk`` references is embedded (so memory stays at ``chunk``
    images, about 22 MB for 256 frames of 228 x 128): on the synthetic world, where a frame
    costs about 10 ms to render, three backbones that each render the 1761 held-out frames of
    the default profile spend about 35 s less.

    Parameters
    ----------
    backbones : dict of str to Backbone
    refs : list of (Video, int)
        (video, frame) references.
    chunk : int
        References per chunk (>= 1).

    Returns
    -------
    dict of str to numpy.ndarray
        ``{label: (len(refs), dim) float32}``, rows in the order of ``refs``.
    """
    if int(chunk) != chunk or chunk < 1:
        raise ValueError(f"chunk: must be a positive integer, got {chunk!r}")
    parts: dict = {label: [] for label in backbones}
    for start in range(0, len(refs), int(chunk)):
        part, memo = refs[start: start + int(chunk)], {}

        def image(video, frame):
            key = (video.id, int(frame))
            if key not in memo:
                memo[key] = video.image(int(frame))
            return memo[key]

        for label, backbone in backbones.items():
            parts[label].append(_embed(backbone, part, image))
    return {label: (np.concatenate(p) if p else np.zeros((0, getattr(backbones[label], "dim", 0)), np.float32))
            for label, p in parts.items()}


def fit_difficulty_models(participant: Participant, backbone, k: int = 10, stage1_stride: int = 1,
                          stage1_config: TrainConfig = TrainConfig(),
                          bridge_config: TrainConfig = TrainConfig(hidden=(64, 32)),
                          leaky_ks=(10, 20, 30), progress: bool = False, predictions: dict | None = None,
                          predictor: str | None = None, pooled_sources=(),
                          quantile_level: float | None = 0.9) -> DifficultyModels:
    """Train Stage 1, the Bridge and the comparison models on one source participant.

    Parameters
    ----------
    participant : Participant
        The source (P01), its videos in id order.
    backbone : egocp.difficulty.backbones.Backbone
        Image embedding (``get_backbone("dinov2-vits14")`` or ``"image-stats"``).
    k : int
        Horizon of the const-vel training target.
    stage1_stride : int
        Every model trains on every ``stage1_stride``-th anchor (in time order).
    stage1_config, bridge_config : TrainConfig
        Hyper-parameters (fixed in advance, not tuned on any evaluation split); the
        kinematic and leaky models use ``bridge_config``.
    leaky_ks : iterable of int
        Horizons of the leakage ablation (one model each).
    predictions : dict, optional
        ``{(video id, k): Prediction}`` of one predictor on the source participant's videos
        (:func:`egocp.predictors.predict_dataset`): its scores become the targets, at ``k`` and
        at every leaky horizon. Default const-vel's, computed here.
    predictor : str, optional
        The name of the predictor of ``predictions`` (recorded in the models).
    pooled_sources : iterable of Participant
        Further training participants for the ``pooled`` kinematic model (every
        ``stage1_stride``-th anchor of each, appended after the source's); they must not be in
        any evaluation split. ``predictions``, where given, must cover their videos too.
    quantile_level : float or None
        Level of the ``quantile`` model (fixed in advance: ``1 - alpha`` of the study); None
        trains none.

    Returns
    -------
    DifficultyModels
    """
    if int(stage1_stride) != stage1_stride or stage1_stride < 1:
        raise ValueError(f"stage1_stride: must be a positive integer, got {stage1_stride!r}")
    if (predictions is None) != (predictor is None):
        raise ValueError("predictions and predictor: give both (another predictor's targets) or neither (const-vel)")
    source = _source_arrays(participant, k, predictions)
    scores, feats, _, refs = source
    log_s, floor = _log_targets(scores)
    sub = np.arange(0, len(scores), int(stage1_stride))
    emb = prepare_embeddings(_embed(backbone, [refs[i] for i in sub]), backbone.name)
    stage1 = Stage1Model.fit(emb, log_s[sub], stage1_config, sigma_floor=floor, progress=progress)
    bridge = BridgeModel.fit(feats[sub], stage1.predict_log(emb), bridge_config, sigma_floor=floor,
                             progress=progress)
    kinematic = BridgeModel.fit(feats[sub], log_s[sub], bridge_config, sigma_floor=floor, progress=progress)
    kinematic.kind = "kinematic"
    leaky = {}
    for kk in sorted({int(x) for x in leaky_ks}):
        s_k, _, leaky_k, _ = source if kk == int(k) else _source_arrays(participant, kk, predictions)
        rows = np.arange(0, len(s_k), int(stage1_stride))
        model = BridgeModel.fit(leaky_k[rows], np.log(np.maximum(s_k[rows], floor)), bridge_config,
                                sigma_floor=floor, progress=progress)
        model.kind = f"leaky-k{kk}"
        leaky[kk] = model
    pooled, pooled_from, n_pooled = None, (), 0
    extra = [p for p in pooled_sources if p.id != participant.id]
    if extra:
        blocks = [(scores[sub], feats[sub])]
        for p in extra:
            s_p, f_p, _, _ = _source_arrays(p, k, predictions)
            rows = np.arange(0, len(s_p), int(stage1_stride))
            blocks.append((s_p[rows], f_p[rows]))
        s_all = np.concatenate([b[0] for b in blocks])
        pooled = BridgeModel.fit(np.concatenate([b[1] for b in blocks]), np.log(np.maximum(s_all, floor)),
                                 bridge_config, sigma_floor=floor, progress=progress)
        pooled.kind = "pooled"
        pooled_from, n_pooled = (participant.id, *[p.id for p in extra]), len(s_all)
        q_feats, q_scores = np.concatenate([b[1] for b in blocks]), s_all
    else:
        q_feats, q_scores = feats[sub], scores[sub]
    quantile, quantile_from = None, ()
    if quantile_level is not None:
        q_config = replace(bridge_config, loss="pinball", quantile=float(quantile_level))
        quantile = BridgeModel.fit(q_feats, np.log(np.maximum(q_scores, floor)), q_config, sigma_floor=floor,
                                   progress=progress)
        quantile.kind = f"quantile-{float(quantile_level):g}"
        quantile_from = pooled_from or (participant.id,)
    return DifficultyModels(stage1, bridge, kinematic, leaky, backbone.name, participant.id, floor,
                            int(k), len(scores), len(sub), predictor or "const-vel", pooled, pooled_from, n_pooled,
                            quantile, quantile_from)


def fit_models_by_predictor(participant: Participant, backbone, predictions: dict, own_scores: bool = True,
                            k: int = 10, stage1_stride: int = 1, pooled_sources=(), **kwargs) -> dict:
    """One set of difficulty models per predictor.

    Parameters
    ----------
    participant : Participant
        The source participant.
    backbone : Backbone
    predictions : dict
        ``{predictor: {(video id, k): Prediction}}`` covering the source's (and the pooled
        sources') videos.
    own_scores : bool
        Train each visual predictor's models on its own scores (on all its anchors: they are
        strided already), where texture and blur matter; else every predictor shares
        const-vel's models, as the paper does.
    k, stage1_stride, pooled_sources, **kwargs
        As :func:`fit_difficulty_models`; ``stage1_stride`` applies to const-vel's dense
        anchors.

    Returns
    -------
    dict of str to DifficultyModels
        Keyed like ``predictions``; const-vel's set is shared where ``own_scores`` is False.
    """
    shared = fit_difficulty_models(participant, backbone, k=k, stage1_stride=stage1_stride,
                                   pooled_sources=pooled_sources, **kwargs)
    return {name: shared if name == "const-vel" or not own_scores else
            fit_difficulty_models(participant, backbone, k=k, stage1_stride=1, predictions=preds, predictor=name,
                                  pooled_sources=pooled_sources, **kwargs)
            for name, preds in predictions.items()}
