"""The adaptive stage of the study: difficulty models, every method's regions, Table 3 and the
checks over them, computed once and stored beside the spine.

The adaptive stage of the study's graph (:mod:`egocp.study.run.stages.adaptive`) runs
:func:`build_adaptive` after the predictions; notebook 03 reads what it wrote
(:func:`load_adaptive`). Nothing else trains a model or embeds an image.

Files (under ``results/``):

==================================  ===========================================================
``regions.parquet``                 every method's region of every test frame and the sigma of
                                    every calibration frame it used, for both scores
``adaptive.csv``                    Table 3 (geodesic score), a group-by over the regions
``adaptive_balanced.csv``           Table 3 with the balanced score (const-vel)
``stage1_quality.csv``              Stage 1 per backbone on held-out participants
``stage1_probe.csv``                a linear probe of each backbone for the activity label
``adaptive_transfer.csv``           the transfer targets per split and horizon
``adaptive_training.csv``           the difficulty regressors (rows, epochs, losses)
``adaptive_training_history.csv``   their per-epoch losses
``adaptive_sigma_ranks.csv``         every sigma's Spearman with the held-out scores
``adaptive_learning_curve.csv``      the log-linear sigma's rank against its training rows
``adaptive_second_halves.csv``       every method against the oracle calibration, second halves
``adaptive_shift.csv``               each participant's own threshold and coverage per split
``adaptive_headline.csv``            three methods by calibration-edged step quartile, overall, radius
``adaptive.json``                   the settings, the backbone, the training facts, seconds
==================================  ===========================================================
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from egocp._io import atomic_write_text

__all__ = ["AdaptiveSettings", "AdaptiveResults", "ADAPTIVE_FILES", "RECORD", "make_backbone", "build_adaptive",
           "load_adaptive", "stale_reason"]

#: What :func:`build_adaptive` writes under ``results/``, by the name :class:`AdaptiveResults` gives it.
ADAPTIVE_FILES = {"regions": "regions.parquet", "table": "adaptive.csv", "balanced": "adaptive_balanced.csv",
                  "quality": "stage1_quality.csv", "probe": "stage1_probe.csv", "transfer": "adaptive_transfer.csv",
                  "training": "adaptive_training.csv", "history": "adaptive_training_history.csv",
                  "sigma_ranks": "adaptive_sigma_ranks.csv", "learning": "adaptive_learning_curve.csv",
                  "halves": "adaptive_second_halves.csv", "shift": "adaptive_shift.csv",
                  "headline": "adaptive_headline.csv"}
RECORD = "adaptive.json"


@dataclass(frozen=True)
class AdaptiveSettings:
    """What the adaptive stage's numbers depend on beyond the data and the predictions.

    Attributes
    ----------
    alpha : float
        Target miscoverage.
    horizons : tuple of int
        k in frames.
    backbone : str
        Stage 1's backbone choice (``"auto"``, ``"disk"``, ``"image-stats"``, a DINOv2 name).
    dinov2 : str or None
        A local DINOv2 folder.
    stage1_stride, stage1_eval_stride : int
        Every n-th source anchor trains Stage 1 and the Bridge; the ``stage1`` row embeds the
        anchors at every n-th frame number.
    train_batch_size : int or None
        Mini-batch size of the difficulty models (None: the library's).
    source : str
        The participant the difficulty models learn from.
    pooled_sources : tuple of str or None
        More training participants for ``pooled``/``quantile``/``weighted`` (None: the
        study's participants that no split uses).
    own_sigma : bool
        The visual predictors' sigma models learn from their own scores.
    splits : dict
        ``{split: (calibration participant, test participants)}``; default the study's.
    """

    alpha: float = 0.1
    horizons: tuple = (10, 20, 30)
    backbone: str = "auto"
    dinov2: str | None = None
    stage1_stride: int = 4
    stage1_eval_stride: int = 8
    train_batch_size: int | None = None
    source: str = "P01"
    pooled_sources: tuple | None = None
    own_sigma: bool = True
    splits: dict = field(default_factory=dict)

    def __post_init__(self):
        from egocp.study.protocol import ADAPTIVE_SPLITS

        object.__setattr__(self, "horizons", tuple(int(k) for k in self.horizons))
        if self.pooled_sources is not None:
            object.__setattr__(self, "pooled_sources", tuple(self.pooled_sources))
        splits = self.splits or ADAPTIVE_SPLITS
        object.__setattr__(self, "splits", {s: (c, tuple(t)) for s, (c, t) in splits.items()})

    def to_json(self) -> dict:
        out = asdict(self)
        out["horizons"] = list(self.horizons)
        out["splits"] = {s: [c, list(t)] for s, (c, t) in self.splits.items()}
        out["pooled_sources"] = None if self.pooled_sources is None else list(self.pooled_sources)
        return out

    def participants(self) -> list:
        """The source and every participant of a split, in order."""
        return list(dict.fromkeys([self.source] + [p for c, t in self.splits.values() for p in (c, *t)]))


@dataclass
class AdaptiveResults:
    """What the adaptive stage stored, read back (:func:`load_adaptive`).

    Attributes
    ----------
    table, balanced : pandas.DataFrame
        Table 3 with the geodesic and with the balanced score.
    regions : pandas.DataFrame
        The per-frame regions (:func:`egocp.study.tables.adaptive.adaptive_study`).
    quality, transfer, training, history : pandas.DataFrame
        Stage 1 per backbone, the transfer checks, the regressors and their losses.
    probe : pandas.DataFrame
        The linear probe of each backbone for the activity label on held-out participants
        (:func:`egocp.study.probe.probe_table`; empty without activity labels).
    sigma_ranks : pandas.DataFrame
        Every sigma method's Spearman with the held-out scores, with its block-bootstrap
        interval (:func:`egocp.study.uncertainty.sigma_rank_table`).
    learning : pandas.DataFrame
        The log-linear sigma's rank against its training rows
        (:func:`egocp.study.learning_curve.learning_curve`; empty without const-vel).
    halves : pandas.DataFrame
        Every method against the oracle calibration on the same second halves of the test
        participants (:func:`egocp.study.halves.second_half_table`).
    shift : pandas.DataFrame
        Each participant's own threshold beside the calibration participant's
        (:func:`egocp.study.halves.shift_table`).
    headline : pandas.DataFrame
        Coverage by calibration-edged quartile of the camera step and overall, with the mean
        radius, of standard CP, the recommended causal sigma (the calibration-only rule of
        :mod:`egocp.study.methods.choice`) and Mondrian CP on displacement
        (:func:`egocp.study.headline.headline_table`; empty without const-vel).
    record : dict
        ``settings``, ``data`` (``root, synthetic, label, unit_mm, unit, frames_of``),
        ``backends`` and ``labels`` per predictor, ``skipped`` predictors, ``backbone,
        backbone_note, no_weights, pooled, training`` (facts), ``small_cnn`` (its training facts, None
        where it did not run), ``sigma_from``, ``seconds`` (per step), ``anchors_digest``.
    """

    table: pd.DataFrame
    balanced: pd.DataFrame
    regions: pd.DataFrame
    quality: pd.DataFrame
    probe: pd.DataFrame
    transfer: pd.DataFrame
    training: pd.DataFrame
    history: pd.DataFrame
    sigma_ranks: pd.DataFrame
    learning: pd.DataFrame
    halves: pd.DataFrame
    shift: pd.DataFrame
    headline: pd.DataFrame
    record: dict
    #: The per-anchor table the regions came from (``results/anchors.parquet``), where read.
    anchors: pd.DataFrame | None = None

    @property
    def data(self) -> dict:
        """``root, synthetic, label, unit_mm, unit, frames_of`` of the data."""
        return self.record["data"]

    @property
    def backbone(self) -> str:
        return self.record["backbone"]

    @property
    def labels(self) -> dict:
        """Per predictor, its label for figures (naming a stand-in backend)."""
        return self.record["labels"]

    @property
    def backends(self) -> dict:
        return self.record["backends"]

    @property
    def skipped(self) -> dict:
        """Predictors that could not run, with why."""
        return self.record["skipped"]

    @property
    def splits(self) -> dict:
        return {s: (c, tuple(t)) for s, (c, t) in self.record["settings"]["splits"].items()}


def _digest(path: Path) -> str | None:
    """What the per-anchor table at ``path`` was computed from: a hash of the provenance that
    :func:`egocp.study.anchors.write_anchor_table` stores (the digest of every prediction and
    the guard), not of the file's bytes, which a rerun from cached predictions need not
    reproduce, in a canonical key order; the bytes where the file has no provenance. None where
    there is no file."""
    from egocp.study.anchors import PROVENANCE_KEY

    path = Path(path)
    try:
        import pyarrow.parquet as pq

        stored = (pq.read_schema(path).metadata or {}).get(PROVENANCE_KEY)
        # canonical: the predictions arrive in completion order, the dictionary's order
        stored = json.dumps(json.loads(stored), sort_keys=True).encode() if stored is not None else None
    except Exception:  # not a parquet file, or unreadable: fall back to the bytes
        stored = None
    try:
        return hashlib.sha256(stored if stored is not None else path.read_bytes()).hexdigest()
    except OSError:
        return None


def make_backbone(choice: str = "auto", dinov2=None, cache_dir=None, device: str | None = None):
    """The Stage-1 image backbone: DINOv2 where its weights are on this machine, else DISK
    (the LightGlue checkpoints), else the handcrafted image statistics.

    Parameters
    ----------
    choice : str
        ``"auto"`` (DINOv2 if its weights are offline, else ``disk`` if its checkpoint is
        installed, else ``image-stats``), ``"disk"``, ``"image-stats"`` or a DINOv2 name such
        as ``"dinov2-vits14"`` (a named backbone whose weights are missing is an error).
    dinov2 : str or Path, optional
        A local DINOv2 folder (``save_pretrained`` layout); default the Hugging Face cache.
    cache_dir : Path, optional
        The embedding cache.
    device : str, optional
        Default ``"cuda"`` where available, else ``"cpu"``.

    Returns
    -------
    backbone : Backbone
    note : str or None
        Why ``auto`` did not get DINOv2 (and, where it fell back to ``image-stats``, why not
        DISK either); ``None`` when it did not fall back.
    """
    from egocp.difficulty import MissingWeightsError, get_backbone

    if choice == "image-stats":
        return get_backbone("image-stats", cache_dir=cache_dir, progress=False), None
    if device is None:
        import torch

        device = "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "disk":
        return get_backbone("disk", cache_dir=cache_dir, progress=False, device=device), None
    name = "dinov2-vits14" if choice == "auto" else choice
    kw = {"cache_dir": cache_dir, "progress": False, "device": device}
    if dinov2:
        kw["path_or_name"] = str(dinov2)
    try:
        return get_backbone(name, **kw), None
    except MissingWeightsError as exc:
        if choice != "auto":
            raise
        note = str(exc).split(";")[0]
    try:
        return get_backbone("disk", cache_dir=cache_dir, progress=False, device=device), note
    except FileNotFoundError as exc:   # the LightGlue checkpoints' own error, as MissingWeightsError is one
        return get_backbone("image-stats", cache_dir=cache_dir, progress=False), f"{note}; {exc}"



def build_adaptive(dataset: dict, predictions: dict, anchors: pd.DataFrame, settings: AdaptiveSettings,
                   results: Path, cache: Path | None = None, *, root=None, meta: dict | None = None,
                   skipped: dict | None = None, log=print, extra: dict | None = None) -> dict:
    """Train the difficulty models, compute every method's regions and the tables over them,
    and write them under ``results`` (see the module docstring).

    Parameters
    ----------
    dataset : dict of str to Participant
        At least the source, the splits' participants and the pooled ones.
    predictions : dict of str to dict
        ``{predictor: {(video, k): Prediction}}``.
    anchors : pandas.DataFrame
        Their per-anchor table (``results/anchors.parquet``).
    settings : AdaptiveSettings
    results : Path
        The results folder.
    cache : Path, optional
        The cache folder (embeddings under ``cache/embeddings``).
    root : path-like, optional
        Where the data was loaded from (for the page's data label).
    meta : dict, optional
        The synthetic set's metadata (None for EPIC-Fields data): the length unit.
    skipped : dict of str to str, optional
        Predictors that could not run, with why (said in the caption).
    extra : dict, optional
        More entries for the record (``egocp reproduce``: the library's fingerprint).
    log : callable
        Progress messages.

    Returns
    -------
    dict
        The record written to ``results/adaptive.json``.
    """
    from egocp.difficulty import fit_models_by_predictor
    from egocp.study.backbone_quality import fit_other_backbones, stage1_quality
    from egocp.study.probe import probe_backbones, probe_table
    from egocp.study.tables.adaptive import adaptive_study
    from egocp.study import training_record as training
    from egocp.study.dataset import data_description
    from egocp.study.report.files import write_csv, write_parquet
    from egocp.study.run.site import PAPER_PARTICIPANTS
    from egocp.study.transfer import transfer_table
    from egocp.study.learning_curve import learning_curve
    from egocp.study.uncertainty import sigma_rank_table
    from egocp.study.halves import second_half_table, shift_table
    from egocp.study.headline import headline_table

    results = Path(results)
    results.mkdir(parents=True, exist_ok=True)
    s = settings
    wanted = s.participants()
    missing = [p for p in wanted if p not in dataset]
    if missing:
        raise ValueError(f"adaptive stage: the data lack participant(s) {missing} of its splits")
    pooled = [p for p in (s.pooled_sources or PAPER_PARTICIPANTS) if p in dataset and p not in wanted]
    embeddings = None if cache is None else Path(cache) / "embeddings"
    seconds = {}

    t0 = time.perf_counter()
    bb, backbone_note = make_backbone(s.backbone, dinov2=s.dinov2, cache_dir=embeddings)
    configs = training.training_configs(s.train_batch_size)
    models = fit_models_by_predictor(dataset[s.source], bb, predictions, s.own_sigma, k=10,
                                     stage1_stride=s.stage1_stride, pooled_sources=[dataset[p] for p in pooled],
                                     quantile_level=1 - s.alpha, **configs)
    seconds["models"] = time.perf_counter() - t0
    shown = models.get("const-vel", next(iter(models.values())))   # the paper's: const-vel's scores
    rows = training.model_rows(shown, bb.name)
    facts = training.training_facts(shown, configs, seconds["models"])
    log(f"  difficulty models: {len(models)} set(s) trained on {s.source} in {seconds['models']:.0f} s "
        f"(Stage 1 backbone {bb.name})")

    t0 = time.perf_counter()
    fitted, no_weights = fit_other_backbones(dataset[s.source], {bb.name: (shown, bb)}, k=10,
                                             stage1_stride=s.stage1_stride, cache_dir=embeddings, **configs)
    tests = sorted({p for c, t in s.splits.values() for p in (c, *t)})
    quality = stage1_quality(dataset, anchors, fitted, tests, stride=s.stage1_eval_stride)
    seconds["stage1_quality"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    probe = probe_table(dataset, anchors, probe_backbones(fitted, embeddings), s.source, tests,
                        train_stride=s.stage1_stride, test_stride=s.stage1_eval_stride)
    seconds["probe"] = time.perf_counter() - t0
    log(f"  Stage 1 quality and the activity probe: {len(quality)} backbone(s) in "
        f"{seconds['stage1_quality'] + seconds['probe']:.0f} s")

    t0 = time.perf_counter()
    table, regions = adaptive_study(dataset, predictions, models, backbone=bb, splits=s.splits, ks=s.horizons,
                                    alpha=s.alpha, stage1_stride=s.stage1_eval_stride, progress=False,
                                    anchors=anchors)
    if "const-vel" in predictions:   # the rotation-weighted score on the paper's Table 3 predictor
        balanced, regions_b = adaptive_study(dataset, {"const-vel": predictions["const-vel"]}, models, backbone=bb,
                                             splits=s.splits, ks=s.horizons, alpha=s.alpha,
                                             stage1_stride=s.stage1_eval_stride, progress=False, anchors=anchors,
                                             scores=("balanced",))
    else:
        balanced, regions_b = table.iloc[:0], regions.iloc[:0]
    seconds["regions"] = time.perf_counter() - t0
    log(f"  adaptive regions: {len(table) + len(balanced)} evaluations, "
        f"{len(regions) + len(regions_b)} region rows in {seconds['regions']:.0f} s")

    # group-bys over the regions just computed (const-vel, the paper's Table 3 predictor)
    transfer = transfer_table(regions) if "const-vel" in predictions else pd.DataFrame()
    t0 = time.perf_counter()
    sigma_ranks = sigma_rank_table(regions)
    seconds["sigma_ranks"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    learning = (learning_curve(dataset, anchors, s.source, s.splits, "const-vel", min(s.horizons))
                if "const-vel" in predictions else pd.DataFrame())
    seconds["learning_curve"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    halves, shift = second_half_table(regions), shift_table(regions, s.alpha)
    headline = (headline_table(regions, sigma_ranks, alpha=s.alpha, seed=0) if "const-vel" in predictions
                else pd.DataFrame())
    seconds["halves"] = time.perf_counter() - t0

    files = ADAPTIVE_FILES
    write_parquet([regions, regions_b], results / files["regions"])
    for name, frame in (("table", table), ("balanced", balanced), ("quality", quality), ("probe", probe),
                        ("transfer", transfer),
                        ("training", training.training_table(rows)), ("history", training.training_history(rows)),
                        ("sigma_ranks", sigma_ranks), ("learning", learning), ("halves", halves),
                        ("shift", shift), ("headline", headline)):
        write_csv(frame, results / files[name])
    from egocp.study.labels import predictor_label

    label, unit_mm, unit = data_description(meta, root)
    backends = {n: sorted({p.backend for p in preds.values()}) for n, preds in predictions.items()}
    record = {"settings": s.to_json(),
              "data": {"root": str(root), "synthetic": meta is not None, "label": label, "unit_mm": unit_mm,
                       "unit": unit, "frames_of": {p: int(dataset[p].n_frames) for p in wanted}},
              "backends": {n: ", ".join(b) for n, b in backends.items()},
              "labels": {n: predictor_label(n, set(b)) for n, b in backends.items()},
              "skipped": dict(skipped or {}), "backbone": bb.name, "backbone_note": backbone_note,
              "no_weights": dict(no_weights), "pooled": pooled, "training": facts,
              "small_cnn": _cnn_facts(fitted),
              "sigma_from": {name: getattr(m, "predictor", "const-vel") for name, m in models.items()},
              "seconds": seconds, "anchors_digest": _digest(results / "anchors.parquet"), **(extra or {})}
    atomic_write_text(results / RECORD, json.dumps(record, indent=1, default=str))
    return record


def _cnn_facts(fitted: dict) -> dict | None:
    """The small CNN's training facts for the record (None where it did not run)."""
    cnn = next((b for _, b in fitted.values() if getattr(b, "name", "") == "small-cnn"), None)
    if cnn is None:
        return None
    h = cnn.history
    return {"identity": cnn.identity(), "rows": h.get("n_rows"), "train_rows": h.get("n_train"),
            "val_rows": h.get("n_val"), "epochs": len(h.get("val_loss", [])), "best_epoch": h.get("best_epoch"),
            "best_val_loss": min(h["val_loss"]) if h.get("val_loss") else None}


def stale_reason(results: Path, settings: AdaptiveSettings | None = None) -> str | None:
    """Why the adaptive stage stored under ``results`` cannot be reused, or ``None`` where it can.

    It cannot where a file is missing, where ``settings`` (when given) differ from those it was
    made with, or where the per-anchor table's provenance changed since.
    """
    results = Path(results)
    try:
        record = json.loads((results / RECORD).read_text())
    except (OSError, ValueError) as err:
        return f"{results / RECORD} unreadable ({err.__class__.__name__})"
    if settings is not None:
        want = json.loads(json.dumps(settings.to_json()))
        have = record.get("settings") or {}
        changed = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
        if changed:
            return f"settings changed: {', '.join(changed)}"
    if record.get("anchors_digest") != _digest(results / "anchors.parquet"):
        return "the per-anchor table changed since"
    missing = [f for f in ADAPTIVE_FILES.values() if not (results / f).is_file()]
    if missing:
        return f"missing {', '.join(missing)}"
    return None


def load_adaptive(results: Path, settings: AdaptiveSettings | None = None) -> AdaptiveResults | None:
    """The stored adaptive stage, or ``None`` where :func:`stale_reason` finds a reason not to
    reuse it (a file missing, other ``settings``, a changed per-anchor table)."""
    results = Path(results)
    if stale_reason(results, settings) is not None:
        return None
    record = json.loads((results / RECORD).read_text())
    frames = {name: (pd.read_parquet(results / f) if f.endswith(".parquet") else _read_csv(results / f))
              for name, f in ADAPTIVE_FILES.items()}
    return AdaptiveResults(record=record, anchors=pd.read_parquet(results / "anchors.parquet"), **frames)


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:   # a table with no rows (no const-vel: no transfer checks)
        return pd.DataFrame()
