"""The documentation in docs/ keeps up with the code: docs/architecture.md names every public
module, its figure of the stage graph shows the registry's stages and edges, and no page of the
project sends a reader to a document the repository does not contain."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "egocp"
DOCS = ROOT / "docs"
ARCHITECTURE = DOCS / "architecture.md"
FIGURE = DOCS / "figures" / "stage_graph.svg"


def public_modules() -> set:
    """Dotted names of egocp's modules on disk (packages by their own name) whose every part
    does not start with an underscore."""
    out = set()
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if not any(p.startswith("_") for p in parts):
            out.add(".".join(parts))
    return out


def section(text: str, title: str) -> str:
    """The body of the ``## title`` section of a Markdown text (up to the next ``## ``)."""
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"no '## {title}' section"
    return m.group(1)


def layout_entries(text: str) -> list:
    """The module named at the head of each bullet of the Layout section (``- `name`: ...``)."""
    return re.findall(r"^- `([^`]+)`: \S", section(text, "Layout"), re.M)


def test_public_modules_are_found_on_disk():
    # the listing sees packages, subpackages and modules, and leaves the private ones out
    mods = public_modules()
    assert {"egocp", "egocp.geometry", "egocp.geometry.so3", "egocp.data.synthetic.render",
            "egocp.study.run.stages", "egocp.study.run.stages.tables", "egocp.pose_cp"} <= mods
    assert not {m for m in mods if "._" in m or m.startswith("_")}
    assert len(mods) > 150


def test_the_layout_names_every_public_module():
    entries = layout_entries(ARCHITECTURE.read_text(encoding="utf-8"))
    mods = public_modules()
    assert sorted(mods - set(entries)) == [], "public modules that docs/architecture.md's Layout does not name"
    assert sorted(set(entries) - mods) == [], "Layout entries that are no module of egocp"
    assert len(entries) == len(set(entries)), "a module named twice in the Layout"


def test_the_layout_check_finds_a_missing_module():
    text = "## Layout\n- `egocp`: the package.\n- `egocp.geometry`: poses.\n## Next\n- `egocp.pose_cp`: x.\n"
    assert layout_entries(text) == ["egocp", "egocp.geometry"]   # a later section does not count


def figure_graph(svg: str) -> tuple[set, set]:
    """The stages (``stage--<name>``) and edges (``edge--<before>--<stage>``) drawn in the SVG."""
    stages = set(re.findall(r'id="stage--([^"]+)"', svg))
    edges = {tuple(m.split("--")) for m in re.findall(r'id="edge--([^"]+)"', svg)}
    return stages, edges


def test_the_stage_graph_figure_shows_the_registry():
    from egocp.study.run import graph, registry

    graph.plan()   # registers the stages
    stages, edges = figure_graph(FIGURE.read_text(encoding="utf-8"))
    hint = "redraw it: python docs/figures/stage_graph.py"
    assert stages == set(registry.STAGES), hint
    assert edges == set(graph.edges()), hint
    assert len(graph.edges()) == len(set(graph.edges())) == sum(len(s.after) for s in registry.STAGES.values())
    assert "](figures/stage_graph.svg)" in ARCHITECTURE.read_text(encoding="utf-8")


def test_the_figure_check_reads_hyphenated_stage_names():
    svg = '<g id="stage--real-motion"/><g id="edge--real-motion--paper"/><g id="patch_3"/>'
    assert figure_graph(svg) == ({"real-motion"}, {("real-motion", "paper")})


#: A citation of the internal working note that the repository does not contain.
NOTE = "DESI" + "GN"

#: ``../shared`` is outside the repository: a page may say that test data live there, never
#: send a reader to a document there.
OUTSIDE = re.compile(r"\.\./shared(?!/data/)")


def outside_citations(text: str) -> list:
    """Lines of ``text`` that cite the working note or a document outside the repository."""
    return [f"{i}: {line.strip()}" for i, line in enumerate(text.splitlines(), 1)
            if NOTE in line or OUTSIDE.search(line)]


def test_the_outside_citation_check_tells_data_from_documents():
    assert outside_citations("real trajectories in `../shared/data/real`") == []
    assert outside_citations(f"see {NOTE} §6") and outside_citations("the paper in `../shared/seed/`")


PAGES = sorted(DOCS.glob("*.md"))


@pytest.mark.parametrize("page", [*PAGES, ROOT / "README.md"], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_cites_a_document_outside_the_repository(page):
    assert outside_citations(page.read_text(encoding="utf-8")) == [], page


def test_no_module_notebook_or_test_cites_the_working_note():
    files = [*PACKAGE.rglob("*.py"), *(ROOT / "notebooks").glob("*.ipynb"), *(ROOT / "tests").rglob("*.py"),
             *(ROOT / "benchmarks").rglob("*.py"), *DOCS.rglob("*.py")]
    found = [f"{f.relative_to(ROOT)}:{i}" for f in files if f.resolve() != Path(__file__).resolve()
             for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1) if NOTE in line]
    assert found == []
