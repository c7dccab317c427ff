"""What page 03 (adaptive CP) prints about its run: the data, the Stage 1 backbone, the
training of the difficulty models (with a warning for each that stopped undertrained) and the
stored adaptive stage.

=========================  ==================================================================
function                   what it gives
=========================  ==================================================================
:func:`data_note`          the loaded data: where from, registered frames, the length unit
:func:`backbone_text`      the Stage 1 backbone as the captions name it
:func:`backbone_report`    what the page prints about the backbone that ran
:func:`histories`          the stored losses as the training figure's panels
:func:`undertrained`       the regressors whose early stopping never triggered, with a warning
:func:`training_note`      what the page prints after training
:func:`stored_note`        the stored stage: the data, and how long each step took
=========================  ==================================================================

The inputs are what the adaptive stage stored (:mod:`egocp.study.run.adaptive`; the training
tables of :mod:`egocp.study.training_record`); lengths are in the data's scene unit, times
in seconds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["data_note", "backbone_text", "backbone_report", "histories", "undertrained", "training_note",
           "stored_note"]


def data_note(root, frames_of: dict, unit: str, synthetic: bool) -> str:
    """Two lines on the loaded data: where from, registered frames per participant, the length unit."""
    return (f"{len(frames_of)} participant(s) from {root}; registered frames: "
            + ", ".join(f"{p} {n}" for p, n in frames_of.items())
            + f"\nlengths, scores and radii in {unit}" + (" (score_unit_mm in the set's metadata)" if synthetic else ""))


def backbone_text(name: str) -> str:
    """The Stage 1 backbone as the captions name it (``"dinov2-vits14"``, ``"image-stats"`` or other)."""
    return ("DINOv2 ViT-S/14 embeddings" if name == "dinov2-vits14" else
            "handcrafted image statistics, image-stats (not DINOv2)" if name == "image-stats" else
            "DISK descriptors pooled over the frame (pretrained, the LightGlue checkpoint; not DINOv2)"
            if name == "disk" else name)


def backbone_report(name: str, note=None) -> str:
    """What the page prints about the Stage 1 backbone that ran (and why, where DINOv2 was missing).

    Parameters
    ----------
    name : str
        The backbone's name.
    note : str, optional
        Why the backbone asked for could not be built (:func:`egocp.study.run.adaptive.make_backbone`).
    """
    return ((f"note: {note}; Stage 1 uses the {name} backbone instead\n" if note else "")
            + f"Stage 1 backbone: {name} ({backbone_text(name)})")


def histories(history: pd.DataFrame) -> dict:
    """``{"<model>\\n<input>": {train_loss, val_loss, best_epoch}}`` from the table of
    :func:`egocp.study.training_record.training_history`, in its order: the panels of
    :func:`egocp.study.pages.adaptive.training_figure`."""
    out = {}
    for (model, inputs), g in history.groupby(["model", "input"], sort=False):
        out[f"{model}\n{inputs}"] = {"train_loss": g.train_loss.tolist(), "val_loss": g.val_loss.tolist(),
                                     "best_epoch": int(g.best_epoch.iloc[0])}
    return out


def undertrained(table: pd.DataFrame) -> dict:
    """The regressors whose early stopping never triggered (they ran ``max_epochs`` epochs).

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`egocp.study.training_record.training_table` (as stored in
        ``results/adaptive_training.csv``).

    Returns
    -------
    dict of str to str
        ``{model: warning}`` in the table's order; the warning gives the best epoch and
        about how many gradient steps the model took.
    """
    out = {}
    for r in table.itertuples():
        if r.epochs == r.max_epochs:
            steps = int(r.max_epochs) * int(np.ceil((1 - r.val_fraction) * r.rows / r.batch_size))
            out[r.model] = (f"{r.model}: validation loss still improving near the end (best epoch "
                            f"{r.best_epoch + 1} of {r.max_epochs}; about {steps} gradient steps on {r.rows} "
                            f"rows, batch {r.batch_size}): probably undertrained")
    return out


def training_note(facts: dict, table: pd.DataFrame, unit: str) -> str:
    """What the page prints after training: the source's anchors, the sigma floor, the time taken, the
    batch sizes, and a warning per undertrained regressor (:func:`undertrained`).

    Parameters
    ----------
    facts : dict
        :func:`egocp.study.training_record.training_facts`.
    table : pandas.DataFrame
        :func:`egocp.study.training_record.training_table`.
    unit : str
        The length unit of the sigma floor.
    """
    f = facts
    text = (f"source {f['source']}: {f['n_source']} const-vel anchors at k={f['k']}, {f['n_stage1']} with "
            f"embeddings; sigma floor {f['sigma_floor']:.2f} {unit}; trained in {f['seconds']:.0f} s "
            f"(batch sizes: Stage 1 {f['stage1_batch_size']}, Bridge {f['bridge_batch_size']})")
    return "\n".join([text] + [f"warning: {w}" for w in undertrained(table).values()])


def stored_note(results) -> str:
    """What the page prints about the stored stage: the data, the unit, where it was read and
    how long each of its steps took when it was computed."""
    d = results.data
    return (data_note(d["root"], d["frames_of"], d["unit"], d["synthetic"])
            + f"\nstored adaptive stage: {len(results.regions)} region rows; computed in "
            + ", ".join(f"{k} {v:.0f} s" for k, v in results.record["seconds"].items()))
