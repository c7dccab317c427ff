"""The run record, ``results/run.json``: what a run of the study did, written at every stage boundary.

Its layout (read by the index page, the paper's numbers and the tests):

====================  =========================================================================
key                   what
====================  =========================================================================
``profile``           the run profile's name, and ``profile_budget`` its description
``started``           local time the run started (``finished`` where it ended)
``alpha``, ``seed``   the miscoverage level and the seed; ``horizons`` the horizons k
``scheduler``         the Dask scheduler of the predictions (None: local processes)
``versions``          the software that produced the numbers
``stages``            seconds per stage of this invocation (one timer, :func:`time.perf_counter`)
``graph``             per stage that finished: ``seconds``, ``finished`` and ``key`` (what its
                      outputs were made from, :func:`egocp.study.run.graph.stage_key`)
``failed``            what failed (a predictor, a notebook), where something did
``options``           the run's checked options (a notebook's page takes those it leaves open)
``wall_seconds``      seconds since the run started; ``runs`` the invocations on the same profile
                      and data whose cached work this one reused, and this one
(stage entries)       ``data``, ``predictors``, ``anchors``, ``world``, ``real_tum``, ``real_ranks``,
                      ``adaptive``, ``backbone``, ``lightglue_weights``, ``skipped_sections``,
                      ``site_config``, ``notebooks``, ``notebooks_wrote``, ``site``, ``paper``: each
                      stage's own facts
``output_folder``     the resolved output folder (a copied or moved folder's paths are rebased)
====================  =========================================================================
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from egocp._io import atomic_write_text

__all__ = ["RunRecord"]

_FIXED = ("profile", "profile_budget", "started", "alpha", "seed", "horizons", "scheduler", "versions")


@dataclass
class RunRecord:
    """What a run did (see the module docstring for the JSON layout).

    Attributes
    ----------
    profile, profile_budget, started : str
    alpha : float
    seed : int
    horizons : list of int
    scheduler : str or None
    versions : dict
    stages : dict of str to float
        Seconds per stage run by this invocation.
    graph : dict of str to dict
        Per finished stage: ``seconds``, ``finished``, ``key``.
    entries : dict
        Each stage's own facts, by their ``run.json`` key.
    failed : list of str
        What failed, where something did.
    finished : str or None
    wall_seconds : float
    """

    profile: str
    profile_budget: str
    started: str
    alpha: float
    seed: int
    horizons: list
    scheduler: str | None
    versions: dict
    stages: dict = field(default_factory=dict)
    graph: dict = field(default_factory=dict)
    entries: dict = field(default_factory=dict)
    failed: list = field(default_factory=list)
    finished: str | None = None
    wall_seconds: float = 0.0
    #: :func:`time.time` at the start (not stored).
    t_start: float = field(default_factory=time.time, repr=False)
    #: Earlier invocations of the same profile and data, read from the stored record.
    earlier: list = field(default_factory=list, repr=False)

    @classmethod
    def from_json(cls, stored: dict) -> "RunRecord":
        """A record read back from ``run.json`` (for a notebook that updates it)."""
        known = {"stages", "graph", "failed", "finished", "wall_seconds", "runs", *_FIXED}
        rec = cls(**{k: stored.get(k) for k in _FIXED})
        rec.stages = dict(stored.get("stages") or {})
        rec.graph = dict(stored.get("graph") or {})
        rec.failed = list(stored.get("failed") or [])
        rec.finished = stored.get("finished")
        rec.wall_seconds = float(stored.get("wall_seconds") or 0.0)
        rec.entries = {k: v for k, v in stored.items() if k not in known}
        rec.earlier = [r for r in _runs(stored) if r.get("started") != rec.started]
        rec.t_start = time.time() - rec.wall_seconds
        return rec

    @property
    def status(self) -> int:
        """The exit status of the run: 1 where something failed, else 0."""
        return 1 if self.failed else 0

    def finish_stage(self, name: str, seconds: float, key: str) -> None:
        """Record that stage ``name`` finished in ``seconds`` with outputs made from ``key``."""
        self.stages[name] = seconds
        self.graph[name] = {"seconds": seconds, "finished": time.strftime("%Y-%m-%d %H:%M:%S"), "key": key}

    def to_json(self) -> dict:
        """The ``run.json`` content."""
        self.wall_seconds = time.time() - self.t_start
        out = {k: getattr(self, k) for k in _FIXED}
        out["stages"] = dict(self.stages)
        out.update(self.entries)
        out["graph"] = dict(self.graph)
        if self.failed:
            out["failed"] = list(self.failed)
        if self.finished:
            out["finished"] = self.finished
        out["wall_seconds"] = self.wall_seconds
        out["runs"] = self.earlier + [{"started": self.started, "wall_seconds": self.wall_seconds,
                                        "stages": dict(self.stages)}]
        return out

    def save(self, path: Path) -> Path:
        """Write the record to ``path`` atomically (a reader never sees half a file)."""
        return atomic_write_text(Path(path), json.dumps(self.to_json(), indent=1, default=str))

    def adopt(self, stored: dict, options: dict) -> None:
        """Continue the stored record ``stored`` (the previous ``run.json``) where it is a run
        with the same ``options`` but for the switches, the workers and the output folder (the
        record lives in that folder, so a folder moved or copied is the same run): its earlier
        invocations (so the index can state the whole cost), the stages it finished (which stay
        current where their keys still match) and their entries. Where both records name their
        ``output_folder`` (the resolved folder, which :func:`~egocp.study.run.reproduce.reproduce_study`
        enters), the paths inside the stored one are rewritten into this one."""
        def same(a):
            drop = ("workers", "notebooks", "site", "paper", "install_weights", "scheduler", "output")
            return {k: v for k, v in (a or {}).items() if k not in drop}

        if not isinstance(stored, dict) or stored.get("profile") != self.profile:
            return
        before = stored.get("options") or {}
        if not isinstance(before, dict) or same(before) != same(options):
            return
        self.earlier = [r for r in _runs(stored) if r.get("started") != self.started]
        graph = stored.get("graph")
        self.graph = {**(graph if isinstance(graph, dict) else {}), **self.graph}
        known = {"stages", "graph", "failed", "finished", "wall_seconds", "runs", *_FIXED}
        carried = {k: v for k, v in stored.items() if k not in known}
        old, new = stored.get("output_folder"), self.entries.get("output_folder")
        if isinstance(old, str) and isinstance(new, str):
            carried = _moved(carried, old, new)
        self.entries = {**carried, **self.entries}


def _moved(value, old: str, new: str):
    """``value`` (a stored entry: dicts, lists, strings) with every path inside the folder
    ``old`` rewritten into ``new``: the entries of a run folder copied or moved name the files of
    its new place (``paper/main.pdf``, the site's index), not those of the folder it came from."""
    if old == new:
        return value
    if isinstance(value, dict):
        return {k: _moved(v, old, new) for k, v in value.items()}
    if isinstance(value, list):
        return [_moved(v, old, new) for v in value]
    if isinstance(value, str) and old in value:
        # the folder itself or a path inside it, standing alone in the text: not a sibling that
        # shares its name's start (/run-copy), nor a folder that ends with it (/var/tmp/run)
        return re.sub(r"(?<![^\s:;,('\"=\[])" + re.escape(old) + r"(?=$|[/\\\s:;,)'\"\]])", lambda m: new, value)
    return value


def _runs(stored: dict) -> list:
    """The earlier invocations a stored record lists: its ``runs`` entries that are objects (a
    hand-edited or foreign ``run.json`` may hold anything there; those are not carried on)."""
    runs = stored.get("runs")
    return [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []
