"""The study tables of a small, fixed synthetic set: what the refactor onto the anchor table must keep.

``python tests/reference_tables.py`` writes ``tests/data/reference_tables/*.csv`` from the code
as it stands; ``tests/test_anchor_table.py`` recomputes the same tables and compares. ``gap``,
``geo`` and ``geo_quartiles`` were written by the code before :func:`egocp.study.anchors.anchor_table`
existed (commit ``11023a2``), so the test checks that the group-bys over the anchor table give
the numbers the hand-written loops gave. ``adaptive.csv`` was written again when the difficulty
models changed on purpose (one training set for every regressor, the leakage ablation as the
kinematic model on features that see the future; then sigma capped at the largest training
target; then Stage 1's test-time subset taken by anchor frame number instead of row position,
which changed the ``stage1`` rows only; then the leakage ablation's inputs restricted to the target
frame's own motion, which changed the ``leaky`` rows only, with the ``mondrian-displacement`` rows
added, the file keeping the columns and the other methods it pinned before); it pins the adaptive
table from then on. ``python tests/reference_tables.py adaptive`` rewrites that file only (with
every column and every registered method).

The set: five participants (the adaptive splits' P01, P06, P07, P08, P10 and P12), 900 frames
each, const-vel at k = 10 and 20, and a second predictor ``strided`` made from const-vel's
predictions on every second anchor, where every fifth of those anchors is marked as a fallback
with a cause and its prediction replaced by a const-vel guess from further back (so that
fallback flags, causes and strided anchors all reach the tables). The difficulty models use a
small, fixed training configuration and the handcrafted image statistics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "data" / "reference_tables"
PARTICIPANTS = ["P01", "P06", "P07", "P08", "P10", "P12"]
FRAMES = 900
KS = (10, 20)
STAGE1_STRIDE = 6


def strided_predictions(const_vel: dict) -> dict:
    """Every second const-vel anchor; every fifth kept anchor a fallback with a worse guess."""
    from egocp.predictors.base import Prediction

    out = {}
    for key, p in const_vel.items():
        keep = np.arange(0, len(p), 2)
        sub = p.subset(keep)
        fb = np.zeros(len(sub), bool)
        fb[::5] = True
        # a fallback's guess: the truth of the previous kept anchor (a stale pose)
        idx = np.where(fb, np.maximum(np.arange(len(sub)) - 1, 0), np.arange(len(sub)))
        R = np.where(fb[:, None, None], sub.true.R[idx], sub.pred.R)
        c = np.where(fb[:, None], sub.true.c[idx], sub.pred.c)
        pred = type(sub.pred)(R, c)
        cause = np.where(fb, np.where(np.arange(len(sub)) % 2 == 0, "few_matches", "few_inliers"), "")
        out[key] = Prediction(p.video_id, p.k, sub.anchors, pred, sub.true, fb, "strided-test", cause)
    return out


def study_inputs(root: Path):
    """The participants, predictions, backbone and models of the reference set under ``root``."""
    from egocp.data import load_epic_fields, make_synthetic
    from egocp.difficulty import fit_difficulty_models, get_backbone
    from egocp.difficulty.models import TrainConfig
    from egocp.predictors import predict_dataset

    if not (root / "egocp_synthetic.json").is_file():
        make_synthetic(root, participants=PARTICIPANTS, frames=FRAMES, seed=0, render=False, progress=False)
    data = load_epic_fields(root)
    cv = predict_dataset(data, "const-vel", ks=list(KS), cache_dir=None, workers=1, progress=False)
    predictions = {"const-vel": cv, "strided": strided_predictions(cv)}
    backbone = get_backbone("image-stats", progress=False)
    fast = TrainConfig(hidden=(16,), max_epochs=25, patience=5, batch_size=512)
    models = fit_difficulty_models(data["P01"], backbone, stage1_stride=STAGE1_STRIDE, stage1_config=fast,
                                   bridge_config=fast)
    return data, predictions, backbone, models


def tables(data, predictions, backbone, models) -> dict:
    """The four study tables of the reference set, by file stem."""
    from egocp.study.tables.adaptive import adaptive_table
    from egocp.study.tables.gap import gap_table
    from egocp.study.tables.scores import geo_vs_euclidean_table

    geo, quartiles = geo_vs_euclidean_table(data, predictions, ks=KS, progress=False)
    from egocp.study.anchors import anchor_table

    # the split without the k-frame guard: the protocol the reference was written with
    plain = anchor_table(data, predictions, ks=KS, guard=False)
    return {"gap": gap_table(data, predictions, ks=KS, progress=False, anchors=plain), "geo": geo,
            "geo_quartiles": quartiles,
            "adaptive": adaptive_table(data, predictions, models, backbone, ks=KS, stage1_stride=4,
                                       progress=False)}


if __name__ == "__main__":
    import tempfile
    import warnings

    warnings.simplefilter("ignore")
    REFERENCE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        import sys

        only = set(sys.argv[1:])
        for name, table in tables(*study_inputs(Path(tmp))).items():
            if only and name not in only:
                continue
            table.to_csv(REFERENCE / f"{name}.csv", index=False, float_format="%.10g")
            print(f"wrote {REFERENCE / name}.csv: {len(table)} rows")
