"""What every study notebook does before its own section: parameters, data and predictions.

The notebooks hold narrative, parameters and plots; the plumbing they share lives here so that
each section reads as the science it reports:

* :func:`setup` is a notebook's setup cell in one call (profile, folders, figure saving);
* :func:`reported_numbers` finds the paper's numbers for the comparison sections;
* :func:`as_list` turns papermill's ``-p`` strings (``"P01,P07"``) into lists;
* :func:`notebook_resolver` makes relative paths relative to ``notebooks/``;
* :func:`load_study_data` loads the synthetic set (generating what is missing with
  :func:`ensure_synthetic`, as ``egocp reproduce`` does) or an EPIC-Fields root;
* :func:`run_predictors` runs every requested predictor through the prediction cache,
  skipping (and reporting) one that cannot be built;
* :func:`study_anchors` reads the per-anchor table that ``egocp reproduce`` stored, where it
  describes the same predictions, or computes it;
* :func:`prediction_overview` summarises what ran: backends, anchors, fallback rates (in
  all and by cause).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["setup", "NotebookSetup", "reported_numbers", "as_list", "apply_profile", "notebook_resolver", "ensure_synthetic", "load_study_data",
           "run_predictors", "prediction_overview", "predictor_labels", "study_anchors", "study_inputs", "StudyPage", "open_study",
           "open_adaptive"]


def as_list(value, cast=str):
    """``None`` stays ``None``; ``"P01,P07"`` and ``["P01", "P07"]`` become ``["P01", "P07"]``.

    Parameters
    ----------
    value : None, str, int or iterable
    cast : callable
        Applied to every element (``int`` for horizons).
    """
    if value is None:
        return None
    if isinstance(value, (str, int)):
        value = [v for v in str(value).split(",") if v.strip()]
    return [cast(v.strip()) if isinstance(v, str) else cast(v) for v in value]


def apply_profile(profile: str, frames=None, predictors=None, predictor_configs=None, synthetic_root=None):
    """Fill the parameters left as ``None`` from a run profile (:mod:`egocp.study.run.profiles`).

    A notebook run by hand with the profile of the last ``egocp reproduce`` then finds that
    run's data (``../data/synthetic/<profile>``) and its cached predictions.

    Returns
    -------
    tuple
        ``(profile, frames, predictors, predictor_configs, synthetic_root)``: the
        :class:`~egocp.study.run.profiles.Profile` and the filled values (``frames`` an int).
    """
    from egocp.study.run.profiles import get_profile

    prof = get_profile(profile)
    return (prof, int(frames) if frames is not None else prof.frames,
            list(predictors) if predictors is not None else prof.predictors,
            predictor_configs if predictor_configs is not None else prof.predictor_configs,
            synthetic_root if synthetic_root is not None else f"../data/synthetic/{prof.name}")


@dataclass
class NotebookSetup:
    """What a study notebook's setup cell makes: the run profile's values and the folders.

    Attributes
    ----------
    profile : Profile
    frames, predictors, predictor_configs, synthetic_root, horizons
        The parameters, those left as ``None`` filled from the profile (:func:`apply_profile`).
    resolve : callable
        Paths relative to ``notebooks/`` made absolute (:func:`notebook_resolver`).
    cache, results, tables, figures : Path or None
        The prediction cache and the output folders (created; ``None`` where not given).
    written : list of Path
        Every file the notebook writes (:meth:`show` appends its figures).
    figure_formats : tuple of str
        The formats :meth:`show` writes (PNG for the pages, PDF for the paper).
    """

    profile: object
    frames: int
    predictors: list
    predictor_configs: dict
    synthetic_root: str
    horizons: list
    resolve: object
    cache: Path | None
    results: Path | None
    tables: Path | None
    figures: Path | None
    written: list = field(default_factory=list)
    figure_formats: tuple = ("png", "pdf")

    def show(self, fig, name: str) -> None:
        """Show a figure and write it as ``figures/<name>.<format>`` for each of
        :attr:`figure_formats` (where figures is set)."""
        import matplotlib.pyplot as plt

        from egocp.study.report.writers import save_figure

        if self.figures is not None:
            self.written.extend(save_figure(fig, self.figures / name, formats=self.figure_formats))
        plt.show()


def setup(notebook_name: str, profile: str = "default", frames=None, predictors=None, predictor_configs=None,
          synthetic_root=None, horizons=None, cache_dir=None, results_dir=None, tables_dir=None,
          figures_dir=None) -> NotebookSetup:
    """The setup of a study notebook in one call: profile, parameters, folders, figure saving.

    Parameters
    ----------
    notebook_name : str
        The notebook's file name (``"01_gap.ipynb"``): relative paths are taken from its folder.
    profile, frames, predictors, predictor_configs, synthetic_root
        As :func:`apply_profile` (``predictors`` may be papermill's ``"a,b"`` string).
    horizons : str, int or list, optional
        Horizons in frames; default the profile's.
    cache_dir, results_dir, tables_dir, figures_dir : str, optional
        Relative to ``notebooks/``; the output folders are created.

    Returns
    -------
    NotebookSetup
    """
    resolve = notebook_resolver(notebook_name)
    prof, frames, predictors, predictor_configs, synthetic_root = apply_profile(
        profile, frames, as_list(predictors), predictor_configs, synthetic_root)
    folders = {name: resolve(value) if value else None
               for name, value in (("results", results_dir), ("tables", tables_dir), ("figures", figures_dir))}
    for folder in folders.values():
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
    return NotebookSetup(prof, frames, predictors, predictor_configs, synthetic_root,
                         as_list(horizons, int) if horizons is not None else list(prof.horizons), resolve,
                         resolve(cache_dir) if cache_dir else None, **folders)


def reported_numbers(reported_csv, resolve):
    """The paper's numbers (``paper_reported.csv``) for a notebook's comparison section.

    Parameters
    ----------
    reported_csv : str or None
        The file given as a parameter; ``None``: ``../data/paper_reported.csv`` or the shared copy.
    resolve : callable
        :func:`notebook_resolver` of the notebook.

    Returns
    -------
    table : pandas.DataFrame or None
        ``None`` (and a printed note naming where it looked) when no file is found.
    path : Path or None
    """
    candidates = ([resolve(reported_csv)] if reported_csv else
                  [resolve("../data/paper_reported.csv"), resolve("../../shared/reference/paper_reported.csv")])
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        print("no paper_reported.csv found (looked at: " + ", ".join(map(str, candidates)) + "): comparison skipped")
        return None, None
    return pd.read_csv(path), path


def notebook_resolver(notebook_name: str):
    """A function mapping a path to an absolute one, relative paths taken from ``notebooks/``.

    papermill runs with ``cwd = notebooks/``; run from the repository root instead, the
    ``notebooks`` folder below the working directory is used.
    """
    base = Path.cwd()
    if not (base / notebook_name).exists() and (base / "notebooks").is_dir():
        base = base / "notebooks"

    def resolve(path) -> Path:
        path = Path(path).expanduser()
        return path if path.is_absolute() else (base / path).resolve()

    return resolve


def ensure_synthetic(root, participants, frames_of, seed: int = 0, log=print, progress: bool = False) -> Path:
    """The synthetic set under ``root`` with every participant asked for, generating what is missing.

    A set written by an older generator (another world) is removed first; one of another seed
    is refused (:func:`egocp.data.synthetic.check_existing_set`).

    Parameters
    ----------
    root : Path
    participants : iterable of str
    frames_of : callable
        Frames of a participant (:meth:`egocp.study.run.profiles.Profile.frames_of`), or an int for all.
    seed : int
    log : callable
        Where the messages go (``print`` in a notebook, the progress log in ``egocp reproduce``).
    progress : bool
        The generator's progress bar.

    Returns
    -------
    Path
        ``root``.
    """
    from egocp.data import make_synthetic
    from egocp.data.synthetic import check_existing_set, remove_stale_set

    root = Path(root)
    if not callable(frames_of):
        frames_of = (lambda n: (lambda pid: int(n)))(frames_of)
    if remove_stale_set(root):
        log(f"removed the synthetic set of an older generator under {root} (another world)")
    existing = check_existing_set(root, seed)
    have = set(existing["participants"]) if existing else set()
    by_length: dict = {}
    for pid in participants:
        if pid not in have:
            by_length.setdefault(frames_of(pid), []).append(pid)
    for frames, pids in by_length.items():
        log(f"generating synthetic participants {', '.join(pids)} ({frames} frames each, seed {seed}) under {root}")
        make_synthetic(root, participants=pids, frames=frames, seed=seed, render=False, progress=progress)
    return root


def load_study_data(data: str, synthetic_root, wanted, frames: int, seed: int = 0, profile=None):
    """The study's dataset.

    Parameters
    ----------
    data : str or Path
        ``"synthetic"`` or the path of an EPIC-Fields root (absolute).
    synthetic_root : Path
        Where the synthetic set lives; participants that are missing are generated (poses
        only, frames rendered on demand).
    wanted : list of str or None
        Participants to load (``None``: the study's twelve).
    frames : int
        Frames per participant when generating.
    seed : int
        Generator seed.
    profile : Profile, optional
        The run profile ``frames`` came from: its per-participant lengths
        (:meth:`~egocp.study.run.profiles.Profile.frames_of`) apply where ``frames`` is its default, so
        that a notebook makes the same set as ``egocp reproduce``.

    Returns
    -------
    root : Path
    dataset : dict of str to Participant
    meta : dict or None
        The synthetic metadata (``None`` for EPIC-Fields data without it).
    """
    from egocp.data import load_epic_fields
    from egocp.study import dataset as summary
    from egocp.data.synthetic import METADATA_NAME, read_metadata
    from egocp.study.run.site import PAPER_PARTICIPANTS

    if data != "synthetic":
        root = Path(data)
        # a synthetic set given by its path is still synthetic (units, metadata)
        meta = read_metadata(root) if (root / METADATA_NAME).is_file() else None
        return root, load_epic_fields(root, participants=wanted, progress=False), meta
    frames_of = profile.frames_of if profile is not None and int(frames) == profile.frames else (lambda pid: int(frames))
    root = ensure_synthetic(synthetic_root, wanted or PAPER_PARTICIPANTS, frames_of, seed)
    meta = read_metadata(root)
    lengths = summary.synthetic_lengths(meta)
    per_participant = {pid: sum(lengths[v] for v in info["videos"]) for pid, info in meta["participants"].items()}
    # the generator splits the frames over 3-5 videos, so totals differ from `frames` by a few percent
    off = sorted(pid for pid, n in per_participant.items()
                 if (wanted is None or pid in wanted) and abs(n - frames_of(pid)) > 0.1 * frames_of(pid))
    if off:
        print(f"note: the existing set at {root} has {sorted(set(per_participant[p] for p in off))} frames per "
              f"participant for {off}, not {sorted(set(frames_of(p) for p in off))}; it is used as it is "
              f"(choose another synthetic_root or delete it to regenerate)")
    return root, load_epic_fields(root, participants=wanted, progress=False), meta


_BAR = re.compile(r"\d+%\|")   # a tqdm progress-bar line


@contextlib.contextmanager
def _without_progress_bars():
    """Swallow tqdm bars of this process and of worker processes it starts meanwhile.

    ``predict_dataset(progress=False)`` silences its own bar, but pool workers rebuild the
    predictor and may draw per-video bars (MonoDepth2). ``sys.stderr`` and file descriptor 2,
    which child processes inherit, are redirected; any line that is not a bar is replayed.
    """
    buf = io.StringIO()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stderr(buf):
                yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = buf.getvalue() + tmp.read().decode(errors="replace")
            rest = [ln for ln in text.replace("\r", "\n").splitlines() if ln.strip() and not _BAR.search(ln)]
            if rest:
                print("\n".join(rest), file=sys.stderr)


def run_predictors(dataset: dict, predictors, predictor_configs: dict | None, horizons, cache_dir=None,
                   workers: int | None = None) -> tuple[dict, dict]:
    """Every predictor over every video and horizon, through the prediction cache.

    Parameters
    ----------
    dataset : dict of str to Participant
    predictors : list of str
    predictor_configs : dict of str to dict, optional
        Keyword arguments per predictor.
    horizons : list of int
    cache_dir : Path, optional
    workers : int, optional
        Local processes for what is not cached.

    Returns
    -------
    predictions : dict of str to dict
        ``{name: {(video id, k): Prediction}}`` for the predictors that ran.
    failed : dict of str to str
        ``{name: reason}`` for a predictor that could not be built (weights, packages): it is
        skipped and reported, never replaced by another.
    """
    from egocp.predictors import predict_dataset

    predictions, failed = {}, {}
    for name in predictors:
        config = dict((predictor_configs or {}).get(name, {}))
        try:
            with _without_progress_bars():
                predictions[name] = predict_dataset(dataset, name, horizons, config, cache_dir=cache_dir,
                                                    workers=workers, progress=False)
        except Exception as exc:  # noqa: BLE001 - reported and skipped, as the docstring says
            failed[name] = f"{type(exc).__name__}: {exc}"
            print(f"predictor {name!r} skipped: {failed[name]}")
    if not predictions:
        raise RuntimeError(f"no predictor could run: {failed}")
    return predictions, failed


def predictor_labels(predictions: dict) -> dict:
    """``{name: label}`` for figures and tables, naming a stand-in backend where one ran
    (``"MonoDepth2 (simulated depth)"``; :func:`egocp.study.report.writers.predictor_label`)."""
    from egocp.study.report.writers import predictor_label

    return {name: predictor_label(name, {p.backend for p in preds.values()}) for name, preds in predictions.items()}


def prediction_overview(predictions: dict, horizons, participants=None, by_participant: bool = False) -> pd.DataFrame:
    """What ran: one row per (predictor, k), or per (predictor, participant, k).

    Parameters
    ----------
    predictions : dict of str to dict
        ``{name: {(video id, k): Prediction}}`` (:func:`run_predictors`).
    horizons : list of int
    participants : list of str, optional
        Restrict the counts to those participants' videos.
    by_participant : bool
        One row per participant too (:func:`egocp.predictors.fallback_table`).

    Returns
    -------
    pandas.DataFrame
        ``predictor, backend, [participant,] k, anchors, fallback`` and one column per
        fallback cause (:data:`~egocp.predictors.FALLBACK_CAUSES`); ``fallback`` and the
        causes are fractions of ``anchors`` and the causes add up to ``fallback``.
    """
    from egocp.predictors import FALLBACK_CAUSES, fallback_table

    rates = ["fallback", *FALLBACK_CAUSES]
    ks = [int(k) for k in horizons]
    table = fallback_table(predictions, participants=participants, fractions=False)
    table = table[table.k.isin(ks)]
    if not by_participant:  # every (predictor, k) asked for, with 0 anchors where none
        cells = pd.MultiIndex.from_product([list(predictions), ks], names=["predictor", "k"])
        table = table.groupby(["predictor", "k"])[["anchors", *rates]].sum().reindex(cells, fill_value=0).reset_index()
    backends = {name: ", ".join(sorted({p.backend for p in preds.values()})) for name, preds in predictions.items()}
    table = table.assign(backend=table.predictor.map(backends)).astype({"anchors": np.int64})
    table[rates] = table[rates].astype(float).div(table.anchors.clip(lower=1), axis=0)
    keys = ["predictor", "backend", "participant", "k"] if by_participant else ["predictor", "backend", "k"]
    return table[keys + ["anchors", *rates]].reset_index(drop=True)


def study_anchors(dataset: dict, predictions: dict, horizons, meta: dict | None = None,
                  stored=None) -> tuple[pd.DataFrame, str]:
    """The per-anchor table of a notebook: read from ``egocp reproduce``'s
    ``results/anchors.parquet`` where it describes these predictions, else computed.

    Parameters
    ----------
    dataset : dict of str to Participant
    predictions : dict
        ``{name: {(video id, k): Prediction}}`` (:func:`run_predictors`).
    horizons : list of int
    meta : dict, optional
        The synthetic metadata (activity labels).
    stored : str or Path, optional
        The stored table (:func:`egocp.study.anchors.write_anchor_table`); it is used only where
        every digest matches (:func:`egocp.study.anchors.read_anchor_table`).

    Returns
    -------
    anchors : pandas.DataFrame
        :func:`egocp.study.anchors.anchor_table` of ``dataset``, ``predictions`` and ``horizons``.
    source : str
        ``"read from <path>"`` or ``"computed"`` (with why the stored table was not used).
    """
    from egocp.study.anchors import anchor_table, read_anchor_table

    if stored is not None:
        table = read_anchor_table(stored, dataset, predictions, ks=horizons, meta=meta)
        if table is not None:
            return table, f"read from {stored}"
        why = "absent" if not Path(stored).is_file() else "computed from other predictions"
        return anchor_table(dataset, predictions, ks=horizons, meta=meta), f"computed ({stored}: {why})"
    return anchor_table(dataset, predictions, ks=horizons, meta=meta), "computed"


def study_inputs(data: str, synthetic_root, participants, frames: int, seed: int, profile, predictors,
                 predictor_configs, horizons, cache, results, workers=None) -> dict:
    """The data and prediction stages for a notebook that must rebuild a stored result: the
    data (:func:`load_study_data`), the predictions through the cache (:func:`run_predictors`)
    and their per-anchor table, which is written to ``results/anchors.parquet`` where it was
    computed here, so the spine on disk describes what the rebuilt results came from.

    Returns
    -------
    dict
        ``dataset, predictions, anchors, cache, root, meta, skipped``: the keyword arguments
        of :func:`egocp.study.run.adaptive.build_adaptive` (``skipped``: the predictors that
        could not run, with why).
    """
    from egocp.study.anchors import write_anchor_table

    root, dataset, meta = load_study_data(data, synthetic_root, participants, frames, seed, profile=profile)
    predictions, failed = run_predictors(dataset, predictors, predictor_configs, horizons, cache, workers)
    stored = None if results is None else Path(results) / "anchors.parquet"
    anchors, source = study_anchors(dataset, predictions, horizons, meta, stored=stored)
    if stored is not None and not source.startswith("read"):
        write_anchor_table(anchors, stored, predictions)
    return {"dataset": dataset, "predictions": predictions, "anchors": anchors, "cache": cache, "root": root,
            "meta": meta, "skipped": failed}


@dataclass
class StudyPage:
    """What a study page reads: the stored spine and the facts every caption needs.

    Attributes
    ----------
    setup : NotebookSetup
        Profile, folders and figure saving (its ``show``, ``written``, ``resolve``, ``results``,
        ``tables``, ``figures``, ``horizons`` are also attributes of the page).
    anchors : pandas.DataFrame
        The per-anchor table (``results/anchors.parquet``) of the page's participants,
        predictors and horizons.
    anchors_source : str
        ``"read from <path>"``, or ``"computed (...)"`` where the stored table did not hold
        what the page asked for (then it was rebuilt and stored).
    root : str
        Where the data lives.
    meta : dict or None
        The synthetic set's metadata (None for EPIC-Fields data).
    participants, predictors : list of str
        Those the table holds, in its order.
    labels, backends : dict of str to str
        Per predictor: its label for figures (naming a stand-in backend) and its backends.
    skipped : dict of str to str
        Predictors asked for that did not run, with why.
    """

    setup: NotebookSetup
    anchors: pd.DataFrame
    anchors_source: str
    root: str
    meta: dict | None
    participants: list
    predictors: list
    labels: dict
    backends: dict
    skipped: dict

    def __getattr__(self, name):
        if name in ("show", "written", "resolve", "results", "tables", "figures", "horizons", "cache", "profile"):
            return getattr(self.setup, name)
        raise AttributeError(name)

    @property
    def synthetic(self) -> bool:
        return self.meta is not None

    @property
    def unit_mm(self) -> float | None:
        """Millimetres per scene unit on the synthetic set (1 before generator 2.0); None on
        EPIC-Fields, whose COLMAP units have no scale."""
        return float(self.meta.get("score_unit_mm", 1.0)) if self.synthetic else None

    @property
    def score_unit(self) -> str:
        """The unit of scores, centres and radii, as the captions name it."""
        return f"scene units of {self.unit_mm:g} mm" if self.synthetic else "COLMAP units"

    @property
    def length(self) -> tuple:
        """``(scale, unit)``: scene units times ``scale`` are ``unit`` (metres on the synthetic set)."""
        return (self.unit_mm * 1e-3, "m") if self.synthetic else (1.0, "COLMAP units")

    @property
    def data_label(self) -> str:
        return ("the synthetic egocentric kitchens (not EPIC-Fields)" if self.synthetic
                else f"EPIC-Fields data from {self.root}")

    def describe(self) -> str:
        """Two lines: the data and the unit, then where the per-anchor table came from."""
        return (f"{len(self.participants)} participant(s) from {self.root}: {', '.join(self.participants)}; lengths "
                f"and scores in {self.score_unit}" + (" (score_unit_mm in the set's metadata)" if self.synthetic
                                                      else "")
                + f"\nper-anchor table: {len(self.anchors)} rows, {self.anchors_source}")


def _stored_run(results) -> dict:
    import json

    try:
        return json.loads((Path(results) / "run.json").read_text())
    except (OSError, ValueError, TypeError):
        return {}


def _covers(table: pd.DataFrame, participants, predictors, horizons) -> str:
    """Why the stored table cannot serve the page ('' where it can)."""
    have = {c: set(map(str, pd.unique(table[c]))) for c in ("participant", "predictor")}
    missing = {"participants": sorted(set(participants or []) - have["participant"]),
               "predictors": sorted(set(predictors) - have["predictor"]),
               "horizons": sorted(set(map(int, horizons)) - set(map(int, pd.unique(table["k"]))))}
    return "; ".join(f"no {what} {vals}" for what, vals in missing.items() if vals)


def open_study(notebook_name: str, *, data: str = "synthetic", synthetic_root=None, participants=None, frames=None,
               seed: int = 0, profile: str = "default", predictors=None, predictor_configs=None, horizons=None,
               cache_dir=None, results_dir=None, tables_dir=None, figures_dir=None, workers=None,
               figure_formats=None) -> StudyPage:
    """A study page's set-up, data facts, units and labels in one call, from the stored spine.

    The per-anchor table ``results/anchors.parquet`` and ``results/run.json`` that ``egocp
    reproduce`` wrote are read; nothing is predicted. Only where they do not hold what the
    page asks for (other participants, predictors, horizons, profile or data, or no run at
    all) are the data and predictions loaded through the cache (:func:`study_inputs`, which
    stores the table it computes).

    Parameters
    ----------
    notebook_name : str
        As :func:`setup`.
    data, synthetic_root, participants, frames, seed, profile, predictors, predictor_configs, horizons
        The page's parameters (``None``: the profile's; ``participants`` None: every one).
    cache_dir, results_dir, tables_dir, figures_dir, workers
        As :func:`setup` (relative to ``notebooks/``) and the prediction processes of a rebuild.
    figure_formats : sequence of str, optional
        The formats the page's figures are written in; default PNG and PDF (a participant
        page, whose figures the paper does not include, needs PNG only).

    Returns
    -------
    StudyPage
    """
    from egocp.data.synthetic import METADATA_NAME, read_metadata
    from egocp.study.report.writers import predictor_label

    S = setup(notebook_name, profile, frames, predictors, predictor_configs, synthetic_root, horizons, cache_dir,
              results_dir, tables_dir, figures_dir)
    if figure_formats is not None:
        S.figure_formats = tuple(figure_formats)
    wanted = as_list(participants)
    root = S.resolve(S.synthetic_root) if data == "synthetic" else S.resolve(data)
    run = _stored_run(S.results) if S.results is not None else {}
    stored = None if S.results is None else S.results / "anchors.parquet"
    skipped = {n: p["error"] for n, p in run.get("predictors", {}).items() if "error" in p and n in S.predictors}
    ran = [p for p in S.predictors if p not in skipped]
    why = ("no results folder" if stored is None else "absent" if not stored.is_file() else
           "no run.json beside it" if not run else
           f"it is profile {run.get('profile')!r}'s" if run.get("profile") != S.profile.name else
           f"it is of the data at {run.get('data', {}).get('root')}"
           if Path(run.get("data", {}).get("root", "")).resolve() != Path(root).resolve() else "")
    table = None
    if not why:
        table = pd.read_parquet(stored)
        why = _covers(table, wanted, ran, S.horizons)
    if why:
        inputs = study_inputs("synthetic" if data == "synthetic" else root, root, wanted, S.frames, seed, S.profile,
                              S.predictors, S.predictor_configs, S.horizons, S.cache, S.results, workers)
        table, skipped, root, meta = inputs["anchors"], inputs["skipped"], inputs["root"], inputs["meta"]
        source = f"computed ({stored}: {why})"
    else:
        meta = read_metadata(root) if (Path(root) / METADATA_NAME).is_file() else None
        source = f"read from {stored}"
    keep = (table["predictor"].isin(ran if not why else S.predictors) & table["k"].isin(list(map(int, S.horizons)))
            & (table["participant"].isin(wanted) if wanted else True))
    table = table[keep].reset_index(drop=True)
    names = [str(p) for p in pd.unique(table["predictor"])]
    backends = {n: sorted(set(g)) for n, g in table.groupby("predictor", sort=False)["backend"]}
    return StudyPage(S, table, source, str(root), meta, [str(p) for p in pd.unique(table["participant"])], names,
                     {n: predictor_label(n, set(b)) for n, b in backends.items()},
                     {n: ", ".join(b) for n, b in backends.items()}, skipped)


def open_adaptive(notebook_name: str, *, data: str = "synthetic", synthetic_root=None, frames=None, seed: int = 0,
                  profile: str = "default", predictors=None, predictor_configs=None, horizons=None, cache_dir=None,
                  results_dir=None, tables_dir=None, figures_dir=None, workers=None, dinov2=None,
                  pooled_sources=None, **settings):
    """Section 03's set-up in one call: the folders and the stored adaptive stage.

    Reads what ``egocp reproduce`` stored (:func:`egocp.study.run.adaptive.load_adaptive`);
    where nothing was stored with these settings, the data and the cached predictions are
    loaded once (:func:`study_inputs`) and the stage is computed and stored by the same
    function ``egocp reproduce`` uses (:func:`egocp.study.run.adaptive.build_adaptive`).

    Parameters
    ----------
    notebook_name, data, synthetic_root, frames, seed, profile, predictors, predictor_configs, horizons
        As :func:`open_study`.
    cache_dir, results_dir, tables_dir, figures_dir, workers
        As :func:`open_study`.
    dinov2 : str, optional
        A local DINOv2 folder (relative to ``notebooks/``).
    pooled_sources : str or list of str, optional
        Papermill's ``"P02,P03"`` or a list.
    **settings
        The other fields of :class:`~egocp.study.run.adaptive.AdaptiveSettings` (``alpha``,
        ``backbone``, ``stage1_stride``, ``stage1_eval_stride``, ``train_batch_size``,
        ``source``, ``own_sigma``).

    Returns
    -------
    setup : NotebookSetup
    results : egocp.study.run.adaptive.AdaptiveResults
    """
    from egocp.study.run.adaptive import AdaptiveSettings, adaptive_results
    from egocp.study.run.site import PAPER_PARTICIPANTS

    S = setup(notebook_name, profile, frames, predictors, predictor_configs, synthetic_root, horizons, cache_dir,
              results_dir, tables_dir, figures_dir)
    chosen = AdaptiveSettings(horizons=S.horizons, dinov2=str(S.resolve(dinov2)) if dinov2 else None,
                              pooled_sources=as_list(pooled_sources), **settings)

    def rebuild():
        wanted = chosen.participants()
        pooled = [p for p in (chosen.pooled_sources or PAPER_PARTICIPANTS) if p not in wanted]
        return study_inputs("synthetic" if data == "synthetic" else S.resolve(data), S.resolve(S.synthetic_root),
                            wanted + pooled, S.frames, seed, S.profile, S.predictors, S.predictor_configs, S.horizons,
                            S.cache, S.results, workers)

    return S, adaptive_results(S.results, chosen, rebuild=rebuild)
