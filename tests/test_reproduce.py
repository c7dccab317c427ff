"""``egocp reproduce --profile quick`` end to end: results, tables, figures, executed notebooks,
the site (static HTML without Quarto) and the paper PDF that the run ends with, reuse on a rerun,
and pages that read the stages' files without writing one."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pandas as pd
import pytest
import yaml

from egocp.study.run import pipeline as P
from egocp.study.run import runner as RUN
from egocp.study.methods import ADAPTIVE_METHODS
from egocp.study.protocol import ADAPTIVE_SPLITS
from egocp.study.run.profiles import PROFILES, get_profile
from egocp.study.run.site import site_config, site_config_text, write_site_config
from egocp.study.run.stages.outputs import notebook_runs

PROJECT = Path(__file__).resolve().parents[1]
PIDS = [f"P{i:02d}" for i in range(1, 13)]
PREDICTORS = ["const-vel", "lightglue", "monodepth2"]
HORIZONS = [10, 20, 30]
TABLES = ["table1_gap.tex", "table2_geo_vs_euclidean.tex", "table3_adaptive.tex", "table3_adaptive_all.tex",
          "table3_adaptive_balanced.tex", "numbers.tex", "table_real_motion.tex", "table_headline.tex",
          "table_world_motion.tex"]
#: The figures stage's: the paper's figures and the front page's headline.
FIGURES = ["gap_q4_identity", "gap_displacement_quartiles", "geo_overlap", "adaptive_sigma_quartiles",
           "adaptive_aci_stream", "adaptive_sigma_ranks", "adaptive_shift", "index_reported_vs_reproduced",
           "index_headline"]


def _body_rows(tex: str) -> list[list[str]]:
    lines = tex.splitlines()
    body = lines[lines.index(r"\midrule") + 1: lines.index(r"\bottomrule")]
    return [ln.removesuffix(r" \\").split(" & ") for ln in body if ln != r"\midrule"]


# -- the run ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_quick_run_writes_every_result_table_and_figure(quick_study):
    out = quick_study["stdout"]
    assert "egocp reproduce --profile quick: done in" in out
    for name in ("gap.csv", "geo_vs_euclidean.csv", "adaptive.csv", "run.json"):
        assert name in out and (quick_study["results"] / name).is_file(), name

    gap = pd.read_csv(quick_study["results"] / "gap.csv")
    assert len(gap) == len(PIDS) * len(PREDICTORS) * len(HORIZONS) == 108
    assert sorted(gap.participant.unique()) == PIDS and sorted(gap.predictor.unique()) == PREDICTORS
    rows = _body_rows((quick_study["tables"] / "table1_gap.tex").read_text())
    assert [r[0] for r in rows] == PIDS + ["Mean"]
    cells = [c for r in rows[:-1] for c in r[1:]]
    assert len(cells) == 108 and "--" not in cells          # Table 1: every one of its 108 cells computed
    assert gap.backend.str.contains("lightglue-aliked").any()  # real LightGlue (the default features), not a stand-in

    geo = pd.read_csv(quick_study["results"] / "geo_vs_euclidean.csv")
    assert len(geo) == len(PREDICTORS) * len(HORIZONS) * 4          # geodesic, balanced, chordal, raw vector
    adaptive = pd.read_csv(quick_study["results"] / "adaptive.csv")
    assert len(adaptive) == len(ADAPTIVE_SPLITS) * len(PREDICTORS) * len(HORIZONS) * len(ADAPTIVE_METHODS)
    assert {"split", "predictor", "k", "method", "coverage", "q4_own", "q4_sigma"} <= set(adaptive.columns)

    for name in TABLES:
        tex = (quick_study["tables"] / name).read_text()
        assert name == "numbers.tex" or (r"\toprule" in tex and r"\caption{" in tex), name
    assert sorted(p.stem for p in quick_study["figures"].glob("*.png")) == sorted(FIGURES)
    for name in FIGURES:
        assert (quick_study["figures"] / f"{name}.pdf").is_file(), name
    assert sorted(p.name for p in quick_study["tables"].glob("*.tex")) == sorted(TABLES)

    run = json.loads((quick_study["results"] / "run.json").read_text())
    assert run["profile"] == "quick" and run["data"]["kind"] == "synthetic"
    # the real-motion arm: its CSV with its columns (k = 10 only on the quick profile), where ../shared has the files
    from egocp.study.real_motion import COLUMNS, METHODS, QUARTILES

    motion = quick_study["results"] / "real_motion_coverage.csv"
    assert motion.is_file() == ("skipped" not in run["real_motion"]), run["real_motion"]
    if motion.is_file():
        rm = pd.read_csv(motion, dtype={"quartile": str})
        assert list(rm.columns) == COLUMNS and set(rm.method) == set(METHODS) and set(rm.quartile) == set(QUARTILES)
        assert set(rm.loc[rm.task == "forecast", "k"]) == {10} and run["graph"]["real-motion"]["seconds"] < 15
    # the real-data rank table is computed wherever the real trajectories are there (a skip is for a missing
    # folder or too-short data, never a method that cannot be resampled)
    real = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
    if (real / "tum_fr1_xyz_groundtruth.txt").is_file():
        assert "skipped" not in run["real_ranks"], run["real_ranks"]
    assert sorted(run["data"]["participants"]) == PIDS
    assert set(run["predictors"]) == set(PREDICTORS) and all("backend" in p for p in run["predictors"].values())
    assert run["versions"]["torch"].split("+")[0] == "2.13.0" and run["wall_seconds"] > 0
    assert run["backbone"]["backbone"] in ("image-stats", "disk", "dinov2-vits14")
    # one record of the graph: every stage finished, with its seconds from one timer
    from egocp.study.run.graph import plan

    assert list(run["graph"]) == [s.name for s in plan()] and set(run["stages"]) == set(run["graph"])
    # the run ends with what to open: the site's front page (static HTML without Quarto) and the paper
    tail = out.rstrip().splitlines()[-2:]
    site = next(ln.split("site:", 1)[1].strip() for ln in tail if "site:" in ln)
    assert site.endswith("index.html") and Path(site).is_file() and Path(site) == quick_study["root"] / "_site" / "index.html"
    if shutil.which("latexmk"):
        assert tail[-1].strip() == f"paper: {quick_study['root'] / 'paper' / 'main.pdf'}"


@pytest.mark.slow
def test_the_per_anchor_table_holds_every_prediction_and_gives_table1(quick_study):
    from egocp.conformal import SplitCP

    anchors = pd.read_parquet(quick_study["results"] / "anchors.parquet")
    run = json.loads((quick_study["results"] / "run.json").read_text())
    assert run["anchors"].endswith("anchors.parquet")
    counts = anchors.groupby("predictor").size()
    assert {p: int(counts[p]) for p in PREDICTORS} == {p: run["predictors"][p]["predictions"] for p in PREDICTORS}
    assert (anchors.activity != "").all()                      # synthetic: every anchor has its label
    assert ((anchors.fallback_cause != "") == anchors.fallback).all()
    # Table 1's coverage is a group-by over the table: recompute two cells from the rows
    gap = pd.read_csv(quick_study["results"] / "gap.csv").set_index(["participant", "predictor", "k"])
    for key in [("P07", "const-vel", 10), ("P02", "lightglue", 30)]:
        cell = anchors[(anchors.participant == key[0]) & (anchors.predictor == key[1]) & (anchors.k == key[2])]
        cal, test = cell[cell.role == "calibration"], cell[cell.role == "test"]
        covered = SplitCP(0.1).calibrate(cal.score_geodesic.to_numpy()).covers(test.score_geodesic.to_numpy())
        assert covered.mean() == pytest.approx(gap.loc[key, "coverage"])
        assert int(cell.fallback.sum()) == gap.loc[key, "n_fallback"]
    # the sections read this table instead of computing it again (it describes their predictions)
    for name in ["00_data", "01_gap", "02_geo_vs_euclidean", "03_adaptive", "gap/P07"]:
        nb = nbformat.read(quick_study["pages"] / f"{name}.ipynb", as_version=4)
        said = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
        if name == "03_adaptive":    # the adaptive stage's files, stored beside the table by the run
            assert "stored adaptive stage:" in said
        elif name != "00_data":
            assert "per-anchor table:" in said and "rows, read from" in said, name
        assert "running it" not in said and "computed now" not in said, name   # every stage was current


@pytest.mark.slow
def test_executed_pages_carry_no_stderr(quick_study):
    """No progress-bar residue, Python warning or raw stderr on a page a reader opens."""
    found = {}
    for path in sorted(quick_study["pages"].rglob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        err = [f"cell {i}: {''.join(o.get('text', ''))[:300]!r}" for i, c in enumerate(nb.cells)
               if c.cell_type == "code" for o in c.outputs if o.output_type == "stream" and o.name == "stderr"]
        if err:
            found[str(path.relative_to(quick_study["pages"]))] = err
    assert not found, found


@pytest.fixture(scope="module")
def static_site(quick_study):
    """The quick run's site as its site stage built it (static HTML where Quarto is absent)."""
    from egocp.study.run.static_site import html_path

    if shutil.which("quarto"):
        pytest.skip("quarto is on PATH: the run rendered the Quarto site, not the static one")
    root = quick_study["root"]
    config = yaml.safe_load((root / "_quarto.yml").read_text())
    return root / "_site", [root / "_site" / html_path(p) for p in config["project"]["render"]]


@pytest.mark.slow
def test_the_static_site_has_every_page_with_its_navbar_and_embedded_figures(quick_study, static_site):
    import base64
    import re

    from egocp.study.run.static_site import html_path

    out, pages = static_site
    config = yaml.safe_load((quick_study["root"] / "_quarto.yml").read_text())
    assert [p.relative_to(out).as_posix() for p in pages] == [html_path(p) for p in config["project"]["render"]]
    assert all(p.is_file() for p in pages)
    figures = 0
    for page in pages:
        text = page.read_text()
        assert re.search(r"<title>[^<]+</title>", text) and "<nav>" in text, page
        assert "In&nbsp;[" not in text and "def show(" not in text            # code hidden
        for href in re.findall(r'href="([^"#]+)"', text):
            if not href.startswith(("http:", "https:", "mailto:")):
                assert (page.parent / href).resolve().is_file(), (page, href)
        for src in re.findall(r'<img[^>]+src="([^"]+)"', text):
            assert src.startswith("data:image/png;base64,"), (page, src[:60])
            assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
            figures += 1
    assert figures >= 20


@pytest.mark.slow
def test_every_page_of_the_static_site_loads_in_chromium(static_site):
    import re

    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium)")
    from concurrent.futures import ThreadPoolExecutor

    out, pages = static_site

    def load(page):
        import tempfile

        with tempfile.TemporaryDirectory(prefix="egocp-chromium-") as profile:
            return page, subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                                         "--disable-dev-shm-usage", "--enable-logging=stderr", "--v=0",
                                         "--virtual-time-budget=10000", "--dump-dom", f"--user-data-dir={profile}",
                                         page.as_uri()], capture_output=True, text=True, timeout=120)

    with ThreadPoolExecutor(max_workers=2) as pool:     # two browsers at a time, each with its own profile
        loaded = list(pool.map(load, pages))
    for page, proc in loaded:
        assert proc.returncode == 0, (page, proc.stderr[-2000:])
        dom = proc.stdout
        assert "<nav>" in dom and re.search(r"<title>[^<]+</title>", dom), page
        assert 'data-broken-images="0"' in dom, (page, re.findall(r"data-broken-images=\"\d+\"", dom))
        console = [ln for ln in proc.stderr.splitlines() if "CONSOLE" in ln and ("Uncaught" in ln or "rror" in ln)]
        assert not console, (page, console)


def test_every_notebook_executed_without_errors_and_shows_figures(quick_study):
    pages = quick_study["pages"]
    own = get_profile("quick").participant_pages            # the quick profile's participant pages
    assert set(own) & {"P01", "P06", "P07", "P08", "P10", "P12"} and set(own) - {"P01", "P06", "P07", "P08", "P10", "P12"}
    expected = ["00_data", "01_gap", "02_geo_vs_euclidean", "03_adaptive", "index"] + [f"gap/{p}" for p in own]
    assert sorted(p.relative_to(pages).with_suffix("").as_posix() for p in pages.rglob("*.ipynb")) == sorted(expected)
    for name in expected:
        nb = nbformat.read(pages / f"{name}.ipynb", as_version=4)
        outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
        assert not [o for o in outputs if o.output_type == "error"], name
        assert any(o.output_type in ("display_data", "execute_result") and "image/png" in o.get("data", {})
                   for o in outputs), name
        injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
        assert len(injected) == 1, name                      # papermill ran it with the profile's parameters
        if name != "index":
            assert "profile = \"quick\"" in injected[0].source, name


@pytest.mark.slow
def test_index_page_compares_every_reported_value(quick_study):
    cmp = pd.read_csv(quick_study["results"] / "reported_vs_reproduced.csv")
    reported = pd.read_csv(PROJECT / "data" / "paper_reported.csv")
    assert len(cmp[cmp.here_score != "chordal"]) == len(reported)   # each reported value once (+ chordal)
    assert cmp.here.notna().all()                                    # every cell computed in this run
    summary = (quick_study["results"] / "site_index.md").read_text()
    assert "profile `quick`" in summary and "Table 1" in summary and "lightglue-aliked" in summary
    numbers = (quick_study["tables"] / "numbers.tex").read_text()
    for macro in ("EgoProfile", "EgoGapCoverage", "EgoIdentityMaxDev", "EgoBackbone", "EgoOverlapVector"):
        assert rf"\newcommand{{\{macro}}}" in numbers, macro


# -- the site -----------------------------------------------------------------------------------

#: Options of _quarto.yml as Quarto's reference spells them (quarto.org/docs/reference/projects/
#: websites.html, .../formats/html.html, .../cells/cells-jupyter.html): a misspelt key fails.
QUARTO_KEYS = {
    "": {"project", "website", "execute", "format"},
    "project": {"type", "output-dir", "render"},
    "website": {"title", "navbar", "page-navigation"},
    "navbar": {"left"},
    "navbar item": {"href", "text", "menu"},
    "execute": {"enabled"},
    "format": {"html"},
    "html": {"toc", "code-fold", "code-summary", "fig-cap-location"},
}


def _navbar_hrefs(items):
    for item in items:
        assert set(item) <= QUARTO_KEYS["navbar item"], item
        if "menu" in item:
            yield from _navbar_hrefs(item["menu"])
        else:
            yield item["href"]


def test_quarto_options_are_spelled_as_quarto_documents_them():
    cfg = yaml.safe_load((PROJECT / "_quarto.yml").read_text())
    assert set(cfg) <= QUARTO_KEYS[""]
    for key in ("project", "website", "execute", "format"):
        assert set(cfg[key]) <= QUARTO_KEYS[key], key
    assert set(cfg["website"]["navbar"]) <= QUARTO_KEYS["navbar"]
    assert set(cfg["format"]["html"]) <= QUARTO_KEYS["html"]
    assert cfg["project"]["type"] == "website" and cfg["project"]["output-dir"] == "_site"
    assert cfg["execute"]["enabled"] is False                 # papermill executes, Quarto only renders
    assert cfg["format"]["html"]["code-fold"] is True
    hrefs = list(_navbar_hrefs(cfg["website"]["navbar"]["left"]))
    assert set(hrefs) <= set(cfg["project"]["render"])         # every link is a page the site renders
    assert [h for h in hrefs if "/gap/" in h] == [f"results/notebooks/gap/{p}.ipynb" for p in PIDS]
    # the committed file is what the code writes for the paper's twelve participants
    assert (PROJECT / "_quarto.yml").read_text() == site_config_text()


def _run_of(tmp_path, participants):
    """A study run into ``tmp_path`` whose data stage found ``participants`` (each with a page)."""
    from egocp.study.run.options import ReproduceOptions
    from egocp.study.run.reproduce import study_run

    import dataclasses

    every_page = dataclasses.replace(get_profile("quick"), participant_pages=None)
    run = study_run(ReproduceOptions(profile="quick", output=str(tmp_path), project=str(PROJECT)), profile=every_page)
    run.record.entries["data"] = {"participants": {p: 100 for p in participants}}
    return run


def test_the_site_lists_the_participants_and_sections_a_run_made(tmp_path):
    cfg = site_config(["P03", "P22"], ["00_data", "01_gap"])
    render = cfg["project"]["render"]
    assert render == ["index.qmd", "results/notebooks/index.ipynb", "results/notebooks/00_data.ipynb",
                      "results/notebooks/01_gap.ipynb", "results/notebooks/gap/P03.ipynb",
                      "results/notebooks/gap/P22.ipynb"]
    hrefs = list(_navbar_hrefs(cfg["website"]["navbar"]["left"]))
    assert set(hrefs) == set(render) and not any("02_" in h or "03_" in h for h in hrefs)
    with pytest.raises(ValueError, match="sections: unknown"):
        site_config(["P01"], ["04_extra"])
    # a run writes the configuration for its own pages, and leaves an identical file alone
    from egocp.study.run.site import site_config_for_runs

    waves, _ = notebook_runs(_run_of(tmp_path, ["P03", "P22"]))
    runs = [r for wave in waves for r in wave]
    got = site_config_for_runs(tmp_path / "_quarto.yml", runs)
    assert got["participants"] == ["P03", "P22"] and got["rewritten"]
    assert yaml.safe_load((tmp_path / "_quarto.yml").read_text()) == cfg
    assert not site_config_for_runs(tmp_path / "_quarto.yml", runs)["rewritten"]
    assert write_site_config(tmp_path / "_quarto.yml") and "gap/P12.ipynb" in (tmp_path / "_quarto.yml").read_text()


@pytest.mark.slow
def test_every_page_the_site_renders_and_links_exists_after_the_quick_run(quick_study):
    root = quick_study["root"]
    cfg = yaml.safe_load((root / "_quarto.yml").read_text())
    for page in cfg["project"]["render"]:
        assert (root / page).is_file(), page
    for href in _navbar_hrefs(cfg["website"]["navbar"]["left"]):
        assert (root / href).is_file(), href
    index = (root / "index.qmd").read_text()
    for include in [ln.split()[2] for ln in index.splitlines() if ln.startswith("{{< include")]:
        assert (root / include).is_file(), include
    # figures are captioned: every cell that draws one carries a Quarto fig-cap option
    for page in cfg["project"]["render"]:
        if page.endswith(".ipynb"):
            nb = nbformat.read(root / page, as_version=4)
            for cell in nb.cells:
                if cell.cell_type == "code" and any("image/png" in o.get("data", {}) for o in cell.outputs):
                    assert "#| fig-cap:" in cell.source, (page, cell.source[:80])


@pytest.mark.slow
def test_quarto_renders_every_page_of_the_quick_run_where_quarto_is_installed(quick_study):
    quarto = shutil.which("quarto")
    if quarto is None:
        pytest.skip("quarto is not on PATH (its installers download a binary; none here): the configuration "
                    "and page checks above still run")
    root = quick_study["root"]
    proc = subprocess.run([quarto, "render"], cwd=root, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = yaml.safe_load((root / "_quarto.yml").read_text())
    for page in cfg["project"]["render"]:
        assert (root / "_site" / Path(page).with_suffix(".html")).is_file(), page
    home = (root / "_site" / "index.html").read_text()
    assert "profile" in home and "quick" in home            # the run summary was included


# -- the paper ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_paper_builds_from_the_generated_tables_and_figures(quick_study):
    latexmk = shutil.which("latexmk")
    if latexmk is None:
        assert not os.environ.get("EGOCP_REQUIRE_LATEX"), "EGOCP_REQUIRE_LATEX is set (CI) but latexmk is missing"
        pytest.skip("latexmk is not installed (CI installs latexmk texlive-latex-recommended texlive-latex-extra)")
    paper = quick_study["root"] / "paper"          # the run's paper stage built it
    run = json.loads((quick_study["results"] / "run.json").read_text())
    assert run["paper"]["built"] is True and run["paper"]["pdf"] == str(paper / "main.pdf")
    assert (paper / "main.pdf").stat().st_size > 50_000
    log = (paper / "main.log").read_text(errors="replace")
    assert "Undefined control sequence" not in log and "There were undefined references" not in log


# -- reuse and the participant page ---------------------------------------------------------------

@pytest.mark.slow
def test_the_pages_of_the_run_read_the_stages_and_write_nothing(quick_study):
    """Every page of the run (each notebook, the participant pages and the index) executed under
    the notebooks stage's watch over the results, the paper and the data: none created, changed
    or removed a file there, and a participant page read its table instead of running a stage."""
    # the record is the first run's where this runs before the rerun below (file order), and
    # the rerun's otherwise: both watched the pages they ran
    run = json.loads((quick_study["results"] / "run.json").read_text())
    assert run["notebooks_wrote"] == [], run["notebooks_wrote"]
    assert "the pages wrote" not in quick_study["stdout"]
    executed = {r["name"] for r in run["notebooks"] if not r["reused"]}
    assert {"index", "01_gap (P05)"} <= executed
    page = nbformat.read(quick_study["pages"] / "gap" / "P07.ipynb", as_version=4)
    said = "".join(o.get("text", "") for c in page.cells if c.cell_type == "code" for o in c.outputs)
    assert "rows, read from" in said and "running it" not in said


@pytest.mark.slow
def test_a_rerun_after_an_interruption_redoes_only_what_is_missing(quick_study):
    done = quick_study["pages"] / "gap" / ".done" / "P05.json"
    done.unlink()                                             # as if the run stopped inside the P05 page
    proc = subprocess.run(quick_study["cmd"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    run = json.loads((quick_study["results"] / "run.json").read_text())
    states = {r["name"]: r["reused"] for r in run["notebooks"]}
    assert states["01_gap (P05)"] is False and states["index"] is False    # the index always reruns
    assert all(reused for name, reused in states.items() if name not in ("01_gap (P05)", "index")), states
    # every stage before the notebooks was current: none ran again (the site follows the new pages)
    from egocp.study.run.graph import plan

    before = [s.name for s in plan()][:[s.name for s in plan()].index("notebooks")]
    assert not set(run["stages"]) & set(before), run["stages"]
    assert f"current, not run: {', '.join(before)}" in proc.stdout
    assert set(run["graph"]) == {s.name for s in plan()} and states["03_adaptive"] is True
    assert done.is_file()


def test_the_notebooks_stage_records_and_warns_of_every_file_a_page_wrote(tmp_path, monkeypatch):
    """A page that writes into the results, or removes a file of the data, is named in
    ``notebooks_wrote`` and in the run's warnings; the pages' own outputs and the run record
    are not counted."""
    from egocp.study.pages.overview_text import run_warnings
    from egocp.study.run.stages.inputs import data_root
    from egocp.study.run.stages.outputs import files_written, notebooks_stage, watched_files

    run = _run_of(tmp_path, ["P03"])
    data = data_root(run)
    (data / "P03").mkdir(parents=True)
    (data / "P03" / "poses.json").write_text("{}")
    (data / "P03" / "old.json").write_text("{}")
    (tmp_path / "results" / "cache").mkdir(parents=True)
    (tmp_path / "results" / "gap.csv").write_text("a\n1\n")
    os.utime(tmp_path / "results" / "gap.csv", ns=(0, 0))      # a rewrite in place differs by its time
    (tmp_path / "paper" / "tables").mkdir(parents=True)
    (tmp_path / "paper" / "tables" / "numbers.tex").write_text("%")
    lines = []
    run.log = lines.append

    seen_by_index = []

    def page(nb):   # every page writes its output; the P03 page also writes what it should only read
        nb.output.parent.mkdir(parents=True, exist_ok=True)
        nb.output.write_text("{}")
        if nb.name == "index":   # the index reads the record written for it: this run's list, so far
            seen_by_index.append(json.loads(run.layout.manifest.read_text())["notebooks_wrote"])
        if nb.name == "01_gap (P03)":
            (tmp_path / "results" / "cache" / "new.npz").write_bytes(b"x")
            (tmp_path / "results" / "gap.csv").write_text("a\n1\n")         # the same bytes again
            (data / "P03" / "old.json").unlink()
        return nb

    monkeypatch.setattr(RUN, "execute", page)
    notebooks_stage(run)
    wrote = run.record.entries["notebooks_wrote"]
    assert wrote == ["removed: data/synthetic/quick/P03/old.json", "created: results/cache/new.npz",
                     "changed: results/gap.csv"], wrote                     # by path
    assert seen_by_index == [wrote]
    assert any("WARNING: the pages wrote 3 file(s)" in line for line in lines), lines
    said = [w for w in run_warnings(run.record.entries) if "skipped" not in w]   # (P03 alone: 02, 03 skipped)
    assert len(said) == 1 and "the pages wrote 3 file(s)" in said[0] and "results/cache/new.npz" in said[0]
    # the unchanged set gives nothing; a watched folder that does not exist is left out
    assert files_written(watched_files(run), watched_files(run)) == []
    shutil.rmtree(tmp_path / "paper")
    assert not [p for p in watched_files(run) if p.startswith("paper")]
    run.record.entries["notebooks_wrote"] = []
    assert not [w for w in run_warnings(run.record.entries) if "skipped" not in w]


# -- pieces ---------------------------------------------------------------------------------------

def test_profiles_cover_every_predictor_and_horizon():
    for name, prof in PROFILES.items():
        assert prof.predictors == PREDICTORS and list(prof.horizons) == HORIZONS, name
        assert get_profile(name) is prof
    assert PROFILES["full"].frames_of("P01") == 56000 and PROFILES["full"].frames_of("P07") == 20000
    assert all(not cfg.get("anchor_stride", 1) > 1 for cfg in PROFILES["full"].predictor_configs.values())
    with pytest.raises(ValueError, match="profile"):
        get_profile("huge")


def test_lightglue_weights_are_installed_when_absent(monkeypatch):
    from egocp.predictors import weights as W

    state = {"installed": False}
    monkeypatch.setattr(W, "lightglue_weights_status", lambda dest=None: {"dir": "/x", "disk": state["installed"]})

    def install(progress=True):
        state["installed"] = True

    monkeypatch.setattr(W, "install_lightglue", install)
    got = P.ensure_lightglue(install=True)
    assert got["available"] and got["installed_now"]
    assert P.ensure_lightglue(install=True)["installed_now"] is False     # present: nothing to do

    state["installed"] = False

    def offline(progress=True):
        raise OSError("no network")

    monkeypatch.setattr(W, "install_lightglue", offline)
    got = P.ensure_lightglue(install=True)
    assert not got["available"] and "no network" in got["reason"]
    assert "egocp weights install lightglue" in P.ensure_lightglue(install=False)["reason"]


def test_a_notebook_is_reused_only_when_source_parameters_and_code_are_unchanged(tmp_path):
    src = tmp_path / "nb.ipynb"
    src.write_text("{}")
    run = RUN.NotebookRun("nb", src, tmp_path / "out" / "nb.ipynb", {"alpha": 0.1})
    assert not run.is_done()
    run.output.parent.mkdir()
    run.output.write_text("{}")
    run.marker.parent.mkdir()
    run.marker.write_text(json.dumps({"fingerprint": run.fingerprint()}))
    assert run.is_done()
    assert not RUN.NotebookRun("nb", src, run.output, {"alpha": 0.05}).is_done()   # other parameters
    src.write_text('{"cells": []}')
    assert not run.is_done()                                                   # edited notebook
    always = RUN.NotebookRun("nb", src, run.output, {"alpha": 0.1}, always=True)
    assert not always.is_done()


def test_reuse_also_depends_on_what_ran_and_on_the_code(tmp_path, monkeypatch):
    src = tmp_path / "nb.ipynb"
    src.write_text("{}")
    out = tmp_path / "out" / "nb.ipynb"
    ctx = {"predictors": {"lightglue": "skipped: FileNotFoundError"}, "data": "d1"}
    run = RUN.NotebookRun("nb", src, out, {"alpha": 0.1, "workers": 1}, context=ctx)
    out.parent.mkdir()
    out.write_text("{}")
    run.marker.parent.mkdir()
    run.marker.write_text(json.dumps({"fingerprint": run.fingerprint()}))
    assert run.is_done()
    assert RUN.NotebookRun("nb", src, out, {"alpha": 0.1, "workers": 2}, context=ctx).is_done()  # same numbers
    ran = {**ctx, "predictors": {"lightglue": "lightglue-disk"}}              # the weights arrived since
    assert not RUN.NotebookRun("nb", src, out, {"alpha": 0.1, "workers": 1}, context=ran).is_done()
    assert not RUN.NotebookRun("nb", src, out, {"alpha": 0.1, "workers": 1}, context={**ctx, "data": "d2"}).is_done()
    from egocp.study.run import runner

    monkeypatch.setattr(runner, "library_fingerprint", lambda: "edited egocp")
    assert not run.is_done()


def test_sections_whose_split_participants_are_missing_are_skipped_not_failed(tmp_path):
    waves, skipped = notebook_runs(_run_of(tmp_path, ["P01", "P02"]))
    assert set(skipped) == {"02_geo_vs_euclidean", "03_adaptive"} and "P06" in skipped["02_geo_vs_euclidean"]
    names = [r.name for wave in waves for r in wave]
    assert names == ["00_data", "01_gap", "01_gap (P01)", "01_gap (P02)", "index"]


def test_reproduce_refuses_a_missing_data_folder(tmp_path, capsys):
    from egocp.cli import main

    assert main(["reproduce", "--data", str(tmp_path / "nowhere"), "--output", str(tmp_path),
                 "--no-weights-install", "--skip-notebooks"]) == 2
    assert "nowhere" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["reproduce", "--profile", "huge"])


def _fake_papermill(monkeypatch, outcomes):
    """``subprocess.run`` in egocp.study.run.runner answers with ``outcomes`` in turn: (returncode,
    stderr, cells or None); cells are written as the output notebook."""
    calls = []

    def run(cmd, **kw):
        code, stderr, cells = outcomes[len(calls)]
        calls.append(cmd)
        out = Path(cmd[4])
        if cells is not None:
            out.write_text(json.dumps({"cells": cells}))
        return RUN.subprocess.CompletedProcess(cmd, code, stdout="", stderr=stderr)

    monkeypatch.setattr(RUN.subprocess, "run", run)
    monkeypatch.setattr(RUN.time, "sleep", lambda s: None)
    return calls


def _source(tmp_path):
    src = tmp_path / "nb.ipynb"
    src.write_text("{}")
    return src


DIED = "Traceback ...\nRuntimeError: Kernel died before replying to kernel_info\n"
UNRUN = [{"cell_type": "code", "execution_count": None, "source": "x = 1"}]
RAN = [{"cell_type": "code", "execution_count": 1, "source": "x = 1"}]


def test_a_kernel_that_dies_at_start_is_started_again(tmp_path, monkeypatch):
    calls = _fake_papermill(monkeypatch, [(1, DIED, None), (1, DIED, UNRUN), (0, "", RAN)])
    run = RUN.execute(RUN.NotebookRun("nb", _source(tmp_path), tmp_path / "out" / "nb.ipynb", {}))
    assert len(calls) == 3 and run.attempts == 3 and run.error is None
    assert json.loads(run.marker.read_text())["attempts"] == 3 and run.is_done()


def test_a_failure_inside_the_notebook_is_not_retried_and_its_log_is_kept(tmp_path, monkeypatch):
    err = "papermill.exceptions.PapermillExecutionError: ValueError: bad alpha\n"
    calls = _fake_papermill(monkeypatch, [(1, err, RAN)])
    run = RUN.execute(RUN.NotebookRun("nb", _source(tmp_path), tmp_path / "out" / "nb.ipynb", {}))
    assert len(calls) == 1 and "bad alpha" in run.error and not run.marker.exists()
    assert run.marker.with_suffix(".log").read_text() == err and "full log" in run.error
    # a kernel that died after running cells is a real failure too (the notebook may have written files)
    calls = _fake_papermill(monkeypatch, [(1, DIED, RAN)])
    assert RUN.execute(RUN.NotebookRun("nb", _source(tmp_path), tmp_path / "o2" / "nb.ipynb", {})).attempts == 1


def test_kernel_start_failures_give_up_after_the_last_attempt(tmp_path, monkeypatch):
    calls = _fake_papermill(monkeypatch, [(1, DIED, None)] * 3)
    run = RUN.execute(RUN.NotebookRun("nb", _source(tmp_path), tmp_path / "out" / "nb.ipynb", {}), start_attempts=3)
    assert len(calls) == 3 and "Kernel died" in run.error and not run.marker.exists()


def test_a_real_kernel_that_dies_at_its_first_start_is_started_again(tmp_path, monkeypatch):
    """papermill end to end, with a kernel that exits before its first reply once (as a kernel
    that lost the port race does), then starts as ipykernel."""
    pytest.importorskip("papermill")
    starts = tmp_path / "starts"
    launcher = tmp_path / "flaky_kernel.py"
    launcher.write_text(
        "import sys\nfrom pathlib import Path\n"
        f"count = Path({str(starts)!r})\n"
        "n = int(count.read_text()) if count.exists() else 0\n"
        "count.write_text(str(n + 1))\n"
        "if n == 0:\n    sys.exit(1)\n"
        "from ipykernel.kernelapp import launch_new_instance\nlaunch_new_instance()\n")
    spec = tmp_path / "jupyter" / "kernels" / "flaky"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps(
        {"argv": [sys.executable, str(launcher), "-f", "{connection_file}"], "display_name": "flaky",
         "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 6 * 7\nprint(x)")])
    nb.metadata.kernelspec = {"name": "flaky", "display_name": "flaky", "language": "python"}
    src = tmp_path / "nb.ipynb"
    nbformat.write(nb, src)
    run = RUN.execute(RUN.NotebookRun("nb", src, tmp_path / "out" / "nb.ipynb", {}), start_timeout=60)
    assert run.error is None and run.attempts == 2 and starts.read_text() == "2"
    out = nbformat.read(run.output, as_version=4)
    assert out.cells[0].outputs[0]["text"].strip() == "42"


def test_an_earlier_runs_notebook_does_not_hide_a_kernel_that_died_at_start(tmp_path, monkeypatch):
    out = tmp_path / "out" / "nb.ipynb"
    out.parent.mkdir()
    out.write_text(json.dumps({"cells": RAN}))              # left by an earlier, finished execution
    calls = _fake_papermill(monkeypatch, [(1, DIED, None), (0, "", RAN)])
    run = RUN.execute(RUN.NotebookRun("nb", _source(tmp_path), out, {}))
    assert len(calls) == 2 and run.error is None and run.attempts == 2


def test_the_existing_synthetic_set_must_have_the_seed_asked_for(tmp_path):
    from egocp.data import make_synthetic

    layout = P.Layout(tmp_path, PROJECT)
    prof = get_profile("quick")
    make_synthetic(layout.synthetic_root(prof), participants=["P01"], frames=300, seed=0, render=False,
                   progress=False)
    with pytest.raises(ValueError, match="made with seed 0, not 3"):
        P.prepare_data("synthetic", layout, prof, seed=3)
