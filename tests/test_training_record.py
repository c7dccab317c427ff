"""egocp.study.training_record: what the adaptive stage stores about the difficulty models' training."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pandas as pd

from egocp.study import training_record as T


@dataclass(frozen=True)
class Config:                      # the fields of egocp.difficulty.models.TrainConfig that matter here
    hidden: tuple = (128, 64)
    lr: float = 1e-3
    batch_size: int = 1024


def fit(participant, backbone, k=10, stage1_config=Config(), bridge_config=Config(hidden=(64, 32)), progress=False):
    """Stands in for fit_difficulty_models (whose module imports torch)."""


def test_training_configs_override_only_the_batch_size():
    default = T.training_configs(fit=fit)
    assert default == {"stage1_config": Config(), "bridge_config": Config(hidden=(64, 32))}
    small = T.training_configs(32, fit=fit)
    assert set(default) == {"stage1_config", "bridge_config"}
    for key in default:
        assert small[key].batch_size == 32
        assert small[key].hidden == default[key].hidden and small[key].lr == default[key].lr


def model_row(label, epochs, max_epochs=60, loss="mse"):
    losses = list(np.linspace(1.0, 0.2, epochs))
    history = {"train_loss": [x + 0.1 for x in losses], "val_loss": losses, "best_epoch": epochs - 2}
    reg = SimpleNamespace(history=history,
                          config=SimpleNamespace(max_epochs=max_epochs, val_fraction=0.2, batch_size=64, loss=loss))
    return T.ModelRow(label.lower(), label, "features", "log score", 1000, reg)


def test_the_training_table_and_history_hold_one_row_per_regressor_and_epoch():
    rows = [model_row("Stage 1", 60), model_row("Bridge", 20), model_row("Quantile", 20, loss="pinball")]
    table = T.training_table(rows)
    assert tuple(table.columns) == T.TRAINING_COLUMNS == (
        "model", "input", "target", "rows", "epochs", "best_epoch", "loss", "best_val_loss", "max_epochs",
        "batch_size", "val_fraction")
    assert list(table.loss) == ["mse", "mse", "pinball"]
    assert list(table.epochs) == [60, 20, 20] and list(table.best_epoch) == [58, 18, 18]
    assert table.best_val_loss.iloc[0] == min(rows[0].history["val_loss"])
    stored = pd.read_csv(io.StringIO(table.to_csv(index=False)))          # as results/adaptive_training.csv
    assert stored.max_epochs.tolist() == [60, 60, 60] and stored.batch_size.tolist() == [64, 64, 64]
    history = T.training_history(rows)
    assert len(history) == 100 and list(history.columns) == ["model", "input", "epoch", "train_loss", "val_loss",
                                                            "best_epoch"]
    bridge = history[history.model == "Bridge"]
    assert bridge.epoch.tolist() == list(range(20)) and (bridge.best_epoch == 18).all()


def test_the_training_facts_are_json_and_name_the_batch_sizes():
    models = SimpleNamespace(source="P01", n_source=2000, k=10, n_stage1=1000, sigma_floor=1.234)
    configs = {"stage1_config": SimpleNamespace(batch_size=64), "bridge_config": SimpleNamespace(batch_size=128)}
    facts = T.training_facts(models, configs, 12.3)
    assert json.loads(json.dumps(facts)) == facts                  # stored in results/adaptive.json
    assert facts == {"source": "P01", "n_source": 2000, "k": 10, "n_stage1": 1000, "sigma_floor": 1.234,
                     "seconds": 12.3, "stage1_batch_size": 64, "bridge_batch_size": 128}


def test_the_model_rows_follow_the_trained_models():
    reg = SimpleNamespace(history={}, config=SimpleNamespace(quantile=0.9))
    models = SimpleNamespace(leaky={20: reg, 10: reg}, n_stage1=500, stage1=reg, bridge=reg, kinematic=reg,
                             pooled=None, quantile=None, pooled_from=(), quantile_from=())
    rows = T.model_rows(models, "disk")
    assert [r.key for r in rows] == ["stage1", "bridge", "kinematic", "leaky"]
    assert rows[0].input == "disk embedding" and rows[3].label == "Leaky, k=10 (ablation)"
    models.pooled, models.pooled_from, models.n_pooled = reg, ("P02", "P03"), 900
    models.quantile, models.quantile_from = reg, ("P02", "P03")
    rows = T.model_rows(models, "disk")
    assert [r.key for r in rows][-2:] == ["pooled", "quantile"] and rows[-1].rows == 900
    assert rows[-2].label == "Kinematic, pooled (2 participants)" and rows[-1].target.startswith("0.9-quantile")
