"""The analyses and the text of section 03 (adaptive CP), beside its figures (:mod:`egocp.study.pages.adaptive`).

Everything here takes what the adaptive stage stored (:mod:`egocp.study.run.adaptive`: the
result table of :func:`egocp.study.experiments.adaptive_study` and its per-frame regions, the
training tables) and the per-anchor table, and returns a table, arrays or the sentences of the
page; :func:`model_rows`, :func:`training_table`, :func:`training_history` and
:func:`training_facts` turn the trained :class:`~egocp.difficulty.pipeline.DifficultyModels`
into what is stored. Nothing here trains a model; the only conformal calibrations are those
the result table has no row for: the online stream (:func:`online_stream`) and the per-anchor
regions of the tube (:func:`tube_regions`).

Units: scores, sigmas and radii are in the data's scene unit (``score_unit_mm`` millimetres
per unit on the synthetic set, COLMAP units on EPIC-Fields); coverages are fractions in
[0, 1].

============================  ==================================================================
function                      what it gives
============================  ==================================================================
:func:`focus_cell`            the (split, predictor, k) the figures zoom into
:func:`require_participants`  refuses data that lacks a participant of the splits
:func:`data_description`      the data's label and length unit, as the captions name them
:func:`data_note`             what the page prints about the loaded data
:func:`backbone_text`         the Stage 1 backbone as the captions name it
:func:`backbone_report`       what the page prints about the backbone that ran
:func:`training_configs`      the library's training hyper-parameters, batch size overridable
:func:`model_rows`            the four difficulty regressors the page shows, with their labels
:func:`training_table`        one row per regressor: rows, epochs, best epoch, loss, best validation loss
:func:`training_history`      the per-epoch losses of every regressor (stored long)
:func:`histories`             the stored losses as the training figure's panels
:func:`undertrained`          the regressors whose early stopping never triggered, with a warning
:func:`training_facts`        the source, sigma floor, time and batch sizes of the training
:func:`training_note`         what the page prints after training
:func:`method_pivots`         every split and predictor of Table 3 as methods x horizons text
:func:`table3_caption`        the LaTeX caption of Table 3
:func:`table3_captioner`      that caption for any predictors, from the stored stage
:func:`stored_note`           what the page prints about the stored stage
:func:`tube`                  the tube figure's video, path and per-anchor regions
:func:`sigma_ranks`           Spearman correlation of each method's sigma with the test scores
:func:`stored_streams`        the calibration and test streams of a split with the Bridge's sigma,
                              from the stored regions (nothing recomputed)
:func:`video_paths`           each video's true camera path from the per-anchor table
:func:`online_stream`         fixed split CP, normalized CP and ACI on one stream
:func:`tube_video`            the stream video that travels furthest
:func:`tube_regions`          the Bridge-normalized translation radius and coverage of each anchor
:func:`reported_comparison`   the paper's Table 3 beside this run's cells
:func:`summary_lines`         the bullet points of the page's summary (the sentences chosen from
                              the numbers)
============================  ==================================================================
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass

import numpy as np
import pandas as pd

from egocp.conformal import SplitCP, region_size
from egocp.conformal.online import aci_error_bound, rolling_coverage

__all__ = ["focus_cell", "require_participants", "data_description", "data_note", "backbone_text",
           "backbone_report", "training_configs", "ModelRow", "model_rows", "training_table", "undertrained",
           "training_note", "TRAINING_COLUMNS", "training_history", "histories", "training_facts",
           "stored_streams", "video_paths", "table3_captioner", "stored_note", "tube", "method_pivots", "method_pivot", "table3_caption", "sigma_ranks", "rank_sentences", "method_table",
           "shift_markdown", "transfer_pivot",
           "OnlineStream", "online_stream", "tube_video", "tube_regions", "reported_comparison",
           "rotation_extents", "summary_lines", "RANKED_METHODS", "SUMMARY_METHODS"]



def __getattr__(name: str):
    # RANKED_METHODS: the methods with a sigma of their own, in the order :func:`sigma_ranks` lists them
    # (read from the registry when looked up, so a method registered later is among them)
    if name == "RANKED_METHODS":
        from egocp.study.methods import method_names

        return method_names(ranked=True, order="ranks")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The methods the summary quotes for every split and horizon.
SUMMARY_METHODS = ("std-cp", "bridge", "mondrian", "oracle", "leaky")

#: The Table 3 caption's reading guide (after the settings of the run).
_CAPTION_GUIDE = (
    r"Cov.: test coverage; Q4 own: coverage of the quarter of test frames with the largest own score (the "
    r"paper's Q4; for standard CP it equals $(c-0.75)/0.25$); Q4 $\sigma$: coverage of the quarter with the "
    r"largest Bridge $\sigma$ (known before the outcome). The oracle row ($\sigma$ = the true score) is an "
    r"upper bound, not a method; the leaky row is an ablation whose features see poses after the anchor; the "
    r"oracle-calibration row is a reference calibrated on the first half of each test participant's own frames, "
    r"its numbers are those of the second halves.")


def focus_cell(splits, predictors, horizons, adaptive: pd.DataFrame | None = None) -> tuple:
    """The cell of Table 3 that the figures zoom into: cal-P06, const-vel, k = 10 where they ran.

    Parameters
    ----------
    splits, predictors : iterable of str
        The split names (``"cal-P06"``, ...) and predictor names of the run, in order.
    horizons : sequence of int
        The horizons k of the run (frames).
    adaptive : pandas.DataFrame, optional
        :func:`egocp.study.experiments.adaptive_table`; where given, the cell must have been evaluated.

    Returns
    -------
    tuple of (str, str, int)
        ``(split, predictor, k)``; each the first of its kind where the preferred one did not run.

    Raises
    ------
    ValueError
        Where ``adaptive`` notes that the cell has no anchors on one side of the split.

    Examples
    --------
    >>> focus_cell(["cal-P10"], ["lightglue", "const-vel"], [20, 30])
    ('cal-P10', 'const-vel', 20)
    """
    splits, predictors = list(splits), list(predictors)
    split, pred, k = ("cal-P06" if "cal-P06" in splits else splits[0],
                      "const-vel" if "const-vel" in predictors else predictors[0],
                      10 if 10 in horizons else horizons[0])
    notes = (adaptive.set_index(["split", "predictor", "k"]).loc[[(split, pred, k)], "note"].fillna("").astype(str)
             if adaptive is not None else pd.Series([], dtype=str))
    if notes.str.contains("no calibration anchors|no test anchors").any():
        raise ValueError(f"{pred} at k={k} has no anchors on one side of {split}: "
                         "pick other predictors/horizons for this notebook")
    return split, pred, k


def require_participants(dataset: dict, wanted, root) -> None:
    """Raise a ValueError naming the participants of ``wanted`` that ``dataset`` (loaded from ``root``) lacks."""
    missing = [p for p in wanted if p not in dataset]
    if missing:
        raise ValueError(f"this section needs participant(s) {missing}, which the data at {root} lacks")


def data_description(meta: dict | None, root) -> tuple:
    """How the page names the data and its length unit.

    Parameters
    ----------
    meta : dict or None
        The synthetic set's metadata (its ``score_unit_mm``: millimetres per scene unit;
        1 mm before generator 2.0); None for EPIC-Fields data.
    root : path-like
        Where the data was loaded from.

    Returns
    -------
    tuple of (str, float or None, str)
        ``(label, unit_mm, unit)``: the data's label for captions, millimetres per scene unit
        (None on EPIC-Fields, whose COLMAP units have no scale) and the unit's name.
    """
    if meta is None:
        return f"EPIC-Fields data from {root}", None, "COLMAP units"
    unit_mm = float(meta.get("score_unit_mm", 1.0))
    return "the synthetic egocentric kitchens (not EPIC-Fields)", unit_mm, f"scene units of {unit_mm:g} mm"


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
    k = min(models.leaky)
    causal = "20 causal kinematic features"
    return [ModelRow("stage1", "Stage 1", f"{backbone} embedding", "log score", models.n_stage1, models.stage1),
            ModelRow("bridge", "Bridge", causal, "Stage 1 output", models.n_stage1, models.bridge),
            ModelRow("kinematic", "Kinematic", causal, "log score", models.n_stage1, models.kinematic),
            ModelRow("leaky", f"Leaky, k={k} (ablation)", "54 features seeing poses up to i+k", "log score",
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


def histories(history: pd.DataFrame) -> dict:
    """``{"<model>\\n<input>": {train_loss, val_loss, best_epoch}}`` from :func:`training_history`'s
    table, in its order: the panels of :func:`egocp.study.pages.adaptive.training_figure`."""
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
        :func:`training_table` (as stored in ``results/adaptive_training.csv``).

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


def training_facts(models, configs: dict, seconds: float) -> dict:
    """What the page says about the training, JSON-serialisable: ``source, n_source, k,
    n_stage1, sigma_floor`` (score units), ``seconds`` and the two batch sizes.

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


def training_note(facts: dict, table: pd.DataFrame, unit: str) -> str:
    """What the page prints after training: the source's anchors, the sigma floor, the time taken, the
    batch sizes, and a warning per undertrained regressor (:func:`undertrained`).

    Parameters
    ----------
    facts : dict
        :func:`training_facts`.
    table : pandas.DataFrame
        :func:`training_table`.
    unit : str
        The length unit of the sigma floor.
    """
    f = facts
    text = (f"source {f['source']}: {f['n_source']} const-vel anchors at k={f['k']}, {f['n_stage1']} with "
            f"embeddings; sigma floor {f['sigma_floor']:.2f} {unit}; trained in {f['seconds']:.0f} s "
            f"(batch sizes: Stage 1 {f['stage1_batch_size']}, Bridge {f['bridge_batch_size']})")
    return "\n".join([text] + [f"warning: {w}" for w in undertrained(table).values()])


def method_pivots(adaptive: pd.DataFrame, splits: dict, backends: dict, methods):
    """Every split and predictor of Table 3 as a heading and a :func:`method_pivot`.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.experiments.adaptive_table`.
    splits : dict of str to (str, sequence of str)
        ``{split: (calibration participant, test participants)}``.
    backends : dict of str to str
        ``{predictor: backend}``, in the order shown.
    methods : sequence of str

    Yields
    ------
    tuple of (str, pandas.DataFrame)
        A Markdown heading and the pivot it names.
    """
    for split, (cal, tests) in splits.items():
        for name, backend in backends.items():
            yield (f"**{split}** (calibration {cal}, test {', '.join(tests)}), {name} "
                   f"[{backend}]: coverage / q4_own / q4_sigma", method_pivot(adaptive, split, name, methods))


def method_pivot(adaptive: pd.DataFrame, split: str, predictor: str, methods) -> pd.DataFrame:
    """One split and predictor of Table 3 as text: a row per method, a column per horizon.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.experiments.adaptive_table`.
    split, predictor : str
    methods : sequence of str
        The rows, in order.

    Returns
    -------
    pandas.DataFrame
        Cells ``"coverage / q4_own / q4_sigma"`` (three decimals), columns ``k=10``, ...
    """
    d = adaptive[(adaptive.split == split) & (adaptive.predictor == predictor)].copy()
    d["cell"] = (d.coverage.map("{:.3f}".format) + " / " + d.q4_own.map("{:.3f}".format) + " / "
                 + d.q4_sigma.map("{:.3f}".format))
    pivot = d.pivot(index="method", columns="k", values="cell").reindex(list(methods))
    pivot.columns = [f"k={k}" for k in pivot.columns]
    return pivot


def table3_caption(alpha: float, data_label: str, frames, registered, source: str, backbone: str,
                   backends: dict, stage1_stride: int, skipped=(), pooled=(), unbounded: dict | None = None) -> str:
    """The caption of Table 3 (LaTeX; ``$...$`` is math).

    Parameters
    ----------
    alpha : float
        Target miscoverage.
    data_label : str
        The data (:func:`data_description`).
    frames : int or str
        Frames per participant as generated, or ``"all"``.
    registered : dict of str to int, optional
        Registered frames per participant (their range is quoted); None to leave it out.
    source : str
        The participant the difficulty models learnt from.
    backbone : str
        The Stage 1 backbone (:func:`backbone_text`).
    backends : dict of str to str
        ``{predictor label: backend}`` of the predictors the table shows.
    stage1_stride : int
        The Stage 1 rows use every ``stage1_stride``-th anchor.
    skipped : sequence of str
        Predictors that could not be built.
    pooled : sequence of str
        The participants that ``pooled``, ``quantile`` and ``weighted`` also learnt from.
    unbounded : dict of str to (float, float), optional
        ``{method: (smallest, largest fraction)}`` of test frames whose region is the whole
        space, for the methods that had any.

    Returns
    -------
    str
    """
    counts = list(registered.values()) if registered else []
    whole = "".join(f" {m}'s region is the whole space for {100 * lo:.1f}--{100 * hi:.1f}% of the test frames "
                    "(counted as covered, and as infinite in its median radius)."
                    for m, (lo, hi) in (unbounded or {}).items())
    trained = (f"Difficulty models trained on {source} only" if not pooled else
               f"Difficulty models trained on {source} (pooled, quantile and weighted: {source} and "
               f"{', '.join(pooled)})")
    return (rf"Adaptive CP across participants ($\alpha={alpha:g}$) on {data_label}, "
            rf"{frames} frames per participant"
            + (f" ({min(counts)}--{max(counts)} registered)" if registered else "")
            + rf". {trained}; Stage 1 backbone: {backbone}. "
            + "Backends: " + "; ".join(f"{n} = {b}" for n, b in backends.items()) + ". "
            + f"The Stage 1 rows use the anchors at every {stage1_stride}th frame." + whole + " "
            + _CAPTION_GUIDE
            + (f" Skipped predictors: {', '.join(skipped)}." if skipped else ""))


def table3_captioner(results, alpha: float, frames, source: str, backbone: str, stage1_stride: int):
    """The caption of Table 3 for a subset of predictors, from the stored adaptive stage.

    Parameters
    ----------
    results : egocp.study.run.adaptive.AdaptiveResults
        Its ``data``, ``labels``, ``backends``, ``skipped`` and the pooled participants.
    alpha, frames, source, backbone, stage1_stride
        As :func:`table3_caption` (``frames`` as generated; ``"all"`` is used on EPIC-Fields).

    Returns
    -------
    callable
        ``caption(predictors) -> str``.
    """
    data = results.data

    def caption(predictors):
        table = getattr(results, "table", None)
        shown = table[table["predictor"].isin(list(predictors))] if table is not None and len(table) else None
        unbounded = {}
        if shown is not None and "unbounded_fraction" in shown:
            for m, g in shown.groupby("method", sort=False):
                f = g["unbounded_fraction"].dropna()
                if len(f) and f.max() > 0:
                    unbounded[m] = (float(f.min()), float(f.max()))
        return table3_caption(alpha, data["label"], frames if data["synthetic"] else "all",
                              data["frames_of"] if data["synthetic"] else None, source, backbone,
                              {results.labels.get(n, n): results.backends[n] for n in predictors}, stage1_stride,
                              results.skipped, results.record.get("pooled", ()), unbounded)

    return caption


def stored_note(results) -> str:
    """What the page prints about the stored stage: the data, the unit, where it was read and
    how long each of its steps took when it was computed."""
    d = results.data
    return (data_note(d["root"], d["frames_of"], d["unit"], d["synthetic"])
            + f"\nstored adaptive stage: {len(results.regions)} region rows; computed in "
            + ", ".join(f"{k} {v:.0f} s" for k, v in results.record["seconds"].items()))


def tube(anchors: pd.DataFrame, cal: dict, stream: dict, participant: str, alpha: float) -> dict:
    """The tube figure's inputs: the stream video that travels furthest and the
    Bridge-normalized region of each of its anchors.

    Parameters
    ----------
    anchors : pandas.DataFrame
        The per-anchor table (the videos' paths, :func:`video_paths`).
    cal, stream : dict
        :func:`stored_streams`.
    participant : str
        The stream's participant.
    alpha : float

    Returns
    -------
    dict
        ``video`` (id), ``path`` (N, 3), ``pred`` and ``true`` (M, 3) centres of frame i + k,
        ``radius`` (M,) translation radii and ``covered`` (M,); scene units.
    """
    paths = video_paths(anchors, participant)
    video = tube_video(paths, stream["vid"])
    m = stream["vid"] == video
    radius, covered = tube_regions(cal["score"], cal["sigma"], stream["score"][m], stream["sigma"][m], alpha)
    return {"video": video, "path": paths[video], "pred": stream["pred_c"][m], "true": stream["true_c"][m],
            "radius": radius, "covered": covered}


def method_table(regions: pd.DataFrame) -> pd.DataFrame:
    """Every method that ran, what it is and what its sigma was trained on: read from the
    stored regions' provenance (``results/regions.parquet``), not typed in.

    Parameters
    ----------
    regions : pandas.DataFrame
        The stored regions (a ``provenance`` JSON per row).

    Returns
    -------
    pandas.DataFrame
        ``method, what it is, sigma from, trained on, training rows`` (the range over the
        cells: the methods that fit their own model train on each predictor's and horizon's
        source anchors), in the registry's table order (:func:`egocp.study.methods.method_names`).
    """
    import json

    from egocp.study.methods import method_labels, method_names

    ADAPTIVE_METHODS, METHOD_LABELS = method_names(), method_labels()

    rows = []
    have = regions.drop_duplicates(["method", "provenance"])[["method", "provenance"]]
    for m in [m for m in ADAPTIVE_METHODS if m in set(have["method"])] + sorted(set(have["method"]) - set(ADAPTIVE_METHODS)):
        prov = [json.loads(p) for p in have.loc[have["method"] == m, "provenance"]]
        trained = list(dict.fromkeys(p for d in prov for p in d.get("trained_on", [])))
        n = sorted({int(d.get("training_rows", 0)) for d in prov})
        rows.append({"method": m, "what it is": METHOD_LABELS.get(m, ""), "sigma from": prov[0].get("inputs", ""),
                     "trained on": ", ".join(trained) or "nothing (no training)",
                     "training rows": (f"{n[0]}" if len(n) == 1 else f"{n[0]}-{n[-1]}") if n != [0] else "0"})
    return pd.DataFrame(rows)


def sigma_ranks(ranks: pd.DataFrame, cell: tuple, methods=None) -> pd.DataFrame:
    """How well each method's sigma ranks the realised test scores in one cell: the stored
    ``results/adaptive_sigma_ranks.csv`` (:func:`egocp.study.uncertainty.sigma_rank_table`).

    Parameters
    ----------
    ranks : pandas.DataFrame
        The stored rank table.
    cell : tuple of (str, str, int)
        ``(split, predictor, k)``.
    methods : sequence of str, optional
        Methods with a sigma of their own, in display order (those that ran); default the
        registry's ranked methods in rank order (``RANKED_METHODS``).

    Returns
    -------
    pandas.DataFrame
        ``sigma from, spearman with test score, 95% interval, minus speed, its 95% interval,
        on calibration, frames``, one row per method: the interval over block-bootstrap
        resamples of the test frames, the paired difference from the untrained speed
        baseline on the same resamples, and the same correlation on the calibration frames.
    """
    from egocp.study.methods import method_names

    methods = method_names(ranked=True, order="ranks") if methods is None else methods
    split, pred, k = cell
    here = ranks[(ranks["split"] == split) & (ranks["predictor"] == pred) & (ranks["k"] == int(k))]
    here = here.set_index("method")
    rows = []
    for m in [m for m in methods if m in here.index]:
        r = here.loc[m]
        rows.append({"sigma from": m, "spearman with test score": float(r.spearman),
                     "95% interval": _interval_text(r.spearman_lo, r.spearman_hi),
                     "minus speed": float(r.vs_baseline),
                     "its 95% interval": _interval_text(r.vs_baseline_lo, r.vs_baseline_hi),
                     "on calibration": float(r.spearman_cal), "frames": int(r.n)})
    return pd.DataFrame(rows)


def _interval_text(lo, hi, digits: int = 2) -> str:
    return "" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def rank_sentences(ranks: pd.DataFrame, cell: tuple, causal=None) -> list:
    """What the stored rank table says about the focus cell, each claim chosen by an interval:
    every learned causal sigma against the untrained speed baseline (paired difference on the
    same resamples), and the leakage ablation against the causal sigma that ranks the
    calibration frames best (chosen without test outcomes).

    Parameters
    ----------
    ranks : pandas.DataFrame
        The stored rank table (:func:`egocp.study.uncertainty.sigma_rank_table`).
    cell : tuple of (str, str, int)
    causal : sequence of str, optional
        The learned causal methods (default the registry's causal, learned, ranked ones).

    Returns
    -------
    list of str
        Markdown bullet lines (none where the cell has no speed row).
    """
    from egocp.study.findings import verdict
    from egocp.study.methods import method_names

    causal = method_names(causal=True, learned=True, ranked=True) if causal is None else causal
    split, pred, k = cell
    here = ranks[(ranks["split"] == split) & (ranks["predictor"] == pred) & (ranks["k"] == int(k))].set_index("method")
    if "speed" not in here.index:
        return []
    speed = here.loc["speed"]
    lines = []
    words = {"holds": "ranks them better than", "inverts": "ranks them worse than",
             "no difference": "cannot be told apart from"}
    parts = []
    for m in [m for m in causal if m in here.index]:
        r = here.loc[m]
        said = verdict(r.vs_baseline_lo, r.vs_baseline_hi, 0.0, holds_below=False)
        parts.append(f"{m} (rho {r.spearman:.2f}) {words[said]} it (difference {r.vs_baseline:+.2f}, 95% interval "
                     f"{_interval_text(r.vs_baseline_lo, r.vs_baseline_hi)})")
    inverted = [m for m in causal if m in here.index and "spearman_displacement" in here
                and here.loc[m].spearman_displacement < 0]
    if inverted:
        lines.append("- Why a learned sigma can rank below zero: on these test frames it falls as the camera moves "
                     "faster (rank correlation with the true displacement: " + ", ".join(
                         f"{m} {here.loc[m].spearman_displacement:.2f}" for m in inverted)
                     + "), where the score grows with it: the model extrapolates the source participant's relation "
                       "the wrong way to motion the source did not show.")
    lines.append(f"- Against one raw causal feature ({split}, {pred}, k={k}): the camera's speed over the last step "
                 f"ranks the test scores with rho = {speed.spearman:.2f} "
                 f"{_interval_text(speed.spearman_lo, speed.spearman_hi)}, untrained; " + "; ".join(parts) + ".")
    # the like-for-like ablation where it ran (the same model class on the leaky features)
    leak = next((m for m in ("leaky-loglinear", "leaky") if m in here.index), None)
    best = here.loc[leak].best_causal if leak else ""
    if isinstance(best, str) and best in here.index:
        r = here.loc[leak]
        said = verdict(r.vs_best_causal_lo, r.vs_best_causal_hi, 0.0, holds_below=False)
        verdict_text = {"holds": "ranks them better, as a model that sees the future must",
                        "inverts": "ranks them worse, so the ablation does not show what a leak buys here",
                        "no difference": "cannot be told apart from it, so the ablation does not show a leak here"}[said]
        lines.append(f"- The leakage ablation against the best causal sigma on the calibration frames ({best}, "
                     f"rho {here.loc[best].spearman_cal:.2f} there): {leak} rho {r.spearman:.2f} vs "
                     f"{here.loc[best].spearman:.2f} on the test frames; it {verdict_text} (paired difference "
                     f"{r.vs_best_causal:+.2f}, 95% interval {_interval_text(r.vs_best_causal_lo, r.vs_best_causal_hi)}).")
    return lines


def stored_streams(regions: pd.DataFrame, anchors: pd.DataFrame, splits: dict, cell: tuple, participant: str,
                   method: str = "bridge") -> tuple:
    """The calibration participant's anchors and one test participant's, with a method's sigma,
    from the stored regions (``results/regions.parquet``): nothing is recomputed.

    Parameters
    ----------
    regions : pandas.DataFrame
        :func:`egocp.study.experiments.adaptive_study`'s regions (calibration and test rows).
    anchors : pandas.DataFrame
        The per-anchor table (the predicted and true centres of frame i + k).
    splits : dict of str to (str, sequence of str)
    cell : tuple of (str, str, int)
        ``(split, predictor, k)``.
    participant : str
        The stream's participant, one of the split's test participants.
    method : str
        Whose sigma (default the Bridge's).

    Returns
    -------
    tuple of dict
        ``(calibration, stream)``, each ``score`` (N,) geodesic scores, ``sigma`` (N,) score
        units, ``vid`` (N,), ``pred_c`` and ``true_c`` (N, 3) scene units, in time order.

    Raises
    ------
    ValueError
        Where ``participant`` is not a test participant of the split, or the regions hold no
        rows of that cell.
    """
    split, predictor, k = cell
    cal, tests = splits[split]
    if participant not in tests:
        raise ValueError(f"stream_participant: {participant} is not a test participant of {split}")
    keys = ["participant", "video", "anchor"]
    cells = anchors[(anchors.predictor == predictor) & (anchors.k == int(k))].set_index(keys)
    out = []
    for role, pid in (("calibration", cal), ("test", participant)):
        rows = regions[(regions.split == split) & (regions.predictor == predictor) & (regions.k == int(k))
                       & (regions.score == "geodesic") & (regions.method == method) & (regions.role == role)
                       & (regions.participant == pid)]
        if rows.empty:
            raise ValueError(f"regions: no {role} rows of {method} for {pid} in {split}, {predictor}, k={k}")
        at = cells.loc[pd.MultiIndex.from_frame(rows[keys])]
        out.append({"score": rows.score_geodesic.to_numpy(float), "sigma": rows.sigma.to_numpy(float),
                    "vid": rows.video.to_numpy(), "pred_c": at[["pred_cx", "pred_cy", "pred_cz"]].to_numpy(),
                    "true_c": at[["true_cx", "true_cy", "true_cz"]].to_numpy()})
    return tuple(out)


@dataclass
class OnlineStream:
    """Fixed and adaptive conformal prediction on one stream (:func:`online_stream`).

    Attributes
    ----------
    covered : dict of str to numpy.ndarray of bool, each shape (T,)
        Per frame, whether each method's region held the realised score; keys ``"fixed split
        CP"``, ``"fixed normalized CP (Bridge)"``, ``"ACI (gamma=...)"``, ``"ACI normalized
        (Bridge, gamma=...)"``.
    fixed_threshold : numpy.ndarray, shape (T,)
        Split CP's radius (score units), the same for every frame.
    aci, aci_normalized : egocp.study.streams.StreamRun
        ACI on the raw scores and on the Bridge-normalized ones (radii ``threshold``, score units;
        infinite where the working level asks for more than the buffer holds).
    runs : dict of str to egocp.study.streams.StreamRun
        Every method's run by its label (``covered`` is their covered flags).
    alpha, gamma : float
        Target miscoverage and ACI step size.
    window : int
        Frames of the rolling coverage (at most T).
    bound : float
        Gibbs-Candes bound on ``|miss rate - alpha|`` after T frames.
    """

    covered: dict
    fixed_threshold: np.ndarray
    aci: object
    aci_normalized: object
    alpha: float
    gamma: float
    window: int
    bound: float
    runs: dict = dataclasses.field(default_factory=dict)

    @property
    def T(self) -> int:
        """Frames in the stream."""
        return len(self.fixed_threshold)

    def table(self) -> pd.DataFrame:
        """``method, long-run coverage, min rolling coverage (<window> frames)``, one row per
        method, and where the runs are kept ``mean radius`` (over the bounded frames) and
        ``unbounded frames`` (regions that were the whole space)."""
        w = self.window
        rows = []
        for m, c in self.covered.items():
            row = {"method": m, "long-run coverage": float(c.mean()),
                   f"min rolling coverage ({w} frames)": float(rolling_coverage(c, w)[w - 1:].min())}
            run = self.runs.get(m)
            if run is not None:
                bounded = np.isfinite(run.threshold)
                row["mean radius"] = float(run.threshold[bounded].mean()) if bounded.any() else float("nan")
                row["unbounded frames"] = int((~bounded).sum())
            rows.append(row)
        return pd.DataFrame(rows)

    def report(self, heading: str) -> str:
        """The stream and the Gibbs-Candes bound, then one line per ACI variant: its ``|miss rate -
        alpha|`` against :attr:`bound`.

        Parameters
        ----------
        heading : str
            What the stream is (``"P07, 1200 anchors (cal P06, const-vel, k=10)"``).
        """
        out = [f"stream: {heading}; Gibbs-Candes bound on |miss rate - alpha| after T frames: {self.bound:.4f}"]
        for m in (f"ACI (gamma={self.gamma:g})", f"ACI normalized (Bridge, gamma={self.gamma:g})"):
            gap = abs(1 - self.covered[m].mean() - self.alpha)
            out.append(f"  {m}: |miss rate - alpha| = {gap:.4f} <= {self.bound:.4f}: {gap <= self.bound}")
        return "\n".join(out)


def online_stream(cal_scores, cal_sigma, scores, sigma, alpha: float, gamma: float, window: int) -> OnlineStream:
    """Run fixed split CP, fixed normalized CP and ACI (raw and normalized) over one stream.

    Parameters
    ----------
    cal_scores, cal_sigma : array_like, shape (n,)
        Calibration scores and their sigma (score units).
    scores, sigma : array_like, shape (T,)
        The stream's realised scores and sigma, in time order.
    alpha : float
        Target miscoverage.
    gamma : float
        ACI step size.
    window : int
        Frames of the rolling coverage; capped at T.

    Returns
    -------
    OnlineStream
    """
    from egocp.study.streams import STREAM_METHODS, get_stream_method

    cal_scores, cal_sigma = np.asarray(cal_scores, float), np.asarray(cal_sigma, float)
    scores, sigma = np.asarray(scores, float), np.asarray(sigma, float)
    T = len(scores)
    runs = {}
    for name in STREAM_METHODS:   # each registered online method (egocp.study.streams), one pass each
        method = get_stream_method(name, alpha, gamma).calibrate(cal_scores, cal_sigma)
        runs[name] = (method.label, method.run(scores, sigma))
    labelled = {label: run for label, run in runs.values()}
    return OnlineStream({label: run.covered for label, run in labelled.items()}, runs["fixed"][1].threshold,
                        runs["aci"][1], runs["aci-normalized"][1], alpha, gamma, int(min(window, T)),
                        aci_error_bound(alpha, gamma, T), labelled)


def tube_video(paths: dict, videos, min_anchors: int = 50) -> str:
    """The video of a stream that travels furthest (walks as well as pauses).

    Parameters
    ----------
    paths : dict of str to array_like, shape (N, 3)
        Each video's camera centres in time order (scene units), e.g. :func:`video_paths`.
    videos : array_like of str, shape (T,)
        The video id of every anchor of the stream.
    min_anchors : int
        Only videos with at least this many anchors count (or with the most anchors, where
        none has that many).

    Returns
    -------
    str
        The video id.
    """
    vids, counts = np.unique(np.asarray(videos), return_counts=True)
    eligible = [v for v, n in zip(vids, counts) if n >= min(min_anchors, counts.max())]

    def path_length(v):
        return float(np.linalg.norm(np.diff(np.asarray(paths[v], float), axis=0), axis=1).sum())

    return str(max(eligible, key=path_length))


def video_paths(anchors: pd.DataFrame, participant: str, predictor: str = "const-vel", k: int = 10) -> dict:
    """Each video's true camera path from the per-anchor table: the centres of frame i + k of
    the predictor's anchors (const-vel has one at every registered frame), in time order.

    Returns
    -------
    dict of str to numpy.ndarray, shape (N, 3)
        Scene units.
    """
    rows = anchors[(anchors.participant == participant) & (anchors.predictor == predictor) & (anchors.k == k)]
    return {str(v): g.sort_values("anchor")[["true_cx", "true_cy", "true_cz"]].to_numpy(float)
            for v, g in rows.groupby("video", sort=False)}


def tube_regions(cal_scores, cal_sigma, scores, sigma, alpha: float) -> tuple:
    """Bridge-normalized CP regions of some anchors: translation radius and coverage.

    Parameters
    ----------
    cal_scores, cal_sigma : array_like, shape (n,)
        Calibration scores and sigma (score units).
    scores, sigma : array_like, shape (M,)
        The anchors' realised scores and sigma.
    alpha : float

    Returns
    -------
    tuple of numpy.ndarray
        ``(radius, covered)``, each shape (M,): the largest centre error a region admits when
        the rotation is exact (scene units), and whether the realised score was inside.
    """
    threshold = SplitCP(alpha).calibrate(cal_scores, sigma=cal_sigma).threshold(sigma=sigma)
    return region_size(threshold).translation, np.asarray(scores) <= threshold


def reported_comparison(paper: pd.DataFrame, adaptive: pd.DataFrame, splits, horizons) -> pd.DataFrame:
    """The paper's Table 3 beside this run's cells.

    Parameters
    ----------
    paper : pandas.DataFrame
        The reported numbers (:func:`egocp.study.notebook.reported_numbers`): ``table, setting``
        (``"cal=P06 ..."``), ``predictor, k, method, metric, value``.
    adaptive : pandas.DataFrame
        :func:`egocp.study.experiments.adaptive_table`.
    splits : iterable of str
        The splits of this run; reported cells of other splits or horizons are left out.
    horizons : sequence of int

    Returns
    -------
    pandas.DataFrame
        ``split, predictor, k, method, paper_coverage, paper_q4_own, paper_q4_identity`` (what
        the identity (c - 0.75)/0.25 makes of the reported coverage; standard CP only),
        ``here_coverage, here_q4_own, here_q4_sigma`` (NaN where this run has no such cell).
    """
    t3 = paper[paper["table"].astype(str) == "3"].copy()
    t3["split"] = "cal-" + t3.setting.str.extract(r"cal=(P\d+)", expand=False)
    t3 = t3[t3.k.isin(horizons) & t3.split.isin(list(splits))]
    rep = t3.pivot_table(index=["split", "predictor", "k", "method"], columns="metric", values="value")
    rep = rep.rename(columns={"overall_coverage": "paper_coverage", "q4_coverage_by_own_score": "paper_q4_own"})
    ident = ((rep.paper_coverage - 0.75) / 0.25).clip(0, 1)
    rep["paper_q4_identity"] = ident.where(rep.index.get_level_values("method") == "std-cp")
    ours = adaptive.set_index(["split", "predictor", "k", "method"])[["coverage", "q4_own", "q4_sigma"]]
    ours.columns = ["here_coverage", "here_q4_own", "here_q4_sigma"]
    return rep.join(ours, how="left").reset_index()


def rotation_extents(adaptive: pd.DataFrame) -> str:
    """The distinct rotation extents of the median regions (degrees, one decimal), e.g. ``"180"``."""
    return ", ".join(f"{d:g}" for d in sorted(adaptive.radius_deg_median.round(1).unique()))


def shift_markdown(shift: pd.DataFrame, halves: pd.DataFrame, splits, predictor: str, k: int, alpha: float,
                   unit: str) -> str:
    """The page's account of the two splits' asymmetry: one sentence per split from the
    shift table (:func:`egocp.study.findings.shift_sentence`) and, for each split, the
    methods whose coverage on the oracle calibration's second halves is below, level with
    and above the oracle's (paired 95% intervals).

    Parameters
    ----------
    shift, halves : pandas.DataFrame
        ``results/adaptive_shift.csv`` and ``results/adaptive_second_halves.csv``.
    splits : iterable of str
    predictor : str
    k : int
    alpha : float
    unit : str
        The length unit of the camera steps.

    Returns
    -------
    str
        Markdown; a note where the tables are empty (a run before they existed).
    """
    from egocp.study.findings import shift_sentence, verdict

    if shift is None or shift.empty:
        return "*No shift table in this run's results (rerun `egocp reproduce`).*"
    lines = []
    for split in splits:
        text = shift_sentence(shift, split, predictor, k, alpha, unit)
        if not text:
            continue
        lines.append(f"- **{split}**: {text}")
        d = halves[(halves["split"] == split) & (halves["predictor"] == predictor) & (halves["k"] == int(k))
                   & (halves["method"] != "oracle-calibration")]
        if len(d):
            said = {v: [] for v in ("holds", "no difference", "inverts")}
            for r in d.itertuples():
                said[verdict(r.vs_reference_coverage_lo, r.vs_reference_coverage_hi, 0.0, holds_below=True)].append(
                    f"`{r.method}`")
            lines.append(f"  On the same second halves, below the oracle calibration: {', '.join(said['holds']) or 'none'}; "
                         f"level with it: {', '.join(said['no difference']) or 'none'}; above it: "
                         f"{', '.join(said['inverts']) or 'none'}.")
    return "\n".join(lines)


def transfer_pivot(transfer: pd.DataFrame) -> pd.DataFrame | None:
    """The transfer checks per method, split and horizon (coverage, lowest sigma-quartile
    coverage, radius ratio to standard CP); None where the run has none (no const-vel)."""
    if transfer is None or not len(transfer):
        return None
    return transfer.pivot_table(index="method", columns=["split", "k"], values=["coverage", "q_min", "radius_ratio"],
                                sort=False).round(3)


def summary_lines(adaptive: pd.DataFrame, ranks: pd.DataFrame, online: OnlineStream, *, data_label: str,
                  source: str, splits: dict, backends: dict, horizons, skipped, backbone: str, backbone_note,
                  focus: tuple, unit: str, stream_participant: str, training: pd.DataFrame | None = None,
                  quality: pd.DataFrame | None = None, transfer: pd.DataFrame | None = None,
                  alpha: float = 0.1, rank_table: pd.DataFrame | None = None) -> list:
    """The bullet points of the page's summary; the sentences about the leak, the Bridge's ranking
    and the training are chosen from the numbers.

    Parameters
    ----------
    adaptive : pandas.DataFrame
        :func:`egocp.study.experiments.adaptive_table`.
    ranks : pandas.DataFrame
        :func:`sigma_ranks` on the focus cell (at least the bridge, kinematic and leaky rows).
    rank_table : pandas.DataFrame, optional
        The stored rank table with its intervals: where given, the comparisons with the speed
        baseline and the leakage ablation are chosen from its paired intervals
        (:func:`rank_sentences`).
    online : OnlineStream
        The stream of :func:`online_stream`.
    data_label, source : str
        The data (:func:`data_description`) and the source participant.
    splits : dict of str to (str, sequence of str)
        ``{split: (calibration participant, test participants)}``.
    backends : dict of str to str
        ``{predictor: backend}``.
    horizons : list of int
    skipped : sequence of str
        Predictors that could not be built.
    backbone : str
        The Stage 1 backbone (:func:`backbone_text`); ``backbone_note`` is truthy where DINOv2
        was asked for but its weights were missing.
    focus : tuple of (str, str, int)
        The focus cell (:func:`focus_cell`): ranks were computed there, and the coverage lines
        quote its predictor.
    unit : str
        The length unit of the radii.
    stream_participant : str
    training : pandas.DataFrame, optional
        :func:`training_table` of the difficulty regressors; those whose early stopping never
        triggered (:func:`undertrained`) are named.
    quality, transfer : pandas.DataFrame, optional
        Stage 1 per backbone and the transfer checks: their sentences close the summary
        (:func:`egocp.study.backbone_quality.quality_sentence`,
        :func:`egocp.study.transfer.transfer_sentences` at ``alpha``); an empty table adds none.

    Returns
    -------
    list of str
        Markdown list items.
    """
    split_f, pred_f, k_f = focus
    lines = [f"- Data: {data_label}; source {source}; splits " + "; ".join(
        f"{s} (test {'+'.join(t)})" for s, (c, t) in splits.items()) + "; predictors "
        + ", ".join(f"{n} [{b}]" for n, b in backends.items()) + f"; horizons {horizons}."
        + (f" Skipped: {', '.join(skipped)}." if skipped else ""),
        f"- Stage 1 backbone: {backbone}" + (" (DINOv2 weights not available offline)." if backbone_note else ".")]
    mine = adaptive[adaptive.predictor == pred_f]
    for s in splits:
        for k in horizons:
            parts = []
            for m in SUMMARY_METHODS:
                r = mine[(mine.split == s) & (mine.k == k) & (mine.method == m)].iloc[0]
                parts.append(f"{m} {r.coverage:.3f}/{r.q4_own:.3f}/{r.q4_sigma:.3f} (r {r.radius_trans_median:.0f})")
            lines.append(f"- {s}, {pred_f}, k={k} (coverage/q4_own/q4_sigma, median radius {unit}): "
                         + "; ".join(parts))
    lines.append(f"- Online ({stream_participant}, {online.T} anchors): " + "; ".join(
        f"{m} {c.mean():.3f}" for m, c in online.covered.items()) + f"; ACI bound {online.bound:.4f}.")
    lines.append(f"- Rotation extents of the median regions: {rotation_extents(adaptive)} deg (the translation "
                 "term dominates the score).")
    rho = ranks.set_index("sigma from")["spearman with test score"]
    lines.append(f"- How well sigma ranks the test errors ({split_f}, {pred_f}, k={k_f}; Spearman): "
                 + ", ".join(f"{m} {v:.2f}" for m, v in rho.items()) + ".")
    if rank_table is not None:
        lines += rank_sentences(rank_table, focus)
    if rho["bridge"] < 0.3:
        lines.append(f"- The Bridge's sigma hardly ranks the test errors (rho = {rho['bridge']:.2f}): normalized CP "
                     "then moves coverage between sigma quartiles (the top quartile gains what the bottom one loses) "
                     "instead of repairing the frames that are actually hard.")
    late = list(undertrained(training)) if training is not None else []
    if late:
        lines.append("- Early stopping never triggered (validation loss still improving) for: "
                     f"{', '.join(late)} (see the training curves; `train_batch_size` sets the "
                     "mini-batch size).")
    if quality is not None and len(quality):
        from egocp.study.backbone_quality import quality_sentence

        lines.append(quality_sentence(quality))
    if transfer is not None and len(transfer):
        from egocp.study.transfer import transfer_sentences

        lines += transfer_sentences(transfer, alpha)
    return lines
