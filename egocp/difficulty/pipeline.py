"""Train the difficulty models on the source participant and compute sigma for any frame.

:func:`fit_difficulty_models` follows the paper's recipe on one source participant (P01):

1. const-vel predictions at k = 10 give the target, ``log`` of the geodesic score;
2. Stage 1 learns it from image embeddings (every ``stage1_stride``-th anchor, since
   images are the expensive part);
3. the Bridge learns Stage 1's output from the 20 causal kinematic features of the same
   frames, so that test-time difficulty needs poses only;
4. two comparisons: ``kinematic`` learns the score directly from the kinematic features
   (no images anywhere), and ``bridge-leaky`` is the Bridge trained and evaluated on
   features that see poses up to ``i + k`` (the leakage ablation, never a method).

All standardisation statistics come from the source participant; the sigma floor is
:data:`~egocp.difficulty.models.SIGMA_FLOOR_FRACTION` of its median score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data.model import Participant, Video
from ..geometry import geodesic_score
from ..predictors import ConstantVelocity
from .features import kinematic_features
from .models import SIGMA_FLOOR_FRACTION, BridgeModel, DifficultyRegressor, Stage1Model, TrainConfig

__all__ = ["DifficultyModels", "fit_difficulty_models", "prepare_embeddings"]


def prepare_embeddings(emb: np.ndarray, backbone_name: str) -> np.ndarray:
    """Model inputs from raw embeddings: handcrafted image statistics span orders of
    magnitude (sharpness), so they enter as signed ``log1p``; DINOv2 tokens as they are."""
    emb = np.asarray(emb, dtype=np.float64)
    if backbone_name == "image-stats":
        return np.sign(emb) * np.log1p(np.abs(emb))
    return emb


@dataclass
class DifficultyModels:
    """The trained models of one source participant.

    Attributes
    ----------
    stage1, bridge, kinematic, bridge_leaky : DifficultyRegressor
    backbone_name : str
        Which image backbone Stage 1 saw (``dinov2-vits14`` or ``image-stats``).
    source : str
        Source participant id.
    sigma_floor : float
        Smallest sigma (score units), shared by every model.
    k : int
        Horizon of the training target (10).
    n_source : int
        Anchors of the source participant (``n_stage1`` of them with embeddings).
    """

    stage1: DifficultyRegressor
    bridge: DifficultyRegressor
    kinematic: DifficultyRegressor
    bridge_leaky: DifficultyRegressor
    backbone_name: str
    source: str
    sigma_floor: float
    k: int
    n_source: int
    n_stage1: int


def _source_arrays(participant: Participant, k: int):
    cv = ConstantVelocity()
    scores, feats, leaky, refs = [], [], [], []
    for video in participant.videos:
        pred = cv.predict(video, k)
        if len(pred) == 0:
            continue
        scores.append(geodesic_score(pred.true, pred.pred))
        feats.append(kinematic_features(video, pred.anchors))
        leaky.append(kinematic_features(video, pred.anchors, leaky=True, k=k))
        refs.extend((video, int(a)) for a in pred.anchors)
    if not scores:
        raise ValueError(f"participant {participant.id}: no const-vel anchors at k={k}")
    return np.concatenate(scores), np.concatenate(feats), np.concatenate(leaky), refs


def _embed(backbone, refs) -> np.ndarray:
    """Embeddings of (video, frame) references, grouped by video, in the given order."""
    out = []
    by_video: dict[str, tuple[Video, list]] = {}
    order = []
    for video, frame in refs:
        by_video.setdefault(video.id, (video, []))[1].append(frame)
        order.append(video.id)
    blocks = {vid: backbone.embed(v, np.asarray(frames)) for vid, (v, frames) in by_video.items()}
    pos = {vid: 0 for vid in blocks}
    for vid in order:
        out.append(blocks[vid][pos[vid]])
        pos[vid] += 1
    return np.stack(out) if out else np.zeros((0, 0))


def fit_difficulty_models(participant: Participant, backbone, k: int = 10, stage1_stride: int = 1,
                          stage1_config: TrainConfig = TrainConfig(),
                          bridge_config: TrainConfig = TrainConfig(hidden=(64, 32)),
                          progress: bool = False) -> DifficultyModels:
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
        Use every ``stage1_stride``-th anchor (in time order) for the image models.
    stage1_config, bridge_config : TrainConfig
        Hyper-parameters (fixed in advance, not tuned on any evaluation split).

    Returns
    -------
    DifficultyModels
    """
    if int(stage1_stride) != stage1_stride or stage1_stride < 1:
        raise ValueError(f"stage1_stride: must be a positive integer, got {stage1_stride!r}")
    scores, feats, leaky, refs = _source_arrays(participant, k)
    floor = float(SIGMA_FLOOR_FRACTION * np.median(scores))
    log_s = np.log(np.maximum(scores, floor))
    sub = np.arange(0, len(scores), int(stage1_stride))
    emb = prepare_embeddings(_embed(backbone, [refs[i] for i in sub]), backbone.name)
    stage1 = Stage1Model.fit(emb, log_s[sub], stage1_config, sigma_floor=floor, progress=progress)
    target = stage1.predict_log(emb)
    bridge = BridgeModel.fit(feats[sub], target, bridge_config, sigma_floor=floor, progress=progress)
    leaky_bridge = BridgeModel.fit(leaky[sub], target, bridge_config, sigma_floor=floor, progress=progress)
    leaky_bridge.kind = "bridge-leaky"
    kinematic = BridgeModel.fit(feats, log_s, bridge_config, sigma_floor=floor, progress=progress)
    kinematic.kind = "kinematic"
    return DifficultyModels(stage1, bridge, kinematic, leaky_bridge, backbone.name, participant.id, floor,
                            int(k), len(scores), len(sub))
