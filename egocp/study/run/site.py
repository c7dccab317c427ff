"""The Quarto website's configuration (``_quarto.yml``), written for the pages a run made.

papermill executes the notebooks into ``results/notebooks/``; Quarto only renders them. The
page list and the navbar depend on the data: EPIC-Fields data name their own participants
(one ``01_gap`` page each) and may lack the participants of a section's split (that section
is then skipped). :func:`egocp.study.run.reproduce.reproduce_study` therefore writes ``_quarto.yml``
for what it ran; the committed file is the one for the twelve participants of the paper's
study, and a test keeps the two identical.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import yaml

from egocp._io import atomic_write_text

#: The paper's participants: the committed ``_quarto.yml`` is written for these.
PAPER_PARTICIPANTS = tuple(f"P{i:02d}" for i in range(1, 13))

#: The study's sections in navbar order: (notebook stem, navbar text).
SECTIONS = (("00_data", "Data"), ("01_gap", "Coverage gap"), ("02_geo_vs_euclidean", "Geodesic vs Euclidean"),
            ("03_adaptive", "Adaptive CP"))

HEADER = """\
# The study's website. papermill executes the notebooks (egocp reproduce writes them to
# results/notebooks/); Quarto only renders them, so execution is switched off here.
# `make site` (or the last step of `egocp reproduce`) runs `quarto render` where Quarto is on PATH.
# Written by egocp.study.run.site.write_site_config for the pages a run made: edit that, not this file.
"""

EXECUTED = "results/notebooks"


def page_path(section: str, participant: str | None = None) -> str:
    """Path of an executed notebook relative to the project root (``participant`` for the
    per-participant pages of ``01_gap``)."""
    if participant is not None:
        return f"{EXECUTED}/gap/{participant}.ipynb"
    return f"{EXECUTED}/{section}.ipynb"


def site_config(participants=PAPER_PARTICIPANTS, sections=tuple(s for s, _ in SECTIONS)) -> dict:
    """The ``_quarto.yml`` content for a run over ``participants`` that executed ``sections``.

    Parameters
    ----------
    participants : iterable of str
        Participants with a ``01_gap`` page, in menu order.
    sections : iterable of str
        Notebook stems that ran (``00_data``, ``01_gap``, ``02_geo_vs_euclidean``,
        ``03_adaptive``); the overview and the run's index page are always present.

    Returns
    -------
    dict
        Mapping ready for :func:`yaml.safe_dump`: ``project`` (website, the render list),
        ``website`` (title, navbar), ``execute`` (off) and ``format`` (html options).
    """
    participants, sections = list(participants), set(sections)
    unknown = sections - {s for s, _ in SECTIONS}
    if unknown:
        raise ValueError(f"sections: unknown {sorted(unknown)}; choose from {[s for s, _ in SECTIONS]}")
    render = ["index.qmd", page_path("index")]
    navbar = [{"href": "index.qmd", "text": "Overview"}]
    for stem, text in SECTIONS:
        if stem not in sections:
            continue
        render.append(page_path(stem))
        navbar.append({"href": page_path(stem), "text": text})
        if stem == "01_gap" and participants:
            render += [page_path(stem, p) for p in participants]
            navbar.append({"text": "Participants",
                           "menu": [{"href": page_path(stem, p), "text": p} for p in participants]})
    navbar.append({"href": page_path("index"), "text": "The run"})
    return {
        "project": {"type": "website", "output-dir": "_site", "render": render},
        "website": {"title": "egocp: conformal regions for egocentric camera poses", "page-navigation": True,
                    "navbar": {"left": navbar}},
        "execute": {"enabled": False},
        "format": {"html": {"toc": True, "code-fold": True, "code-summary": "Show the code",
                            "fig-cap-location": "bottom"}},
    }


class _IndentedDumper(yaml.SafeDumper):
    """Indents list items under their key, as Quarto's documentation writes them."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def site_config_text(participants=PAPER_PARTICIPANTS, sections=tuple(s for s, _ in SECTIONS)) -> str:
    """:func:`site_config` as the text of ``_quarto.yml`` (with its explanatory header)."""
    body = yaml.dump(site_config(participants, sections), Dumper=_IndentedDumper, sort_keys=False,
                     default_flow_style=False, allow_unicode=True, width=100)
    return HEADER + body


def write_site_config(path, participants=PAPER_PARTICIPANTS, sections=tuple(s for s, _ in SECTIONS)) -> bool:
    """Write ``_quarto.yml`` at ``path`` (atomically) unless it already says the same.

    Returns
    -------
    bool
        True when the file was written (it was absent or named other pages).
    """
    path = Path(path)
    text = site_config_text(participants, sections)
    if path.is_file() and path.read_text() == text:
        return False
    atomic_write_text(path, text)
    return True


def site_config_for_runs(path, runs) -> dict:
    """Write the site configuration at ``path`` for the pages of these notebook runs.

    Parameters
    ----------
    path : Path
        ``_quarto.yml`` of the project the runs write into.
    runs : iterable of egocp.study.run.runner.NotebookRun
        Every execution of the run; participant pages carry a ``participant`` parameter.

    Returns
    -------
    dict
        ``path, participants, sections`` and ``rewritten`` (False when the file already said so).
    """
    runs = list(runs)
    participants = [r.parameters["participant"] for r in runs if r.parameters.get("participant")]
    sections = sorted({r.source.stem for r in runs if r.source.stem != "index"})
    written = write_site_config(path, participants, sections)
    return {"path": str(path), "participants": participants, "sections": sections, "rewritten": written}


def render_site(project: Path, executed: Path) -> dict:
    """``quarto render`` in ``project`` where quarto is on PATH; otherwise say how to get it.

    Returns
    -------
    dict
        ``rendered`` (bool) and ``message``; ``executed`` (the executed notebooks' folder) is
        named in the message when Quarto is missing.
    """
    quarto = shutil.which("quarto")
    if quarto is None:
        return {"rendered": False, "message": "quarto is not on PATH, so the site was not rendered: install Quarto "
                "(https://quarto.org/docs/get-started/) and run `make site`; the executed notebooks are in "
                f"{executed}"}
    proc = subprocess.run([quarto, "render"], cwd=project, capture_output=True, text=True)
    if proc.returncode != 0:
        return {"rendered": False, "message": "quarto render failed:\n" + proc.stderr[-2000:]}
    return {"rendered": True, "message": f"site rendered to {Path(project) / '_site'}"}
