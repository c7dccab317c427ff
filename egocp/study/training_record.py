"""What the adaptive stage stores about the training of the difficulty models.

The stage trains Stage 1, the Bridge and their comparison regressors with the library's
hyper-parameters (:func:`training_configs`: only the mini-batch size is overridable, fixed
before any evaluation) and stores, from the trained
:class:`~egocp.difficulty.pipeline.DifficultyModels`:

=========================  ==================================================================
function                   what it gives
=========================  ==================================================================
:func:`training_configs`   the library's training hyper-parameters, batch size overridable
:func:`model_rows`         the regressors page 03 shows, with their labels (:class:`ModelRow`)
:func:`training_table`     one row per regressor (``results/adaptive_training.csv``)
:func:`training_history`   the per-epoch losses of every regressor, long
                           (``results/adaptive_training_history.csv``)
:func:`training_facts`     the source, sigma floor, time and batch sizes (``results/adaptive.json``)
=========================  ==================================================================

Nothing here trains a model. Losses are the MSE of log scores (the pinball loss for the
quantile regressor); the sigma floor is in score units.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass

import pandas as pd

__all__ = ["training_configs", "ModelRow", "model_rows", "TRAINING_COLUMNS", "training_table", "training_history",
           "training_facts"]


def training_configs(batch_size=None, fit=None) -> dict:
    """The hyper-parameters :func:`~egocp.difficulty.fit_difficulty_models` trains with by default.

    Parameters
    ----------
    batch_size : int, optional
        Mini-batch size of every model (fixed before any evaluation); None keeps the library's.
    fit : callable, optional
        The function whose ``stage1_config`` and ``bridge_config`` defaults are read; default
        :func:`~egocp.difficulty.fit_difficulty_models`.

    Returns
    -------
    dict
        ``{"stage1_config": TrainConfig, "bridge_config": TrainConfig}``, keyword arguments of
        :func:`~egocp.difficulty.fit_difficulty_models`.
    """
    if fit is None:
        from egocp.difficulty import fit_difficulty_models as fit

    defaults = inspect.signature(fit).parameters
    configs = {key: defaults[key].default for key in ("stage1_config", "bridge_config")}
    if batch_size is not None:
        configs = {key: dataclasses.replace(cfg, batch_size=int(batch_size)) for key, cfg in configs.items()}
    return configs


@dataclass(frozen=True)
class ModelRow:
    """One trained difficulty regressor as the page shows it.

    Attributes
    ----------
    key : str
        The method it sizes the regions of (``"stage1"``, ``"bridge"``, ``"kinematic"``, ``"leaky"``).
    label, input, target : str
        Its name, what it sees and what it regresses on, for tables and titles.
    rows : int
        Training rows (the last ``val_fraction`` of them, in time order, for early stopping).
    regressor : egocp.difficulty.models.DifficultyRegressor
        The model; its ``history`` holds the per-epoch losses.
    """

    key: str
    label: str
    input: str
    target: str
    rows: int
    regressor: object

    @property
    def history(self) -> dict:
        """``train_loss``, ``val_loss`` (per epoch: MSE of log scores, or the pinball loss of a
        quantile regressor) and ``best_epoch`` (0-based)."""
        return self.regressor.history


def model_rows(models, backbone: str) -> list:
    """The four regressors of the training figure and table, in the page's order.

    Parameters
    ----------
    models : egocp.difficulty.pipeline.DifficultyModels
        As :func:`~egocp.difficulty.fit_difficulty_models` returns them; the leaky ablation is
        shown at its smallest horizon.
    backbone : str
        The Stage 1 backbone's name.

    Returns
    -------
    list of ModelRow
    """
    from egocp.difficulty.features import LEAKY_FEATURE_NAMES

    k = min(models.leaky)
    causal = "20 causal kinematic features"
    return [ModelRow("stage1", "Stage 1", f"{backbone} embedding", "log score", models.n_stage1, models.stage1),
            ModelRow("bridge", "Bridge", causal, "Stage 1 output", models.n_stage1, models.bridge),
            ModelRow("kinematic", "Kinematic", causal, "log score", models.n_stage1, models.kinematic),
            ModelRow("leaky", f"Leaky, k={k} (ablation)", f"{len(LEAKY_FEATURE_NAMES)} features of the target frame's motion (poses up to i+k)", "log score",
                     models.n_stage1, models.leaky[k])] + (
        [ModelRow("pooled", f"Kinematic, pooled ({len(models.pooled_from)} participants)", causal, "log score",
                  models.n_pooled, models.pooled)] if getattr(models, "pooled", None) is not None else []) + (
        [ModelRow("quantile", f"Quantile regression ({len(models.quantile_from)} participants)", causal,
                  f"{models.quantile.config.quantile:g}-quantile of log score (pinball loss)",
                  models.n_pooled if models.pooled is not None else models.n_stage1, models.quantile)]
        if getattr(models, "quantile", None) is not None else [])


#: The columns of :func:`training_table` (what ``results/adaptive_training.csv`` stores).
TRAINING_COLUMNS = ("model", "input", "target", "rows", "epochs", "best_epoch", "loss", "best_val_loss",
                    "max_epochs", "batch_size", "val_fraction")


def training_table(rows) -> pd.DataFrame:
    """One row per regressor: ``model, input, target, rows, epochs, best_epoch`` (0-based), ``loss``
    (``mse`` or ``pinball``), ``best_val_loss`` (the validation value of that loss) and the
    training settings ``max_epochs, batch_size, val_fraction``.

    Parameters
    ----------
    rows : list of ModelRow
    """
    return pd.DataFrame([{"model": r.label, "input": r.input, "target": r.target, "rows": r.rows,
                          "epochs": len(r.history["val_loss"]), "best_epoch": r.history["best_epoch"],
                          "loss": r.regressor.config.loss, "best_val_loss": min(r.history["val_loss"]),
                          "max_epochs": r.regressor.config.max_epochs, "batch_size": r.regressor.config.batch_size,
                          "val_fraction": r.regressor.config.val_fraction}
                         for r in rows], columns=list(TRAINING_COLUMNS))


def training_history(rows) -> pd.DataFrame:
    """The per-epoch losses of every regressor, long: ``model, input, epoch`` (0-based),
    ``train_loss, val_loss, best_epoch`` (what ``results/adaptive_training_history.csv`` stores).

    Parameters
    ----------
    rows : list of ModelRow
    """
    return pd.DataFrame([{"model": r.label, "input": r.input, "epoch": e, "train_loss": float(tr),
                          "val_loss": float(va), "best_epoch": int(r.history["best_epoch"])}
                         for r in rows for e, (tr, va) in enumerate(zip(r.history["train_loss"],
                                                                        r.history["val_loss"]))])


def training_facts(models, configs: dict, seconds: float) -> dict:
    """What the stage records about the training (in ``results/adaptive.json``), JSON-serialisable:
    ``source, n_source, k, n_stage1, sigma_floor`` (score units), ``seconds`` and the two batch sizes.

    Parameters
    ----------
    models : egocp.difficulty.pipeline.DifficultyModels
    configs : dict
        :func:`training_configs`.
    seconds : float
        Training time.
    """
    return {"source": models.source, "n_source": int(models.n_source), "k": int(models.k),
            "n_stage1": int(models.n_stage1), "sigma_floor": float(models.sigma_floor), "seconds": float(seconds),
            "stage1_batch_size": int(configs["stage1_config"].batch_size),
            "bridge_batch_size": int(configs["bridge_config"].batch_size)}
