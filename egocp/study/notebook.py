"""What every study notebook does before its own section: parameters, and the stages it reads.

The notebooks hold narrative, parameters and plots; they display what the study's stages
stored and write nothing but their own executed copy. The plumbing they share lives here:

* :func:`setup` is a notebook's setup cell in one call (profile, folders);
* :func:`open_study` and :func:`open_adaptive` ask the study's graph
  (:func:`egocp.study.run.graph.ensure`) for the stages a page reads, which runs a stage only
  where its stored outputs are not current for the page's parameters (with the same stage
  functions, cache and rules as ``egocp reproduce``), and return what the page shows;
* :func:`reported_numbers` reads the paper's numbers for the comparison sections;
* :func:`as_list` turns papermill's ``-p`` strings (``"P01,P07"``) into lists;
* :func:`notebook_resolver` makes relative paths relative to ``notebooks/``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

__all__ = ["setup", "NotebookSetup", "reported_numbers", "as_list", "apply_profile", "notebook_resolver",
           "notebook_run", "StudyPage", "open_study", "open_adaptive"]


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
    results : Path
        The results folder the stages wrote (``results_dir``).
    """

    profile: object
    frames: int
    predictors: list
    predictor_configs: dict
    synthetic_root: str
    horizons: list
    resolve: object
    results: Path

    @staticmethod
    def show(fig, name: str | None = None) -> None:
        """Show a figure inline (the figures stage writes the paper's; a notebook writes none)."""
        import matplotlib.pyplot as plt

        plt.show()


def setup(notebook_name: str, profile: str = "default", frames=None, predictors=None, predictor_configs=None,
          synthetic_root=None, horizons=None, results_dir="../results") -> NotebookSetup:
    """The setup of a study notebook in one call: profile, parameters, folders.

    Parameters
    ----------
    notebook_name : str
        The notebook's file name (``"01_gap.ipynb"``): relative paths are taken from its folder.
    profile, frames, predictors, predictor_configs, synthetic_root
        As :func:`apply_profile` (``predictors`` may be papermill's ``"a,b"`` string).
    horizons : str, int or list, optional
        Horizons in frames; default the profile's.
    results_dir : str
        Relative to ``notebooks/``: where the stages stored their results.

    Returns
    -------
    NotebookSetup
    """
    resolve = notebook_resolver(notebook_name)
    prof, frames, predictors, predictor_configs, synthetic_root = apply_profile(
        profile, frames, as_list(predictors), predictor_configs, synthetic_root)
    return NotebookSetup(prof, frames, predictors, predictor_configs, synthetic_root,
                         as_list(horizons, int) if horizons is not None else list(prof.horizons), resolve,
                         resolve(results_dir))


def reported_numbers(reported_csv, resolve):
    """The paper's numbers (``paper_reported.csv``) for a notebook's comparison section.

    Parameters
    ----------
    reported_csv : str or None
        The file given as a parameter; ``None``: the project's ``data/paper_reported.csv``.
    resolve : callable
        :func:`notebook_resolver` of the notebook.

    Returns
    -------
    table : pandas.DataFrame or None
        ``None`` (and a printed note naming where it looked) when no file is found.
    path : Path or None
    """
    path = resolve(reported_csv) if reported_csv else resolve("../data/paper_reported.csv")
    if not path.is_file():
        print(f"no paper_reported.csv found (looked at {path}): comparison skipped")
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


def notebook_run(S: NotebookSetup, *, data: str = "synthetic", synthetic_root=None, seed: int = 0, alpha: float = 0.1,
                 workers=None, backbone: str = "auto", dinov2=None, real_data=None, overrides=None):
    """The study run a notebook's parameters describe (:class:`egocp.study.run.graph.StudyRun`):
    the same options, profile and folders ``egocp reproduce`` used when it passed them, with the
    stored run record (so that :func:`egocp.study.run.graph.ensure` finds its stages current).

    The profile's frames, predictors and horizons are replaced where the page asks for others
    (their stages are then not current and run again into the same results folder). Options the
    page leaves open (``backbone="auto"``, no ``dinov2`` or ``real_data``) are the stored run's
    (``run.json``'s ``options``), so that its stages' keys match. The
    synthetic set is ``synthetic_root`` where given, else ``data/synthetic/<profile>`` beside the
    results folder (where ``egocp reproduce`` makes it).
    """
    from egocp.study.run.options import ReproduceOptions
    from egocp.study.run.record import RunRecord
    from egocp.study.run.reproduce import study_run

    prof = S.profile
    chosen = dataclasses.replace(prof, frames=int(S.frames), horizons=tuple(int(k) for k in S.horizons),
                                 predictor_configs={n: dict((S.predictor_configs or {}).get(n, {}))
                                                    for n in S.predictors})
    if chosen.frames != prof.frames:   # one length for every participant, as the page asks
        chosen = dataclasses.replace(chosen, frames_overrides={})
    if (chosen.frames, chosen.horizons, chosen.predictor_configs) == (prof.frames, prof.horizons,
                                                                      prof.predictor_configs):
        chosen = prof
    # the stored run's options where the page leaves them open (the backbone it chose, the real data)
    try:
        stored = json.loads((S.results / "run.json").read_text())
    except (OSError, ValueError):
        stored = {}
    stored = stored if isinstance(stored, dict) else {}
    before = stored.get("options") if stored.get("profile") == prof.name else None
    before = before if isinstance(before, dict) else {}
    options = ReproduceOptions(
        data="synthetic" if data == "synthetic" else str(S.resolve(data)), profile=prof.name, workers=workers,
        alpha=alpha, seed=seed,
        backbone=backbone if backbone != "auto" else before.get("backbone", "auto"),
        dinov2=str(S.resolve(dinov2)) if dinov2 else before.get("dinov2"),
        real_data=str(S.resolve(real_data)) if real_data else before.get("real_data"),
        resplits=before.get("resplits", 1000), install_weights=before.get("install_weights", True),
        output=str(S.results.parent), project=str(S.resolve(".."))).checked(connect=False)
    continued = RunRecord.from_json(stored) if "graph" in stored and stored.get("profile") == prof.name else None
    run = study_run(options, profile=chosen, log=print, record=continued)
    run.progress = False
    if data == "synthetic" and synthetic_root is not None:
        run.overrides["synthetic_root"] = str(S.resolve(synthetic_root))
    run.overrides.update(overrides or {})
    return run


@dataclass
class StudyPage:
    """What a study page reads: the stored spine and the facts every caption needs.

    Attributes
    ----------
    setup : NotebookSetup
        Profile and folders (its ``show``, ``resolve``, ``results``, ``horizons``, ``profile`` are
        also attributes of the page).
    run : egocp.study.run.graph.StudyRun
        The study run of the page's parameters (what :meth:`dataset` reads through).
    facts : egocp.study.facts.StudyFacts
        The per-anchor table of the page's participants, predictors and horizons, and the
        units, labels and backends of the data (also attributes of the page: ``anchors``,
        ``root``, ``meta``, ``participants``, ``predictors``, ``labels``, ``backends``,
        ``skipped``, ``synthetic``, ``unit_mm``, ``score_unit``, ``length``, ``data_label``).
    ran : list of str
        The stages that were not current and ran for this page (empty: everything was read).
    wanted : list of str or None
        The participants asked for (None: all).
    """

    setup: NotebookSetup
    run: object
    facts: object
    ran: list
    wanted: list | None = None

    def __getattr__(self, name):
        if name in ("show", "resolve", "results", "horizons", "profile"):
            return getattr(self.setup, name)
        if name in ("anchors", "root", "meta", "participants", "predictors", "labels", "backends", "skipped",
                    "synthetic", "unit_mm", "score_unit", "length", "data_label"):
            return getattr(self.facts, name)
        raise AttributeError(name)

    @property
    def dataset(self) -> dict:
        """The participants' videos and poses (read by the data stage; the synthetic set is
        made only where it is missing), those asked for."""
        data = self.run.need("dataset")
        return {p: v for p, v in data.items() if not self.wanted or p in self.wanted}

    def table(self, name: str) -> pd.DataFrame:
        """A stored result table of ``results/`` (``"gap.csv"``), kept to the page's
        participants where it has a ``participant`` column."""
        frame = pd.read_csv(self.results / name)
        if "note" in frame.columns:   # empty notes read back as NaN: text, as the stage wrote them
            frame["note"] = frame["note"].astype(object).where(frame["note"].notna(), "").astype(str)
        if self.wanted and "participant" in frame.columns:
            frame = frame[frame["participant"].isin(self.wanted)].reset_index(drop=True)
        return frame

    @property
    def anchors_source(self) -> str:
        return (f"read from {self.run.layout.anchors}" if not self.ran
                else f"computed now ({', '.join(self.ran)} not current) and stored in {self.run.layout.anchors}")

    def describe(self) -> str:
        """Two lines: the data and the unit, then where the per-anchor table came from."""
        return (f"{len(self.participants)} participant(s) from {self.root}: {', '.join(self.participants)}; lengths "
                f"and scores in {self.score_unit}" + (" (score_unit_mm in the set's metadata)" if self.synthetic
                                                      else "")
                + f"\nper-anchor table: {len(self.anchors)} rows, {self.anchors_source}")


def open_study(notebook_name: str, *, needs=("predictions",), data: str = "synthetic", synthetic_root=None,
               participants=None, frames=None, seed: int = 0, profile: str = "default", predictors=None,
               predictor_configs=None, horizons=None, results_dir="../results", workers=None, alpha: float = 0.1,
               real_data=None) -> StudyPage:
    """A study page's set-up, the stages it reads, data facts, units and labels in one call.

    The stages ``needs`` are asked for (:func:`egocp.study.run.graph.ensure`): where
    ``egocp reproduce`` stored them for these parameters they are read and nothing is written;
    where not, they run (a predictor whose weights or packages are absent is skipped with its
    reason; one that fails while it runs raises :class:`~egocp.study.run.graph.StageFailure`
    naming it).

    Parameters
    ----------
    notebook_name : str
        As :func:`setup`.
    needs : sequence of str
        The stages the page reads (``"predictions"``, ``"table1"``, ``"table2"``).
    data, synthetic_root, participants, frames, seed, profile, predictors, predictor_configs, horizons
        The page's parameters (``None``: the profile's; ``participants`` None: every one).
    results_dir, workers, alpha, real_data
        The results folder (relative to ``notebooks/``), the prediction processes of a stage
        that must run, the miscoverage level and the real-data folder.

    Returns
    -------
    StudyPage
    """
    from egocp.study.run.graph import ensure
    from egocp.study.run.stages.tables import run_facts

    S = setup(notebook_name, profile, frames, predictors, predictor_configs, synthetic_root, horizons, results_dir)
    run = notebook_run(S, data=data, synthetic_root=synthetic_root, seed=seed, alpha=alpha, workers=workers,
                       real_data=real_data)
    ran = ensure(run, list(needs))
    wanted = as_list(participants)
    return StudyPage(S, run, run_facts(run, participants=wanted), ran, wanted)


def open_adaptive(notebook_name: str, *, data: str = "synthetic", synthetic_root=None, frames=None, seed: int = 0,
                  profile: str = "default", predictors=None, predictor_configs=None, horizons=None,
                  results_dir="../results", workers=None, dinov2=None, pooled_sources=None, backbone: str = "auto",
                  **settings):
    """Section 03's set-up in one call: the folders and the stored adaptive stage with Table 3.

    Asks the graph for the ``table3`` stage (and so the adaptive stage before it); where they
    were stored with these settings they are read (:func:`egocp.study.run.adaptive.load_adaptive`),
    else they run as in ``egocp reproduce``.

    Parameters
    ----------
    notebook_name, data, synthetic_root, frames, seed, profile, predictors, predictor_configs, horizons
        As :func:`open_study`.
    results_dir, workers
        As :func:`open_study`.
    dinov2 : str, optional
        A local DINOv2 folder (relative to ``notebooks/``).
    backbone : str
        The Stage-1 backbone choice (``"auto"``: as the run's models stage resolved it).
    pooled_sources : str or list of str, optional
        Papermill's ``"P02,P03"`` or a list.
    **settings
        The other fields of :class:`~egocp.study.run.adaptive.AdaptiveSettings` (``alpha``,
        ``stage1_stride``, ``stage1_eval_stride``, ``train_batch_size``, ``source``,
        ``own_sigma``); where they equal the run's, the run's stored stage is the page's.

    Returns
    -------
    setup : NotebookSetup
    results : egocp.study.run.adaptive.AdaptiveResults
    """
    from egocp.study.run.graph import ensure
    from egocp.study.run.stages.adaptive import adaptive_settings
    from egocp.study.run.stages.tables import stored_adaptive

    S = setup(notebook_name, profile, frames, predictors, predictor_configs, synthetic_root, horizons, results_dir)
    run = notebook_run(S, data=data, synthetic_root=synthetic_root, seed=seed, alpha=settings.get("alpha", 0.1),
                       workers=workers, backbone=backbone, dinov2=dinov2)
    base = adaptive_settings(run)
    fields = {**settings, "pooled_sources": as_list(pooled_sources)}
    if backbone != "auto":
        fields["backbone"] = backbone
    chosen = dataclasses.replace(base, **{k: v for k, v in fields.items() if v is not None or k == "pooled_sources"})
    if chosen != base:
        run.overrides["adaptive"] = chosen
    ensure(run, ["table3"])
    return S, stored_adaptive(run)
